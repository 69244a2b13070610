//! The command line's value enums: clap's mirrors of the library's choices
//! ([`magswarm::engine::Backend`], [`magswarm::output::exr_map::ExrCompression`],
//! [`magswarm::engine::PlanGoal`]), which parse with `FromStr` and carry no clap. Each mirror
//! has the library's variants, words and help, and converts into the library's value; a test
//! checks that the two spell every variant alike.

use magswarm::engine as lib_engine;
use magswarm::output::exr_map as lib_exr;

/// The `--backend` choice.
#[derive(Debug, Clone, Copy, clap::ValueEnum, PartialEq, Eq, Default)]
pub enum Backend {
    /// A GPU if one exists (lavapipe counts), else the CPU path, said once on stderr.
    #[default]
    Auto,
    /// The GPU (float32); an error if there is no adapter.
    Gpu,
    /// The f64 CPU reference, on all cores.
    Cpu,
}

impl Backend {
    /// The word, as the flag and the manifest spell it (the library's).
    pub fn name(self) -> &'static str {
        lib_engine::Backend::from(self).name()
    }
}

impl From<Backend> for lib_engine::Backend {
    fn from(b: Backend) -> Self {
        match b {
            Backend::Auto => Self::Auto,
            Backend::Gpu => Self::Gpu,
            Backend::Cpu => Self::Cpu,
        }
    }
}

/// The lossless EXR compressions a float32 map can use (`--exr-compression`). PXR24 (float32
/// rounded to 24 bits) and B44 (half floats only) are lossy and left out: a map's floats must
/// read back as evaluated. Measured sizes and times: docs/output.md.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ExrCompression {
    /// Uncompressed: the fastest to write, the largest.
    None,
    /// Run-length encoding.
    Rle,
    /// zlib, one scan line per block.
    Zips,
    /// zlib, 16 scan lines per block (the default: the size of `zips` at its speed or
    /// better, readable everywhere; deflated at [`ExrOptions::zip_level`]).
    #[default]
    Zip,
    /// Wavelet and Huffman, 32 lines per block.
    Piz,
}

impl ExrCompression {
    /// The word, as the flag and the manifest spell it (the library's).
    pub fn name(self) -> &'static str {
        lib_exr::ExrCompression::from(self).name()
    }
}

impl From<ExrCompression> for lib_exr::ExrCompression {
    fn from(c: ExrCompression) -> Self {
        match c {
            ExrCompression::None => Self::None,
            ExrCompression::Rle => Self::Rle,
            ExrCompression::Zips => Self::Zips,
            ExrCompression::Zip => Self::Zip,
            ExrCompression::Piz => Self::Piz,
        }
    }
}

/// What a plan minimises, the `--plan` choice of `field` and `bench field` (docs/gpu.md, "Long
/// rows only where they pay").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum PlanGoal {
    /// The kernel time, as `bench field` measures it: rows of 16 nodes wherever they evaluate
    /// fewer points.
    #[default]
    Throughput,
    /// This run's wall time, compiling included: rows of 16 nodes only where they save more
    /// evaluations than their pipelines cost to compile.
    SingleRun,
}

impl PlanGoal {
    /// The word, as the flag and the manifest spell it (the library's).
    pub fn name(self) -> &'static str {
        lib_engine::PlanGoal::from(self).name()
    }
}

impl From<PlanGoal> for lib_engine::PlanGoal {
    fn from(p: PlanGoal) -> Self {
        match p {
            PlanGoal::Throughput => Self::Throughput,
            PlanGoal::SingleRun => Self::SingleRun,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    /// Every mirror's variant is spelt as the library spells the value it converts into, and
    /// the defaults agree: a word the CLI takes parses the same in the library.
    fn same_words<M, L>(mirror: &[M], lib_default: L)
    where
        M: ValueEnum + Copy + Default + Into<L>,
        L: std::str::FromStr + PartialEq + std::fmt::Debug + Copy,
        <L as std::str::FromStr>::Err: std::fmt::Debug,
    {
        for &m in mirror {
            let word = m.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(word.parse::<L>().unwrap(), m.into(), "{word}");
        }
        assert_eq!(M::default().into(), lib_default);
    }

    #[test]
    fn the_mirrors_spell_every_value_as_the_library_does() {
        same_words(Backend::value_variants(), lib_engine::Backend::default());
        same_words(
            ExrCompression::value_variants(),
            lib_exr::ExrCompression::default(),
        );
        same_words(PlanGoal::value_variants(), lib_engine::PlanGoal::default());
        assert_eq!(
            Backend::value_variants().len(),
            lib_engine::Backend::ALL.len()
        );
        assert_eq!(
            ExrCompression::value_variants().len(),
            lib_exr::ExrCompression::ALL.len()
        );
        assert_eq!(
            PlanGoal::value_variants().len(),
            lib_engine::PlanGoal::ALL.len()
        );
    }
}

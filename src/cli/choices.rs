//! The command line's value choices: clap parses the library's own choices
//! ([`magswarm::engine::Backend`], [`magswarm::output::exr_map::ExrCompression`],
//! [`magswarm::engine::PlanGoal`]), which carry no clap, through [`choice`], which lists each
//! value's word and help as the library writes them ([`magswarm::choice::Choice`]). No mirror
//! of a library enum is kept here, so a value added to the library is on the command line at
//! once.

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use magswarm::choice::Choice;

pub use magswarm::engine::{Backend, PlanGoal};
pub use magswarm::output::exr_map::ExrCompression;

/// clap's parser of the library choice `T`: its words, each with its help in `--help`, parsed
/// into the library's value (a word clap rejects names the possible values).
pub fn choice<T: Choice>() -> impl TypedValueParser<Value = T> {
    let words = T::all()
        .iter()
        .map(|&(_, word, help)| PossibleValue::new(word).help(help));
    PossibleValuesParser::new(words)
        .map(|word| magswarm::choice::parse::<T>("value", &word).expect("clap took only its words"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Line {
        #[arg(long, value_parser = choice::<Backend>(), default_value_t = Backend::Auto)]
        backend: Backend,
        #[arg(long, value_parser = choice::<ExrCompression>(), default_value_t)]
        exr_compression: ExrCompression,
        #[arg(long, value_parser = choice::<PlanGoal>(), default_value_t = PlanGoal::SingleRun)]
        plan: PlanGoal,
    }

    /// Every word of every choice parses into its value, the defaults are the words clap
    /// shows, and a wrong word is refused naming the possible values.
    #[test]
    fn every_word_parses_into_the_library_value() {
        let line = Line::try_parse_from(["x"]).unwrap();
        assert_eq!(
            (line.backend, line.exr_compression, line.plan),
            (Backend::Auto, ExrCompression::Zip, PlanGoal::SingleRun)
        );
        for &(value, word, _) in &Backend::ALL {
            let line = Line::try_parse_from(["x", "--backend", word]).unwrap();
            assert_eq!(line.backend, value, "{word}");
        }
        for &(value, word, _) in &ExrCompression::ALL {
            let line = Line::try_parse_from(["x", "--exr-compression", word]).unwrap();
            assert_eq!(line.exr_compression, value, "{word}");
        }
        for &(value, word, _) in &PlanGoal::ALL {
            let line = Line::try_parse_from(["x", "--plan", word]).unwrap();
            assert_eq!(line.plan, value, "{word}");
        }
        let err = Line::try_parse_from(["x", "--backend", "GPU"])
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("auto, gpu, cpu"), "{err}");
    }
}

//! Where the evaluation of chunks spent its time (`bench field --breakdown`).

use crate::gpu::kernel::Kernel;

/// Where the evaluation of chunks spent its time, s (`magswarm bench field --breakdown`;
/// [`super::FieldRun::run_all_profiled`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChunkProfile {
    /// The points narrowed to float32 and queued for upload.
    pub upload: f64,
    /// The plan: the mode and orders of every group of points and magnet.
    pub plan: f64,
    /// Pipelines (compiled where missing), work lists, uniforms, bind groups, clearing the
    /// sums.
    pub encode: f64,
    /// The dispatches on the device, each submitted and waited for alone (so the sum is a
    /// little over a pipelined run's).
    pub device: f64,
    /// Copying the results to the readable buffer, mapping it and copying them out.
    pub readback: f64,
    /// Per kernel, in order of first use: its dispatches, work items and seconds.
    pub kernels: Vec<KernelTime>,
}

/// One kernel's share of a [`ChunkProfile`].
#[derive(Debug, Clone, PartialEq)]
pub struct KernelTime {
    /// The specialised pipeline.
    pub kernel: Kernel,
    /// Dispatches of it (one per magnet and chunk at most, or one per chunk).
    pub dispatches: usize,
    /// Work items over those dispatches (groups of 64 points, once per magnet).
    pub items: usize,
    /// Seconds on the device.
    pub seconds: f64,
    /// Wall time its pipeline took to compile on its thread in this process, s
    /// ([`FieldPipeline::pipeline_compile_seconds`]); None if another pipeline object compiled
    /// it.
    pub compile_seconds: Option<f64>,
}

impl ChunkProfile {
    /// One dispatch of `kernel` over `items` work items took `seconds`.
    pub(super) fn add_kernel(&mut self, kernel: Kernel, items: usize, seconds: f64) {
        match self.kernels.iter_mut().find(|k| k.kernel == kernel) {
            Some(k) => {
                k.dispatches += 1;
                k.items += items;
                k.seconds += seconds;
            }
            None => self.kernels.push(KernelTime {
                kernel,
                dispatches: 1,
                items,
                seconds,
                compile_seconds: None,
            }),
        }
    }

    /// Seconds of all stages.
    pub fn total(&self) -> f64 {
        self.upload + self.plan + self.encode + self.device + self.readback
    }
}

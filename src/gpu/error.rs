//! Typed errors of the GPU path.

use thiserror::Error;

/// Why GPU work could not be done.
#[derive(Debug, Error)]
pub enum GpuError {
    /// No adapter at all (no Vulkan/Metal/DX12 driver; install mesa-vulkan-drivers for lavapipe).
    #[error("no GPU adapter found ({0}); install a Vulkan driver (e.g. Debian's mesa-vulkan-drivers for lavapipe) or use --backend cpu")]
    NoAdapter(String),
    /// `WGPU_BACKEND` excluded every adapter the machine has.
    #[error("no GPU adapter on the backends WGPU_BACKEND=`{filter}` selects; without that filter this machine has: {available}; unset WGPU_BACKEND, change it, or use --backend cpu")]
    FilteredOut {
        /// The variable's value.
        filter: String,
        /// The adapters on all backends.
        available: String,
    },
    /// An adapter-selecting variable has a value wgpu does not know (wgpu ignores it silently).
    #[error("{var}=`{value}` is not understood; allowed: {allowed}")]
    BadEnvironment {
        /// The variable.
        var: &'static str,
        /// Its value.
        value: String,
        /// What it may be.
        allowed: String,
    },
    /// `WGPU_ADAPTER_NAME` names no adapter.
    #[error("WGPU_ADAPTER_NAME=`{wanted}` matches no adapter; available: {available}")]
    NoMatchingAdapter {
        /// The requested name.
        wanted: String,
        /// What there is.
        available: String,
    },
    /// The device could not be opened.
    #[error("cannot open the GPU device: {0}")]
    RequestDevice(String),
    /// A shader or pipeline failed validation on the device.
    #[error("GPU pipeline `{name}` failed: {message}")]
    Pipeline {
        /// Pipeline name.
        name: String,
        /// The driver's message.
        message: String,
    },
    /// Waiting for or reading back results failed.
    #[error("GPU readback failed: {0}")]
    Readback(String),
    /// The device reported a validation error (wgpu's message); a bug or a limit magswarm did
    /// not foresee, reported instead of wgpu's panic.
    #[error(
        "the GPU device refused {what}: {message}; --backend cpu runs the same job on the f64 path"
    )]
    Device {
        /// The work.
        what: String,
        /// wgpu's message.
        message: String,
    },
    /// The device ran out of memory.
    #[error("the GPU device ran out of memory for {what}; use a smaller job or --backend cpu")]
    OutOfMemory {
        /// The work.
        what: String,
    },
    /// The scene has no magnets (a GPU run needs at least one).
    #[error("the scene has no magnets")]
    NoMagnets,
    /// The swarm has no robots.
    #[error("the swarm has no robots")]
    NoRobots,
    /// `simulation.field = "interpolated"` was asked for, but no tiling of the workspace
    /// meets the interpolation error bound (the workspace comes too close to a magnet).
    #[error(
        "simulation.field = \"interpolated\": no tiling of the workspace with at most \
         {max_nodes} nodes meets the interpolation error bound (the workspace comes too close \
         to a magnet); set simulation.field to \"auto\" or \"direct\""
    )]
    NoTiling {
        /// The most interpolation nodes a tiling may have.
        max_nodes: usize,
    },
    /// A run was used with inputs other than those it was built for (a caller's mistake:
    /// another number of magnets, more points than its capacity).
    #[error("{0}")]
    Mismatch(String),
    /// A request exceeds what the device can do.
    #[error("{0}")]
    Limits(String),
}

impl GpuError {
    /// Whether the error is an adapter-selecting variable the user misspelt: a reason to stop
    /// and say so, never to fall back to the CPU path.
    pub fn is_bad_environment(&self) -> bool {
        matches!(self, Self::BadEnvironment { .. })
    }
}

//! Typed errors of the GPU path.

use thiserror::Error;

/// Why GPU work could not be done.
#[derive(Debug, Error)]
pub enum GpuError {
    /// No adapter at all (no Vulkan/Metal/DX12 driver; install mesa-vulkan-drivers for lavapipe).
    #[error("no GPU adapter found ({0}); install a Vulkan driver (e.g. Debian's mesa-vulkan-drivers for lavapipe) or use --backend cpu")]
    NoAdapter(String),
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
    /// A request exceeds what the device can do.
    #[error("{0}")]
    Limits(String),
}

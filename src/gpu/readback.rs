//! Buffer helpers: storage buffers, dispatch sizes and one readback path (map, poll, cast).

use wgpu::util::DeviceExt;

use super::device::GpuContext;
use super::error::GpuError;

/// Most workgroups per dispatch dimension (WebGPU's and lavapipe's limit).
pub const MAX_GROUPS_PER_DIM: u32 = 65_535;

/// A 2D dispatch covering `groups` workgroups: (x, y) with x <= 65,535.
pub fn dispatch_dims(groups: u32) -> (u32, u32) {
    let x = groups.clamp(1, MAX_GROUPS_PER_DIM);
    (x, groups.div_ceil(x).max(1))
}

/// A storage buffer initialised with `data`.
pub fn storage_init(ctx: &GpuContext, label: &str, data: &[u8]) -> wgpu::Buffer {
    ctx.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: data,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        })
}

/// An uninitialised buffer of `size` bytes.
pub fn buffer(ctx: &GpuContext, label: &str, size: u64, usage: wgpu::BufferUsages) -> wgpu::Buffer {
    ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size.max(16),
        usage,
        mapped_at_creation: false,
    })
}

/// A buffer of `usage` (which must include `COPY_DST` when `bytes` is not empty) holding
/// `bytes`, queued for upload; at least 16 bytes, like [`buffer`].
pub fn filled(
    ctx: &GpuContext,
    label: &str,
    bytes: &[u8],
    usage: wgpu::BufferUsages,
) -> wgpu::Buffer {
    let b = buffer(ctx, label, bytes.len() as u64, usage);
    if !bytes.is_empty() {
        ctx.queue.write_buffer(&b, 0, bytes);
    }
    b
}

/// Copies `bytes` bytes of a mappable staging buffer (already filled by a submitted copy)
/// into `out`, as plain values.
pub fn read_staging<T: bytemuck::Pod>(
    ctx: &GpuContext,
    staging: &wgpu::Buffer,
    bytes: u64,
    out: &mut Vec<T>,
) -> Result<(), GpuError> {
    let slice = staging.slice(..bytes);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    ctx.wait()?;
    rx.recv()
        .map_err(|e| GpuError::Readback(e.to_string()))?
        .map_err(|e| GpuError::Readback(e.to_string()))?;
    {
        let view = slice
            .get_mapped_range()
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        out.clear();
        out.extend_from_slice(bytemuck::cast_slice(&view));
    }
    staging.unmap();
    Ok(())
}

//! `magswarm info`: version, GPU adapters, and the one the environment selects.

use magswarm::gpu::{instance_from_env, list_adapters, GpuContext};

/// Runs `info`.
pub fn run() -> anyhow::Result<()> {
    println!("magswarm {}", env!("CARGO_PKG_VERSION"));
    let instance = instance_from_env();
    let adapters = list_adapters(&instance);
    if adapters.is_empty() {
        println!("adapters: none (install a Vulkan driver, e.g. mesa-vulkan-drivers for lavapipe)");
    } else {
        println!("adapters:");
        for a in &adapters {
            println!("  {a}");
        }
    }
    match GpuContext::from_env(&instance) {
        Ok(ctx) => {
            let l = ctx.device.limits();
            println!("chosen: {}", ctx.summary);
            println!(
                "  max storage binding {} MiB, max uniform binding {} KiB, max workgroups per \
                 dimension {}",
                l.max_storage_buffer_binding_size / (1 << 20),
                l.max_uniform_buffer_binding_size / 1024,
                l.max_compute_workgroups_per_dimension
            );
        }
        Err(e) => println!("chosen: none ({e}); --backend auto will use the CPU path"),
    }
    println!("selection: WGPU_BACKEND (vulkan, metal, dx12), WGPU_ADAPTER_NAME (substring), WGPU_POWER_PREF");
    Ok(())
}

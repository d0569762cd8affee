//! The GPU side: the wgpu device and the WGSL twin of the CPU reference (`crate::sim`), stepped on
//! burn tensors. The kernels are in `shaders/` beside this file; every WGSL function has a Rust
//! twin of the same name in `crate::sim`.
//!
//! - [`device`]: `--device auto|gpu|software|cpu`, adapters and their limits.
//! - [`kernels`]: the shader sources and the constants they share with the CPU reference.
//! - [`launch`]: one kernel-launch path and one host-readback helper.
//! - [`wgsl_env`]: the WGSL environment.

pub mod device;
pub mod kernels;
pub mod launch;
pub mod wgsl_env;

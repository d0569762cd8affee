//! The GPU side: the wgpu device and the WGSL twin of the CPU reference (`crate::sim`), stepped on
//! burn tensors. The kernels are in `shaders/` beside this file; every WGSL function has a Rust
//! twin of the same name in `crate::sim`.
//!
//! - [`device`]: `--device auto|gpu|software|cpu`, adapters and their limits.
//! - [`wgsl_env`]: the WGSL environment, its kernels and their launches.

pub mod device;
pub mod wgsl_env;

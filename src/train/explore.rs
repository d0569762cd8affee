//! Exploration during training: uniformly random actions until learning starts, then the
//! deterministic policy plus Ornstein–Uhlenbeck noise (eq. 24) — on the host on the CPU path, on
//! the device next to the WGSL environment on the GPU path.

use burn::tensor::{Device, Tensor};

use crate::gpu::launch::{host, to_device};
use crate::learn::noise::{OuDevice, OuNoise};
use crate::vec_env::Transition;

/// Per-environment OU scales: `ou_sigma` on the first row to `ou_sigma_max` on the last, evenly.
pub fn sigmas(n: usize, lo: f32, hi: f32) -> Vec<f32> {
    (0..n)
        .map(|i| {
            if n > 1 {
                lo + (hi - lo) * i as f32 / (n - 1) as f32
            } else {
                lo
            }
        })
        .collect()
}

/// The noise processes, where the environment is.
pub enum Noise {
    /// On the host (CPU path).
    Host(OuNoise),
    /// On the wgpu device (GPU path).
    Device(OuDevice),
}

impl Noise {
    /// Noisy actions for decision `step` from the policy's (`n × m`); rows whose episode ended
    /// in `prev` (every row before the first step) restart their process.
    pub fn apply(
        &mut self,
        step: u32,
        policy: Tensor<2>,
        prev: Option<&Transition>,
        device: &Device,
    ) -> Tensor<2> {
        let [n, m] = policy.dims();
        match self {
            Noise::Host(ou) => {
                let ended = prev.map_or(vec![true; n], |s| s.ended.clone());
                let p = host(policy);
                to_device(ou.apply(step, &p, &ended), n, m, device)
            }
            Noise::Device(ou) => {
                let done = prev
                    .and_then(|s| s.device_done.clone())
                    .unwrap_or_else(|| Tensor::<1>::ones([n * 4], device));
                ou.apply(step, policy.reshape([n * m]), done)
                    .reshape([n, m])
            }
        }
    }
}

//! Ornstein–Uhlenbeck exploration noise, paper eq. 24: `N_{k+1} = N_k + α(μ − N_k) + σ·N(0, 1)`,
//! one process per environment row and action component, restarted at 0 when the row's episode
//! ends, added to the actor's output and clipped to `[-1, 1]`. σ may differ per row (per-environment
//! noise scales, in the manner of FastTD3).
//!
//! [`OuNoise`] is the CPU reference; [`OuDevice`] runs the same update on a wgpu device
//! (`shaders/ou_noise.wgsl`, twin function `ou_step`). Draws: stream `Exploration`, keyed by
//! `(seed, row, step)`, index = action component.

use burn::backend::wgpu::CubeTensor;
use burn::tensor::{Device, Tensor, TensorData};

use crate::gpu::kernels::Kernel;
use crate::gpu::launch::{bytes, empty, host, launch, primitive, tensor};
use crate::sim::rng::{Key, Stream, normal};

/// One OU update. Twin: `ou_step`.
#[inline]
pub fn ou_step(x: f32, alpha: f32, mu: f32, sigma: f32, z: f32) -> f32 {
    x + alpha * (mu - x) + sigma * z
}

/// OU noise for `rows × per_row` action components, on the host.
#[derive(Clone, Debug)]
pub struct OuNoise {
    /// Run seed.
    pub seed: u64,
    /// Mean reversion `α_OU` (Table 3: 0.15).
    pub alpha: f32,
    /// Mean `μ_OU` (Table 3: 0).
    pub mu: f32,
    /// Per-row scale `σ_OU`.
    pub sigma: Vec<f32>,
    /// Current noise, `rows × per_row`.
    pub state: Vec<f32>,
    per_row: usize,
}

impl OuNoise {
    /// Zero-started processes for `rows` rows of `per_row` components each.
    pub fn new(
        seed: u64,
        rows: usize,
        per_row: usize,
        alpha: f32,
        mu: f32,
        sigma: Vec<f32>,
    ) -> Self {
        assert_eq!(sigma.len(), rows);
        OuNoise {
            seed,
            alpha,
            mu,
            sigma,
            state: vec![0.0; rows * per_row],
            per_row,
        }
    }

    /// Advances every process for decision `step`, restarting rows whose episode ended
    /// (`ended[row]`), and returns `clamp(policy + noise, -1, 1)`.
    pub fn apply(&mut self, step: u32, policy: &[f32], ended: &[bool]) -> Vec<f32> {
        let m = self.per_row;
        let mut out = vec![0.0; policy.len()];
        for (row, e) in ended.iter().enumerate() {
            let key = Key::new(self.seed, row as u32, step);
            for j in 0..m {
                let i = row * m + j;
                let x = if *e { 0.0 } else { self.state[i] };
                let x = ou_step(
                    x,
                    self.alpha,
                    self.mu,
                    self.sigma[row],
                    normal(key, Stream::Exploration, j as u32),
                );
                self.state[i] = x;
                out[i] = (policy[i] + x).clamp(-1.0, 1.0);
            }
        }
        out
    }
}

/// The same processes on a wgpu device: state, scales and outputs stay there.
pub struct OuDevice {
    seed: u64,
    alpha: f32,
    mu: f32,
    rows: usize,
    per_row: usize,
    state: CubeTensor,
    sigma: CubeTensor,
}

impl OuDevice {
    /// Zero-started processes on `device`.
    pub fn new(
        device: &Device,
        seed: u64,
        rows: usize,
        per_row: usize,
        alpha: f32,
        mu: f32,
        sigma: &[f32],
    ) -> Self {
        assert_eq!(sigma.len(), rows);
        let state = primitive(Tensor::<1>::zeros([rows * per_row], device));
        let sigma = primitive(Tensor::<1>::from_data(
            TensorData::new(sigma.to_vec(), [rows]),
            device,
        ));
        OuDevice {
            seed,
            alpha,
            mu,
            rows,
            per_row,
            state,
            sigma,
        }
    }

    /// Advances the processes for decision `step` (restarting rows that `done` — the env's
    /// `n × 4` flags of the last step — marks as ended) and returns the noisy, clipped actions.
    pub fn apply(&mut self, step: u32, policy: Tensor<1>, done: Tensor<1>) -> Tensor<1> {
        let n = self.rows * self.per_row;
        assert_eq!(policy.dims()[0], n);
        let policy = burn::backend::wgpu::into_contiguous(primitive(policy));
        let done = burn::backend::wgpu::into_contiguous(primitive(done));
        let s = &self.state;
        let words: [u32; 8] = [
            self.seed as u32,
            (self.seed >> 32) as u32,
            step,
            self.rows as u32,
            self.per_row as u32,
            self.alpha.to_bits(),
            self.mu.to_bits(),
            0,
        ];
        let params = bytes(s, bytemuck::cast_slice(&words));
        let out = empty(s, n);
        launch(
            Kernel::OuNoise,
            64,
            n,
            &[&params, s, &policy, &self.sigma, &done, &out],
        );
        tensor(out)
    }

    /// The current noise, copied to the host.
    pub fn read_state(&self) -> Vec<f32> {
        host(tensor(self.state.clone()))
    }
}

#[cfg(test)]
mod tests {
    //! Eq. 24's process has the stationary standard deviation σ / √(1 − (1 − α)²) and restarts at 0
    //! with each episode.
    use super::*;

    #[test]
    fn stationary_spread_matches_the_ar1_law() {
        let (alpha, sigma) = (0.15f32, 0.2f32);
        let rows = 2000;
        let mut ou = OuNoise::new(3, rows, 2, alpha, 0.0, vec![sigma; rows]);
        let policy = vec![0.0; rows * 2];
        let ended = vec![false; rows];
        for k in 1..=60 {
            ou.apply(k, &policy, &ended);
        }
        let var = ou.state.iter().map(|x| (*x as f64).powi(2)).sum::<f64>() / ou.state.len() as f64;
        let want = (sigma * sigma) as f64 / (1.0 - (1.0 - alpha as f64).powi(2));
        assert!(
            (var / want - 1.0).abs() < 0.08,
            "variance {var}, AR(1) law {want}"
        );
    }

    #[test]
    fn ended_rows_restart_and_actions_are_clipped() {
        let mut ou = OuNoise::new(1, 2, 2, 0.15, 0.0, vec![5.0, 5.0]);
        ou.apply(1, &[0.0; 4], &[false, false]);
        let before = ou.state.clone();
        let a = ou.apply(2, &[0.9; 4], &[true, false]);
        assert!(a.iter().all(|x| (-1.0..=1.0).contains(x)));
        // Row 0 restarted: its new value is one innovation from 0, not from `before`.
        let key = Key::new(1, 0, 2);
        assert_eq!(
            ou.state[0],
            ou_step(0.0, 0.15, 0.0, 5.0, normal(key, Stream::Exploration, 0))
        );
        assert_ne!(
            ou.state[2],
            ou_step(
                0.0,
                0.15,
                0.0,
                5.0,
                normal(Key::new(1, 1, 2), Stream::Exploration, 0)
            )
        );
        assert_ne!(before[0], 0.0);
    }
}

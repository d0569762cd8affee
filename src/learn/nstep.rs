//! n-step returns (`train.td3.n_step`; issue 13, item 2): the collector keeps each agent's last
//! `n` steps and hands the replay, per environment row, the transition of the oldest one with
//! `R = Σ_{j<m} γ^j r_j` over the `m ≤ n` steps until its episode ended (or the window's end),
//! `s'` the state reached after them, and the bootstrap factor `D = γ^m` (0 if the episode
//! terminated) that both learner engines apply to `min(Q1', Q2')(s', ·)`. An episode's end inside
//! the window cuts the sum there; the steps after it belong to the next episode and are emitted
//! when they are the oldest. All of it is tensor arithmetic on the learner's device, masks instead
//! of branches, so the CPU and the wgpu paths run the same code. With `n = 1` it is the one-step
//! transition `(r, s', γ(1 − terminated))`, bit for bit.

use std::collections::VecDeque;

use burn::tensor::Tensor;

use crate::learn::td3::Batch;

/// One batched step of one agent's rows (`rows × ·` each).
#[derive(Clone, Debug)]
pub struct Step {
    /// Observations acted on.
    pub obs: Tensor<2>,
    /// Actions taken, in `[-1, 1]`.
    pub act: Tensor<2>,
    /// Rewards, `rows × 1`.
    pub reward: Tensor<2>,
    /// Observations of the state reached (before any auto-reset).
    pub next_obs: Tensor<2>,
    /// 1 where the step terminated its episode, `rows × 1`.
    pub terminated: Tensor<2>,
    /// 1 where the step ended its episode (terminated or truncated), `rows × 1`; needed for
    /// `n > 1` only.
    pub ended: Option<Tensor<2>>,
    /// Demonstration flags (`train.guide_envs`), `rows × 1`.
    pub demo: Option<Tensor<2>>,
}

impl Step {
    /// The one-step transition: `D = γ (1 − terminated)`.
    pub fn one_step(self, gamma: f32) -> Batch {
        Batch {
            discount: self.terminated.neg().add_scalar(1.0).mul_scalar(gamma),
            obs: self.obs,
            act: self.act,
            reward: self.reward,
            next_obs: self.next_obs,
            demo: self.demo,
        }
    }
}

/// The window of one agent's last `n` steps.
pub struct NStep {
    n: usize,
    gamma: f32,
    window: VecDeque<Step>,
}

impl NStep {
    /// An empty window for `n`-step returns (`n ≥ 1`) under discount `gamma`.
    pub fn new(n: usize, gamma: f32) -> Self {
        assert!(n >= 1, "n-step returns need n >= 1");
        NStep {
            n,
            gamma,
            window: VecDeque::with_capacity(n),
        }
    }

    /// Adds a step; returns the transitions of the oldest step in the window once it holds `n`
    /// (none while it fills, e.g. after a resume).
    pub fn push(&mut self, step: Step) -> Option<Batch> {
        if self.n == 1 {
            return Some(step.one_step(self.gamma));
        }
        self.window.push_back(step);
        if self.window.len() < self.n {
            return None;
        }
        let out = self.aggregate();
        self.window.pop_front();
        Some(out)
    }

    /// The oldest step's `n`-step transition.
    fn aggregate(&self) -> Batch {
        let first = &self.window[0];
        let mut alive = first.reward.ones_like();
        let mut ret = first.reward.zeros_like();
        let mut next_obs = first.next_obs.zeros_like();
        let mut discount = first.reward.zeros_like();
        let mut g = 1.0f32;
        let last = self.window.len() - 1;
        for (j, s) in self.window.iter().enumerate() {
            ret = ret + alive.clone() * s.reward.clone().mul_scalar(g);
            g *= self.gamma;
            // Where this step ends the sum: its episode ended here, or the window does.
            let stop = if j == last {
                alive.clone()
            } else {
                let ended = s
                    .ended
                    .clone()
                    .expect("n-step windows need the `ended` flags");
                alive.clone() * ended
            };
            next_obs = next_obs + s.next_obs.clone() * stop.clone();
            discount =
                discount + stop.clone() * s.terminated.clone().neg().add_scalar(1.0).mul_scalar(g);
            alive = alive - stop;
        }
        Batch {
            obs: first.obs.clone(),
            act: first.act.clone(),
            reward: ret,
            next_obs,
            discount,
            demo: first.demo.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    fn col(v: &[f32], dev: &Device) -> Tensor<2> {
        Tensor::<2>::from_data(TensorData::new(v.to_vec(), [v.len(), 1]), dev)
    }

    fn host(t: &Tensor<2>) -> Vec<f32> {
        t.clone().into_data().as_slice::<f32>().unwrap().to_vec()
    }

    /// Against a per-row loop: random rewards, episode ends of both kinds, n = 3 over 12 steps.
    #[test]
    fn n_step_returns_match_a_per_row_reference_and_cut_at_episode_ends() {
        let dev = Device::flex();
        let (rows, steps, n, gamma) = (5usize, 12usize, 3usize, 0.9f32);
        let draw = |t: usize, i: usize, salt: u32| {
            crate::sim::rng::uniform01(
                crate::sim::rng::Key::new(t as u64, salt, i as u32),
                crate::sim::rng::Stream::Learner,
                0,
            )
        };
        let mut seq = Vec::new();
        for t in 0..steps {
            let r: Vec<f32> = (0..rows).map(|i| draw(t, i, 1) - 0.5).collect();
            let u: Vec<f32> = (0..rows).map(|i| draw(t, i, 2)).collect();
            let term: Vec<f32> = u.iter().map(|u| (*u < 0.15) as u8 as f32).collect();
            let ended: Vec<f32> = u.iter().map(|u| (*u < 0.3) as u8 as f32).collect();
            // next_obs encodes (t, row) so the bootstrap state can be identified.
            let next: Vec<f32> = (0..rows).map(|i| (100 * t + i) as f32).collect();
            let obs: Vec<f32> = (0..rows).map(|i| (1000 * t + i) as f32).collect();
            seq.push((obs, r, next, term, ended));
        }
        let mut w = NStep::new(n, gamma);
        for t in 0..steps {
            let (obs, r, next, term, ended) = &seq[t];
            let out = w.push(Step {
                obs: col(obs, &dev),
                act: col(obs, &dev),
                reward: col(r, &dev),
                next_obs: col(next, &dev),
                terminated: col(term, &dev),
                ended: Some(col(ended, &dev)),
                demo: None,
            });
            if t + 1 < n {
                assert!(out.is_none(), "step {t}: the window is still filling");
                continue;
            }
            let b = out.unwrap();
            let t0 = t + 1 - n;
            let (ret, nx, disc, ob) = (
                host(&b.reward),
                host(&b.next_obs),
                host(&b.discount),
                host(&b.obs),
            );
            for i in 0..rows {
                let (mut want_r, mut g, mut k) = (0.0f32, 1.0f32, t0);
                loop {
                    want_r += g * seq[k].1[i];
                    g *= gamma;
                    if seq[k].4[i] == 1.0 || k == t {
                        break;
                    }
                    k += 1;
                }
                let want_d = if seq[k].3[i] == 1.0 { 0.0 } else { g };
                assert_eq!(ob[i], seq[t0].0[i]);
                assert!(
                    (ret[i] - want_r).abs() < 1e-6,
                    "t0 {t0} row {i}: R {} vs {want_r}",
                    ret[i]
                );
                assert_eq!(nx[i], seq[k].2[i], "t0 {t0} row {i}: bootstrap state");
                assert!(
                    (disc[i] - want_d).abs() < 1e-6,
                    "t0 {t0} row {i}: D {} vs {want_d}",
                    disc[i]
                );
            }
        }
    }

    #[test]
    fn one_step_is_reward_next_state_and_gamma_where_not_terminated() {
        let dev = Device::flex();
        let mut w = NStep::new(1, 0.97);
        let b = w
            .push(Step {
                obs: col(&[1.0, 2.0], &dev),
                act: col(&[0.5, -0.5], &dev),
                reward: col(&[0.25, -1.0], &dev),
                next_obs: col(&[3.0, 4.0], &dev),
                terminated: col(&[0.0, 1.0], &dev),
                ended: None,
                demo: None,
            })
            .unwrap();
        assert_eq!(host(&b.reward), vec![0.25, -1.0]);
        assert_eq!(host(&b.next_obs), vec![3.0, 4.0]);
        assert_eq!(host(&b.discount), vec![0.97, 0.0]);
    }
}

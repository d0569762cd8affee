//! What one TD3 update takes and reports, the same for both engines (burn's autodiff and the
//! hand-written CPU update).

use burn::tensor::Tensor;

/// A sampled mini-batch, on the learner's (non-autodiff) device.
#[derive(Clone, Debug)]
pub struct Batch {
    /// `B × obs_dim`.
    pub obs: Tensor<2>,
    /// `B × act_dim`, in `[-1, 1]`.
    pub act: Tensor<2>,
    /// `B × 1`.
    pub reward: Tensor<2>,
    /// `B × obs_dim`: the observation the step reached (the env's `final_obs`).
    pub next_obs: Tensor<2>,
    /// `B × 1`: the factor of the bootstrapped value in the TD target: `γ^k` for a `k`-step
    /// return (`train.td3.n_step`) that ended without termination (a truncation bootstraps),
    /// 0 where the episode terminated within it.
    pub discount: Tensor<2>,
    /// `B × 1`: 1 where the action was a demonstration's (`train.guide_envs`); `None` = none.
    pub demo: Option<Tensor<2>>,
}

/// Losses of one update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    /// Mean of the two critics' squared TD errors.
    pub critic_loss: f32,
    /// `−mean Q1(s, μ(s))`, when the actor was updated this time.
    pub actor_loss: Option<f32>,
    /// Mean Q1 on the batch.
    pub q_mean: f32,
}

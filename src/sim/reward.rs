//! The reward terms of eqs 11–19, kept separate so each can be logged, plus the two terminal terms
//! the paper leaves out (a goal bonus and a failure penalty; weight 0 restores the paper).
//!
//! A vehicle's reward is `Σ_k w_k · term_k` over [`TERMS`]; the env returns the unweighted terms
//! too (`StepOutput::terms`), so `reward/<term>` can be logged per agent. Twin functions in WGSL
//! carry the same names.

use serde::{Deserialize, Serialize};

/// Names of the reward terms, in the order of the `terms` arrays (the `reward/<name>` metrics).
pub const TERMS: [&str; NUM_TERMS] = [
    "target",
    "obstacle",
    "collision_avoid",
    "thrust",
    "rudder",
    "distance",
    "angle",
    "goal",
    "failure",
    "speed",
    "rudder_change",
];
/// Number of reward terms.
pub const NUM_TERMS: usize = 11;

/// Index of each term in [`TERMS`].
#[allow(missing_docs)]
pub mod term {
    pub const TARGET: usize = 0;
    pub const OBSTACLE: usize = 1;
    pub const COLLISION_AVOID: usize = 2;
    pub const THRUST: usize = 3;
    pub const RUDDER: usize = 4;
    pub const DISTANCE: usize = 5;
    pub const ANGLE: usize = 6;
    pub const GOAL: usize = 7;
    pub const FAILURE: usize = 8;
    pub const SPEED: usize = 9;
    pub const RUDDER_CHANGE: usize = 10;
}

/// Weights of the reward terms and the safety margin (the paper gives no values; see MODEL.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// `w_A`, weight of the leader's heading-to-target term `−|λ_LG − ψ_L|` (eq. 11), 1/rad (default: 1.0)
    pub w_target: f32,
    /// `w_OA`, weight of the obstacle term (eq. 12 or 13), 1/m (default: 0.2)
    pub w_obstacle: f32,
    /// `w_CA`, weight of the AUV–AUV term (eq. 14), 1/m (default: 0.2)
    pub w_collision_avoid: f32,
    /// `w_E1`, weight of `−|X_prop| / X_max` (eq. 15) (default: 0.05)
    pub w_thrust: f32,
    /// `w_E2`, weight of `−|δ_r| / δ_max` (eq. 15) (default: 0.05)
    pub w_rudder: f32,
    /// `w_Fd`, weight of the follower's scaled distance error (eq. 17) (default: 1.0)
    pub w_distance: f32,
    /// `w_FA`, weight of the follower's angle error (eq. 18), 1/rad (default: 1.0)
    pub w_angle: f32,
    /// Bonus to the leader on reaching the target (not in the paper) (default: 50.0)
    pub w_goal: f32,
    /// Penalty to a vehicle that collides or leaves the arena (not in the paper) (default: 50.0)
    pub w_failure: f32,
    /// `d_safe`, the safety margin beyond the shell (eqs 12–14), m (default: 5.0)
    pub d_safe: f32,
    /// Weight of the leader's speed term `−|V_L − V_d| / V_d` (not in the paper: without it the
    /// leader may outrun its followers, which cannot then keep formation) (default: 0.5)
    pub w_speed: f32,
    /// Weight of `−|δ_r(t) − δ_r(t−1)| / (2 δ_max)`, the change of the rudder command since the
    /// vehicle's previous decision (0 at an episode's first, from a centred rudder); not in the
    /// paper, against rudder chatter (MODEL.md) (default: 0.0)
    pub w_rudder_change: f32,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            w_target: 1.0,
            w_obstacle: 0.2,
            w_collision_avoid: 0.2,
            w_thrust: 0.05,
            w_rudder: 0.05,
            w_distance: 1.0,
            w_angle: 1.0,
            w_goal: 50.0,
            w_failure: 50.0,
            d_safe: 5.0,
            w_speed: 0.5,
            w_rudder_change: 0.0,
        }
    }
}

impl RewardConfig {
    /// The weights in [`TERMS`] order.
    pub fn weights(&self) -> [f32; NUM_TERMS] {
        [
            self.w_target,
            self.w_obstacle,
            self.w_collision_avoid,
            self.w_thrust,
            self.w_rudder,
            self.w_distance,
            self.w_angle,
            self.w_goal,
            self.w_failure,
            self.w_speed,
            self.w_rudder_change,
        ]
    }
}

/// The rudder-change term: `−|δ − δ_prev| / (2 δ_max)`, in [−1, 0]. Twin: `rudder_change`.
#[inline]
pub fn rudder_change(delta: f32, delta_prev: f32, delta_max: f32) -> f32 {
    -(delta - delta_prev).abs() / (2.0 * delta_max)
}

/// Penalty of eqs 12–14: 0 beyond `d_avoid`, `−|d_avoid − d|` inside. Twin: `avoid_penalty`.
#[inline]
pub fn avoid_penalty(d: f32, d_avoid: f32) -> f32 {
    if d > d_avoid {
        0.0
    } else {
        -(d_avoid - d).abs()
    }
}

/// Weighted sum of the terms. Twin: `total_reward`.
#[inline]
pub fn total_reward(terms: &[f32; NUM_TERMS], weights: &[f32; NUM_TERMS]) -> f32 {
    let mut s = 0.0;
    for k in 0..NUM_TERMS {
        s += weights[k] * terms[k];
    }
    s
}

#[cfg(test)]
mod tests {
    //! Eqs 12–14 by hand: zero outside the avoidance radius, linear inside, and the weighted sum.
    use super::*;

    #[test]
    fn avoid_penalty_is_zero_outside_and_linear_inside() {
        assert_eq!(avoid_penalty(20.0, 19.5), 0.0);
        assert_eq!(avoid_penalty(19.5, 19.5), 0.0);
        assert_eq!(avoid_penalty(15.0, 19.5), -4.5);
        assert_eq!(avoid_penalty(0.0, 11.0), -11.0);
    }

    #[test]
    fn total_reward_weights_every_term() {
        let mut terms = [0.0; NUM_TERMS];
        for (k, t) in terms.iter_mut().enumerate() {
            *t = -(k as f32 + 1.0);
        }
        let w = RewardConfig::default().weights();
        let want: f32 = (0..NUM_TERMS).map(|k| w[k] * terms[k]).sum();
        assert_eq!(total_reward(&terms, &w), want);
        let mut only_goal = [0.0; NUM_TERMS];
        only_goal[term::GOAL] = 1.0;
        assert_eq!(total_reward(&only_goal, &w), 50.0);
    }
}

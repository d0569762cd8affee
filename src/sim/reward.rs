//! The reward terms of eqs 11–19, kept separate so each can be logged, plus the two terminal terms
//! the paper leaves out (a goal bonus and a failure penalty; weight 0 restores the paper).
//!
//! A vehicle's reward is `Σ_k w_k · term_k` over [`TERMS`]; the env returns the unweighted terms
//! too (`StepOutput::terms`), so `reward/<term>` can be logged per agent. Twin functions in WGSL
//! carry the same names.

pub use crate::config::{NUM_TERMS, RewardConfig, TERMS};
use crate::sim::geometry::{formation_geometry, wrap_pi};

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

/// The rudder-change term: `−|δ − δ_prev| / (2 δ_max)`, in [−1, 0]. Twin: `rudder_change`.
#[inline]
pub fn rudder_change(delta: f32, delta_prev: f32, delta_max: f32) -> f32 {
    -(delta - delta_prev).abs() / (2.0 * delta_max)
}

/// Eqs 17 and 18 of a follower at `(fx, fy)` against its leader's pose `(lx, ly, lψ)`:
/// `(−|(d − d_des)/d_des|, −|wrap(λ − λ_des)|)`. Twin: `formation_terms`.
#[inline]
pub fn formation_terms(
    lx: f32,
    ly: f32,
    lpsi: f32,
    fx: f32,
    fy: f32,
    d_des: f32,
    a_des: f32,
) -> (f32, f32) {
    let (d, lam) = formation_geometry(lx, ly, lpsi, fx, fy);
    (-((d - d_des) / d_des).abs(), -wrap_pi(lam - a_des).abs())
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

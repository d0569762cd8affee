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

/// The speed through the water at which a follower holding the slot at `d_des`, `a_des` (rad,
/// from the heading) of a vehicle in state `s` (`[x, y, ψ, u, v, r]`) must fly under a current of
/// `vc` m/s toward `bc` rad: the slot's velocity is the vehicle's plus `r` times the slot's
/// offset turned by 90°, less the current. Twin: `slot_speed`.
#[inline]
pub fn slot_speed(s: &[f32; 6], d_des: f32, a_des: f32, vc: f32, bc: f32) -> f32 {
    let (sp, cp) = s[2].sin_cos();
    let (sa, ca) = (s[2] + a_des).sin_cos();
    let wx = cp * s[3] - sp * s[4] - s[5] * d_des * sa - vc * bc.cos();
    let wy = sp * s[3] + cp * s[4] + s[5] * d_des * ca - vc * bc.sin();
    (wx * wx + wy * wy).sqrt()
}

/// How far [`slot_speed`] lies outside `[lo, hi]` m/s: `max(0, w − hi, lo − w)`.
/// Twin: `slot_speed_excess`.
#[inline]
pub fn slot_speed_excess(
    s: &[f32; 6],
    d_des: f32,
    a_des: f32,
    vc: f32,
    bc: f32,
    lo: f32,
    hi: f32,
) -> f32 {
    let w = slot_speed(s, d_des, a_des, vc, bc);
    (w - hi).max(lo - w).max(0.0)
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

    /// The slot's velocity by finite differences of its position, `d_des` at `a_des` from the
    /// heading, over a short stretch of the given state's motion.
    fn slot_velocity_by_differences(s: &[f32; 6], d_des: f32, a_des: f32) -> (f64, f64) {
        let h = 1e-4f64;
        let at = |t: f64| {
            let (psi, u, v, r) = (s[2] as f64, s[3] as f64, s[4] as f64, s[5] as f64);
            // Body velocity held, heading turning at r: integrate the position exactly enough.
            let n = 100;
            let (mut x, mut y) = (0.0f64, 0.0f64);
            for k in 0..n {
                let p = psi + r * t * (k as f64 + 0.5) / n as f64;
                x += (u * p.cos() - v * p.sin()) * t / n as f64;
                y += (u * p.sin() + v * p.cos()) * t / n as f64;
            }
            let a = psi + r * t + a_des as f64;
            (x + d_des as f64 * a.cos(), y + d_des as f64 * a.sin())
        };
        let (p1, p0) = (at(h), at(-h));
        ((p1.0 - p0.0) / (2.0 * h), (p1.1 - p0.1) / (2.0 * h))
    }

    #[test]
    fn slot_speed_excess_is_how_far_the_slots_speed_leaves_the_range() {
        let (lo, hi) = (1.36, 2.83);
        let left = 150f32.to_radians();
        // Straight at 2 m/s: the slot moves at 2 m/s, inside the range, whatever the heading.
        for psi in [0.0f32, 1.0, -2.5] {
            let s = [10.0, -4.0, psi, 2.0, 0.0, 0.0];
            assert_eq!(slot_speed_excess(&s, 25.0, left, 0.0, 0.0, lo, hi), 0.0);
        }
        // Turning: the left slot of a vehicle turning left (r > 0) swings inward and slows, of
        // one turning right swings outward and speeds up; both against the finite differences.
        for (r, a_des) in [(0.12f32, left), (-0.12, left), (0.3, -left), (0.05, 0.4)] {
            let s = [0.0, 0.0, 0.7, 2.0, 0.3, r];
            let (vx, vy) = slot_velocity_by_differences(&s, 25.0, a_des);
            let w = vx.hypot(vy) as f32;
            let want = (w - hi).max(lo - w).max(0.0);
            let got = slot_speed_excess(&s, 25.0, a_des, 0.0, 0.0, lo, hi);
            assert!(
                (got - want).abs() < 1e-4,
                "r {r}: {got} against {want} (|w| {w})"
            );
        }
        let outward = [0.0, 0.0, 0.0, 2.0, 0.0, -0.12];
        assert!(slot_speed_excess(&outward, 25.0, left, 0.0, 0.0, lo, hi) > 0.1);
        // The range is through the water: a 0.3 m/s current along the course of a vehicle at
        // 1.5 m/s leaves its follower 1.2 m/s to fly, 0.16 below the range; against it, 1.8.
        let slow = [0.0, 0.0, 0.4, 1.5, 0.0, 0.0];
        let along = slot_speed_excess(&slow, 25.0, left, 0.3, 0.4, lo, hi);
        assert!((along - 0.16).abs() < 1e-5, "{along}");
        assert_eq!(
            slot_speed_excess(&slow, 25.0, left, 0.3, 0.4 + std::f32::consts::PI, lo, hi),
            0.0
        );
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

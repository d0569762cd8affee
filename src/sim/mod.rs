//! The CPU reference simulation: everything the WGSL twin (`crate::gpu`) must reproduce, and what
//! every other part of shoal steps on a CPU.
//!
//! - [`rng`]: the counter-based generator shared with the kernels, keyed by `(seed, env, step, stream)`.
//! - [`vehicle`]: the REMUS 3-DOF plant, ocean current, RK4.
//! - [`geometry`]: angle wrapping, formation geometry, circumcircle, sonar slots.
//! - [`reward`]: the reward terms of eqs 11–19.
//! - [`env`](mod@env): the batched formation environment (resets, observations, rewards, events).
//! - [`simulate`]: one vehicle, open loop, behind `trainer simulate`.
//! - [`rollout`]: a batch under a random policy, behind `trainer rollout`.

pub mod env;
pub mod geometry;
pub mod reward;
pub mod rng;
pub mod rollout;
pub mod simulate;
pub mod vehicle;

//! shoal: a batched simulator and GPU-batched TD3 trainer for leader–follower formations
//! of REMUS AUVs, after Hadi, Khosravi & Sarhadi, "Adaptive formation motion planning and control of
//! autonomous underwater vehicles using deep reinforcement learning".
//!
//! Modules:
//! - [`config`]: the run configuration, its defaults, TOML loading and validation.
//! - [`error`]: errors for people (one line, exit code 2).
//! - [`rng`]: the counter-based generator shared with the WGSL kernels.
//! - [`vehicle`]: the REMUS 3-DOF plant, ocean current, RK4.
//! - [`geometry`]: angle wrapping, formation geometry, circumcircle, sonar slots.
//! - [`noise`]: Ornstein–Uhlenbeck exploration noise (eq. 24), on the host and on the device.
//! - [`replay`]: the replay ring on the learner's device.
//! - [`reward`]: the reward terms of eqs 11–19.
//! - [`env`]: the batched CPU reference environment.
//! - [`memory`]: the memory a run needs, checked against what the machine has before allocating.
//! - [`rundir`]: a run directory's lock, checkpoint pointer and logs made consistent on resume.
//! - [`interrupt`]: Ctrl-C: the first press stops the run at the next safe point, a second at once.
//! - [`wgsl_env`]: the WGSL twin of the environment on a wgpu device, on burn tensors.
//! - [`device`]: `--device auto|gpu|software|cpu`.
//! - [`td3`]: the TD3 learner (one per vehicle role).
//! - [`train`]: the training loop behind `trainer train`.
//! - [`eval`]: batched deterministic evaluation, metrics with confidence intervals, traces.
//! - [`plot`]: SVG and PNG line-plot figures with no plotting dependency.
//! - [`eval_cli`]: `trainer eval` (controller, episodes, table or JSON, figures).
//! - [`figures`]: the paper's figures from traces and training metrics.
//! - [`policy`]: shipped policies (safetensors actors + metadata), loading run directories.
//! - [`scenario`]: scenario files and the paper's named scenarios.
//! - [`baseline`]: the classical controller (LOS + PID, slot tracking, potential field).
//! - [`tensorboard`]: scalar event files TensorBoard opens.
//! - [`simulate`]: the open-loop single-vehicle simulator behind `trainer simulate`.
//! - [`bench`]: environment throughput, WGSL against the CPU reference.
//! - [`rollout`]: a batched rollout with a random policy behind `trainer rollout`.
#![warn(missing_docs)]

pub mod baseline;
pub mod bench;
pub mod config;
pub mod device;
pub mod env;
pub mod error;
pub mod eval;
pub mod eval_cli;
pub mod figures;
pub mod geometry;
pub mod interrupt;
pub mod memory;
pub mod noise;
pub mod plot;
pub mod policy;
pub mod replay;
pub mod reward;
pub mod rng;
pub mod rollout;
pub mod rundir;
pub mod scenario;
pub mod simulate;
pub mod td3;
pub mod td3_cpu;
pub mod tensorboard;
pub mod train;
pub mod vehicle;
pub mod wgsl_env;

//! shoal: a batched simulator and GPU-batched TD3 trainer for leader–follower formations
//! of REMUS AUVs, after Hadi, Khosravi & Sarhadi, "Adaptive formation motion planning and control of
//! autonomous underwater vehicles using deep reinforcement learning".
//!
//! The folders are the architecture; each depends only on those above it in this list:
//! - [`config`], [`error`], [`memory`], [`interrupt`]: the run configuration and its validation,
//!   errors for people (one line, exit code 2), the memory a run may plan for, Ctrl-C; [`proto`],
//!   the protobuf wire format the TensorBoard files and ONNX models are written in.
//! - [`sim`]: the CPU reference — generator, plant, geometry, rewards, the batched environment,
//!   `simulate` and `rollout`.
//! - [`gpu`]: the wgpu device and the WGSL twin of the environment (kernels in `gpu/shaders/`).
//! - [`vec_env`]: one vectorised-environment interface over the CPU reference and the WGSL twin.
//! - [`runlog`]: run directories (lock, checkpoint pointer, logs consistent on resume) and
//!   TensorBoard files.
//! - [`learn`]: TD3 (burn autodiff and the hand-written CPU update), replay, exploration noise,
//!   shipped policies.
//! - [`eval`]: batched deterministic evaluation, metrics with intervals, the classical baseline,
//!   scenarios.
//! - [`train`]: the training loop behind `trainer train`.
//! - [`report`]: the paper's figures, SVG and PNG plots.
//! - [`bench`](mod@bench): environment and learner throughput.
//!
//! The command line (all of clap) is the `trainer` binary, `src/bin/trainer/`.
#![warn(missing_docs)]

pub mod bench;
pub mod config;
pub mod error;
pub mod eval;
pub mod gpu;
pub mod interrupt;
pub mod learn;
pub mod memory;
pub mod proto;
pub mod report;
pub mod runlog;
pub mod sim;
pub mod train;
pub mod vec_env;

//! Learning: the three TD3 agents (leader, left followers, right followers) and what they learn
//! from.
//!
//! - [`td3`]: the learner, on burn's autodiff (any device) or the hand-written CPU update
//!   ([`td3::cpu`]), held together by an equivalence test.
//! - [`roles`]: each vehicle's observations to the actor of its role, and back.
//! - [`replay`]: the replay ring on the learner's device.
//! - [`obs_norm`]: the fixed observation standardisation of `train.td3.obs_norm`, folded into
//!   the deployed actor.
//! - [`noise`]: Ornstein–Uhlenbeck exploration noise (eq. 24), on the host and on the device.
//! - [`deploy`]: ONNX and PyTorch-layout exports with their contract.
//! - [`policy`]: shipped policies (safetensors actors + metadata), loading run directories.

pub mod deploy;
pub mod noise;
pub mod nstep;
pub mod obs_norm;
pub mod policy;
pub mod replay;
pub mod roles;
pub mod subnormal;
pub mod td3;

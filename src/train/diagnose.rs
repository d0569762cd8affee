//! Why a training stopped, said so that the user knows what to do: a non-finite action names the
//! diverged agent, a non-finite loss says whether the replay (the environment) or the networks
//! (the learner) produced it.

use std::path::Path;

use burn::tensor::Tensor;

use crate::config::{Config, ROLES, role_of};
use crate::error::InputError;
use crate::gpu::launch::host;
use crate::learn::replay::Replay;

/// After a failed environment step: if the actions held a NaN or infinity, the agent whose
/// network produced it (read back only on failure); else the environment's own error.
pub fn failed_step(
    err: InputError,
    actions: &Tensor<2>,
    cfg: &Config,
    step: u64,
    run_dir: &Path,
) -> InputError {
    let nveh = cfg.num_vehicles();
    let a = host(actions.clone().reshape([-1]));
    let Some(k) = a.iter().position(|x| !x.is_finite()) else {
        return err;
    };
    let (i, v) = (k / (nveh * 2), (k % (nveh * 2)) / 2);
    InputError::new(format!(
        "non-finite action of the {} agent (vehicle {v}, environment {i}) at step {step}: its network diverged; training stopped (the last checkpoint in {} is kept)",
        ROLES[role_of(cfg, v)],
        run_dir.display()
    ))
}

/// A non-finite loss of agent `r`: the environment's fault if its replay holds non-finite
/// transitions, the learner's otherwise.
pub fn non_finite_loss(r: usize, replay: &Replay, step: u64, run_dir: &Path) -> InputError {
    let why = if replay.is_finite() {
        "its replay holds only finite transitions, so its networks diverged"
    } else {
        "its replay holds non-finite transitions, so the environment produced them"
    };
    InputError::new(format!(
        "non-finite loss of the {} agent at step {step} ({why}): training stopped (the last checkpoint in {} is kept)",
        ROLES[r],
        run_dir.display()
    ))
}

//! A run's checkpoints: the run directory made, `checkpoints/step_<k>` written atomically with
//! `latest` pointed at it, and the latest one loaded back (refusing non-finite parameters).

use std::path::{Path, PathBuf};

use crate::config::{Config, ROLES};
use crate::error::InputError;
use crate::learn::td3::Td3;

/// Creates `root/approach<A>__<seed>__<unix time>[_k]/checkpoints`.
pub fn new_run_dir(cfg: &Config, root: &Path) -> Result<PathBuf, InputError> {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let mut dir = root.join(format!("approach{}__{}__{}", cfg.approach, cfg.seed, now));
    let mut k = 1;
    while dir.exists() {
        dir = root.join(format!(
            "approach{}__{}__{}_{k}",
            cfg.approach, cfg.seed, now
        ));
        k += 1;
    }
    std::fs::create_dir_all(dir.join("checkpoints")).map_err(|e| {
        InputError::new(format!(
            "{}: cannot create the run directory: {e}",
            dir.display()
        ))
    })?;
    Ok(dir)
}

/// Writes `checkpoints/step_<k>` through a temporary name and a rename, then points `latest` at it.
pub fn checkpoint(run_dir: &Path, step: u64, agents: &[Td3]) -> Result<(), InputError> {
    if !agents.iter().all(Td3::is_finite) {
        return Err(InputError::new(format!(
            "non-finite network parameters at step {step}: training stopped (the last checkpoint in {} is kept)",
            run_dir.display()
        )));
    }
    let ck = run_dir.join("checkpoints");
    let tmp = ck.join(format!(".tmp_step_{step}"));
    let fin = ck.join(format!("step_{step}"));
    let err =
        |e: String| InputError::new(format!("{}: cannot write checkpoint: {e}", tmp.display()));
    let _ = std::fs::remove_dir_all(&tmp);
    for (r, a) in agents.iter().enumerate() {
        a.save(&tmp.join(ROLES[r])).map_err(err)?;
    }
    std::fs::write(tmp.join("step"), step.to_string()).map_err(|e| err(e.to_string()))?;
    let _ = std::fs::remove_dir_all(&fin);
    std::fs::rename(&tmp, &fin).map_err(|e| err(e.to_string()))?;
    let latest_tmp = ck.join(".latest.tmp");
    std::fs::write(&latest_tmp, format!("step_{step}")).map_err(|e| err(e.to_string()))?;
    std::fs::rename(&latest_tmp, ck.join("latest")).map_err(|e| err(e.to_string()))
}

/// Loads the latest checkpoint of `dir` into `agents`; returns its step.
pub fn resume(dir: &Path, agents: &mut [Td3]) -> Result<u64, InputError> {
    let ck = crate::runlog::rundir::latest_checkpoint(dir)?;
    for (r, a) in agents.iter_mut().enumerate() {
        a.load(&ck.join(ROLES[r]))
            .map_err(|e| InputError::new(format!("--resume: {e}")))?;
        if let Some(file) = a.non_finite_file() {
            return Err(InputError::new(format!(
                "{}: non-finite parameters (the {} agent had diverged when this checkpoint was written); point checkpoints/latest at an earlier step_<k> to resume from it",
                ck.join(ROLES[r]).join(file).display(),
                ROLES[r]
            )));
        }
    }
    let step_file = ck.join("step");
    let s = std::fs::read_to_string(&step_file)
        .map_err(|e| InputError::new(format!("{}: {e}", step_file.display())))?;
    s.trim()
        .parse()
        .map_err(|_| InputError::new(format!("{}: not a step number", step_file.display())))
}

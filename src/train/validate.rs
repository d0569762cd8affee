//! Model selection during training (`train.validate_episodes > 0`): at every checkpoint the
//! deterministic policy runs `validate_episodes` episodes of the run's validation seed, the result
//! goes to `validation.csv` (and TensorBoard, `val/*`), and `checkpoints/best` points at the
//! best checkpoint so far. The final evaluation, `trainer eval` and `trainer export` of the run
//! then use that checkpoint.
//!
//! Best: success alone would pick policies whose followers never form up (the leader reaches the
//! target while they trail behind, which counts as a success), so a checkpoint qualifies only with
//! a formation distance RMS within `train.validate_max_dist_rmse`; among qualified checkpoints the
//! highest success wins, and while none qualifies, the lowest distance RMS (the earliest of
//! equals in both).
//!
//! The validation seed is derived from the run seed and differs from the final evaluation's
//! (`seed + 1 000 003`) and from `trainer eval`'s default, so the checkpoint is chosen on episodes
//! that neither the final nor the reported evaluation uses.

use std::io::Write;
use std::path::{Path, PathBuf};

use burn::tensor::Device;

use crate::config::Config;
use crate::error::InputError;
use crate::eval::evaluate;
use crate::learn::td3::Td3;
use crate::runlog::rundir::{BEST, VALIDATION_CSV, point};

/// Added to the run seed for the validation episodes.
pub const VALIDATION_SALT: u64 = 500_009;

/// The columns of `validation.csv`.
pub const HEADER: &str = "step,wall_s,formation_steps,success_rate,collision_rate,formation_dist_rmse_m,formation_angle_rmse_deg,best";

/// The validation episodes' seed of a run with seed `seed`.
pub fn validation_seed(seed: u64) -> u64 {
    seed.wrapping_add(VALIDATION_SALT)
}

/// One checkpoint's validation.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Batched step of the checkpoint.
    pub step: u64,
    /// Training wall time up to it over every invocation of the run, s.
    pub wall_s: f64,
    /// Deterministic success rate on the validation episodes.
    pub success: f64,
    /// Formation distance RMS after form-up on them, m (NaN when no episode lasted that long).
    pub dist_rmse: f64,
}

impl Row {
    /// Whether this row ranks strictly above `other` (see the module doc).
    pub fn beats(&self, other: &Row, max_dist_rmse: f64) -> bool {
        let key = |r: &Row| {
            if r.dist_rmse <= max_dist_rmse {
                (1, r.success)
            } else if r.dist_rmse.is_finite() {
                (0, -r.dist_rmse)
            } else {
                (0, f64::NEG_INFINITY)
            }
        };
        let (a, b) = (key(self), key(other));
        a.0 > b.0 || (a.0 == b.0 && a.1 > b.1)
    }
}

/// The validation of one run.
pub struct Validator {
    episodes: usize,
    seed: u64,
    csv: PathBuf,
    /// Wall time of earlier invocations (a resumed run), s.
    earlier_wall_s: f64,
    /// `train.validate_max_dist_rmse`.
    max_dist_rmse: f64,
    best: Option<Row>,
}

impl Validator {
    /// The run's validator, `None` with `train.validate_episodes = 0`. For a resumed run (logs
    /// already cut back to `start_step`) the best so far is re-read from `validation.csv` and
    /// `checkpoints/best` pointed at it again.
    pub fn open(
        cfg: &Config,
        run_dir: &Path,
        start_step: u64,
    ) -> Result<Option<Validator>, InputError> {
        let episodes = cfg.train.validate_episodes as usize;
        if episodes == 0 {
            return Ok(None);
        }
        let csv = run_dir.join(VALIDATION_CSV);
        let rows = if start_step > 0 {
            read(&csv)?
        } else {
            Vec::new()
        };
        let max_dist_rmse = cfg.train.validate_max_dist_rmse as f64;
        let best = best_of(&rows, max_dist_rmse);
        let pointer = run_dir.join("checkpoints").join(BEST);
        match &best {
            Some(b) => point(run_dir, BEST, b.step)?,
            None if pointer.exists() => std::fs::remove_file(&pointer)
                .map_err(|e| InputError::new(format!("{}: {e}", pointer.display())))?,
            None => {}
        }
        let earlier_wall_s = rows.last().map_or(0.0, |r| r.wall_s);
        if start_step == 0 || !csv.exists() {
            crate::runlog::write_atomic(&csv, format!("{HEADER}\n").as_bytes())?;
        }
        Ok(Some(Validator {
            episodes,
            seed: validation_seed(cfg.seed),
            csv,
            earlier_wall_s,
            max_dist_rmse,
            best,
        }))
    }

    /// Validates the agents of the checkpoint just written at `step` (`wall_s` into this
    /// invocation), appends the row, and moves `checkpoints/best` if it is the best so far.
    pub fn check(
        &mut self,
        cfg: &Config,
        agents: &[Td3],
        device: &Device,
        run_dir: &Path,
        step: u64,
        wall_s: f64,
    ) -> Result<(Row, crate::eval::EvalMetrics), InputError> {
        let m = evaluate(cfg, agents, device, self.episodes, self.seed)?;
        let row = Row {
            step,
            wall_s: self.earlier_wall_s + wall_s,
            success: m.success_rate.value,
            dist_rmse: m.formation_dist_rmse_m.value,
        };
        let better = self
            .best
            .as_ref()
            .is_none_or(|b| row.beats(b, self.max_dist_rmse));
        if better {
            point(run_dir, BEST, step)?;
            self.best = Some(row.clone());
        }
        let line = format!(
            "{},{:.3},{},{},{},{},{},{}\n",
            step,
            row.wall_s,
            step * cfg.envs as u64,
            m.success_rate.value,
            m.collision_rate.value,
            m.formation_dist_rmse_m.value,
            m.formation_angle_rmse_deg.value,
            better as u8
        );
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&self.csv)
            .map_err(|e| InputError::new(format!("{}: {e}", self.csv.display())))?;
        f.write_all(line.as_bytes())
            .map_err(|e| InputError::new(format!("{}: {e}", self.csv.display())))?;
        Ok((row, m))
    }

    /// The best checkpoint so far.
    pub fn best(&self) -> Option<&Row> {
        self.best.as_ref()
    }
}

/// The rows of a `validation.csv` (a missing file has none).
pub fn read(csv: &Path) -> Result<Vec<Row>, InputError> {
    let text = match std::fs::read_to_string(csv) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(InputError::new(format!("{}: {e}", csv.display()))),
    };
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let parsed = (|| {
            Some(Row {
                step: f.first()?.parse().ok()?,
                wall_s: f.get(1)?.parse().ok()?,
                success: f.get(3)?.parse().ok()?,
                dist_rmse: f.get(5)?.parse().ok()?,
            })
        })();
        match parsed {
            Some(r) => rows.push(r),
            None => {
                return Err(InputError::new(format!(
                    "{}: line {}: not a validation row (`{HEADER}`)",
                    csv.display(),
                    i + 1
                )));
            }
        }
    }
    Ok(rows)
}

/// The best row (see the module doc), the earliest of equals.
pub fn best_of(rows: &[Row], max_dist_rmse: f64) -> Option<Row> {
    let mut best: Option<&Row> = None;
    for r in rows {
        if best.is_none_or(|b| r.beats(b, max_dist_rmse)) {
            best = Some(r);
        }
    }
    best.cloned()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(step: u64, success: f64, dist_rmse: f64) -> Row {
        Row {
            step,
            wall_s: step as f64,
            success,
            dist_rmse,
        }
    }

    #[test]
    fn the_best_is_the_highest_success_in_formation_and_the_earliest_of_equals() {
        let rows = [
            row(1, 0.8, 170.0), // leader alone at the target, followers trailing
            row(2, 0.5, 2.0),
            row(3, 0.9, 2.5),
            row(4, 0.9, 1.0),
            row(5, 0.95, 4.0), // more success, out of formation
            row(6, 0.2, 1.0),
        ];
        assert_eq!(best_of(&rows, 3.0).unwrap().step, 3);
        // Before any checkpoint is in formation: the closest formation.
        assert_eq!(best_of(&rows[..1], 3.0).unwrap().step, 1);
        let nan = row(7, 1.0, f64::NAN);
        assert_eq!(
            best_of(&[nan.clone(), row(8, 0.1, 90.0)], 3.0)
                .unwrap()
                .step,
            8
        );
        assert_eq!(best_of(&[nan], 3.0).unwrap().step, 7);
        assert_eq!(best_of(&[], 3.0), None);
    }

    #[test]
    fn a_row_that_is_not_a_validation_row_is_an_error_naming_the_line() {
        let d = std::env::temp_dir().join(format!("shoal-validate-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let f = d.join(VALIDATION_CSV);
        std::fs::write(&f, format!("{HEADER}\n10,1.5,320,0.5,0.1,2,3,1\n20,x\n")).unwrap();
        let e = read(&f).unwrap_err().to_string();
        assert!(e.contains("line 3"), "{e}");
        std::fs::write(&f, format!("{HEADER}\n10,1.5,320,0.5,0.1,2,3,1\n")).unwrap();
        assert_eq!(
            read(&f).unwrap(),
            vec![Row {
                step: 10,
                wall_s: 1.5,
                success: 0.5,
                dist_rmse: 2.0
            }]
        );
        std::fs::remove_dir_all(&d).unwrap();
    }
}

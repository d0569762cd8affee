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
//! equals in both). With `train.validate_clear_episodes > 0` every checkpoint also runs that
//! many clear-water episodes (no obstacles, current, delay or navigation error) on the same seed,
//! and the ties of success are broken by their formation angle RMS: among the qualified
//! checkpoints within `train.validate_success_margin` of the best success, the lowest clear-water
//! angle wins (the earliest of equals); with `train.validate_tie_break = "angle"` the validation
//! episodes' own formation angle RMS breaks the same ties, with no extra episodes. 256
//! validation episodes tell success apart by about one
//! point, so without this the pick among near-equal checkpoints is a draw, and their followers'
//! steady bearing offsets differ by several degrees (RESULTS.md, "The checkpoint lottery"). The
//! pointer may then return to an earlier checkpoint, so every checkpoint is kept.
//!
//! The validation seed is derived from the run seed and differs from the final evaluation's
//! (`seed + 1 000 003`) and from `trainer eval`'s default, so the checkpoint is chosen on episodes
//! that neither the final nor the reported evaluation uses.

use std::io::Write;
use std::path::{Path, PathBuf};

use burn::tensor::Device;

use crate::config::{Config, TieBreak};
use crate::error::InputError;
use crate::eval::evaluate;
use crate::learn::td3::Td3;
use crate::runlog::rundir::{BEST, VALIDATION_CSV, point};

/// Added to the run seed for the validation episodes.
pub const VALIDATION_SALT: u64 = 500_009;

/// The columns of `validation.csv`.
pub const HEADER: &str = "step,wall_s,formation_steps,success_rate,collision_rate,formation_dist_rmse_m,formation_angle_rmse_deg,best,clear_angle_rmse_deg";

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
    /// Formation angle RMS after form-up on them, degrees (NaN likewise).
    pub angle: f64,
    /// Formation angle RMS on the clear-water episodes, degrees (NaN without them).
    pub clear_angle: f64,
}

/// How the best checkpoint is chosen (the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rule {
    /// `train.validate_max_dist_rmse`.
    pub max_dist_rmse: f64,
    /// `train.validate_success_margin` where ties are broken (`train.validate_tie_break`; the
    /// clear-water angle needs clear-water episodes), else `None`.
    pub margin: Option<f64>,
    /// `train.validate_tie_break`.
    pub by: TieBreak,
}

impl Rule {
    /// The rule of a run's config.
    pub fn of(cfg: &Config) -> Rule {
        Rule {
            max_dist_rmse: cfg.train.validate_max_dist_rmse as f64,
            margin: (cfg.train.validate_tie_break == TieBreak::Angle
                || cfg.train.validate_clear_episodes > 0)
                .then_some(cfg.train.validate_success_margin as f64),
            by: cfg.train.validate_tie_break,
        }
    }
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
    /// Clear-water episodes per checkpoint (`train.validate_clear_episodes`).
    clear_episodes: usize,
    rule: Rule,
    /// Every row so far (the tie rule may return to an earlier one).
    rows: Vec<Row>,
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
        let rule = Rule::of(cfg);
        let best = best_by(&rows, &rule);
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
            clear_episodes: cfg.train.validate_clear_episodes as usize,
            rule,
            rows,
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
        let clear_angle = if self.clear_episodes > 0 {
            let mut clear = cfg.clone();
            clear.to_clear_water_episodes();
            let c = evaluate(&clear, agents, device, self.clear_episodes, self.seed)?;
            c.formation_angle_rmse_deg.value
        } else {
            f64::NAN
        };
        let row = Row {
            step,
            wall_s: self.earlier_wall_s + wall_s,
            success: m.success_rate.value,
            dist_rmse: m.formation_dist_rmse_m.value,
            angle: m.formation_angle_rmse_deg.value,
            clear_angle,
        };
        self.rows.push(row.clone());
        let best = best_by(&self.rows, &self.rule);
        if best.as_ref().map(|b| b.step) != self.best.as_ref().map(|b| b.step) {
            if let Some(b) = &best {
                point(run_dir, BEST, b.step)?;
            }
            self.best = best;
        }
        let better = self.best.as_ref().is_some_and(|b| b.step == step);
        let line = format!(
            "{},{:.3},{},{},{},{},{},{},{}\n",
            step,
            row.wall_s,
            step * cfg.envs as u64,
            m.success_rate.value,
            m.collision_rate.value,
            m.formation_dist_rmse_m.value,
            m.formation_angle_rmse_deg.value,
            better as u8,
            clear_angle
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
                angle: f.get(6)?.parse().ok()?,
                // Logs written before the column have eight.
                clear_angle: match f.get(8) {
                    None | Some(&"") => f64::NAN,
                    Some(v) => v.parse().ok()?,
                },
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

/// The best row on success alone (see the module doc), the earliest of equals.
pub fn best_of(rows: &[Row], max_dist_rmse: f64) -> Option<Row> {
    let mut best: Option<&Row> = None;
    for r in rows {
        if best.is_none_or(|b| r.beats(b, max_dist_rmse)) {
            best = Some(r);
        }
    }
    best.cloned()
}

/// The best row under `rule`: [`best_of`], then, where ties are broken and the best qualifies,
/// the lowest angle of `rule.by` (clear-water or validation) among the qualified rows within the
/// margin of its success (a row without one ranks last; the earliest of equals).
pub fn best_by(rows: &[Row], rule: &Rule) -> Option<Row> {
    let top = best_of(rows, rule.max_dist_rmse)?;
    let Some(margin) = rule.margin else {
        return Some(top);
    };
    if !(top.dist_rmse <= rule.max_dist_rmse) {
        return Some(top);
    }
    let floor = top.success - margin - 1e-12;
    let key = |r: &Row| {
        let a = match rule.by {
            TieBreak::ClearAngle => r.clear_angle,
            TieBreak::Angle => r.angle,
        };
        if a.is_nan() { f64::INFINITY } else { a }
    };
    let mut pick: Option<&Row> = None;
    for r in rows {
        if r.dist_rmse <= rule.max_dist_rmse
            && r.success >= floor
            && pick.is_none_or(|p| key(r) < key(p))
        {
            pick = Some(r);
        }
    }
    pick.cloned().or(Some(top))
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
            angle: f64::NAN,
            clear_angle: f64::NAN,
        }
    }

    fn clear(mut r: Row, angle: f64) -> Row {
        r.clear_angle = angle;
        r
    }

    #[test]
    fn clear_water_breaks_the_ties_of_success_within_the_margin_only_among_qualified_rows() {
        let rows = [
            clear(row(1, 0.97, 1.0), 0.5), // 2 points below the best: out of the margin
            clear(row(2, 0.99, 1.0), 4.0), // the best success
            clear(row(3, 0.985, 1.0), 1.5), // within one point, the lowest angle
            clear(row(4, 0.995, 5.0), 0.1), // more success, out of formation: never best
            clear(row(5, 0.98, 1.0), 1.5), // as low as step 3, later
            row(6, 0.99, 1.0),             // no clear-water angle: last
        ];
        let rule = |m: Option<f64>| Rule {
            max_dist_rmse: 3.0,
            margin: m,
            by: TieBreak::ClearAngle,
        };
        assert_eq!(best_by(&rows, &rule(None)).unwrap().step, 2);
        assert_eq!(best_by(&rows, &rule(Some(0.01))).unwrap().step, 3);
        assert_eq!(best_by(&rows, &rule(Some(0.05))).unwrap().step, 1);
        assert_eq!(best_by(&rows, &rule(Some(0.0))).unwrap().step, 2);
        // While nothing qualifies, the closest formation as before.
        let far = [clear(row(1, 0.9, 9.0), 1.0), clear(row(2, 0.5, 4.0), 3.0)];
        assert_eq!(best_by(&far, &rule(Some(0.5))).unwrap().step, 2);
        assert_eq!(best_by(&[], &rule(Some(0.01))), None);
    }

    #[test]
    fn the_validation_angle_breaks_the_ties_without_clear_water_episodes() {
        let angle = |mut r: Row, a: f64| {
            r.angle = a;
            r.clear_angle = 10.0 - a; // the clear-water angle would pick the other way
            r
        };
        let rows = [
            angle(row(1, 0.99, 1.0), 8.0),  // the best success
            angle(row(2, 0.975, 1.0), 5.5), // within two points, the lowest angle
            angle(row(3, 0.96, 1.0), 4.0),  // 3 points below: out of the margin
            angle(row(4, 1.0, 4.0), 1.0),   // out of formation: never best
        ];
        let mut cfg = Config::default();
        cfg.train.validate_success_margin = 0.02;
        cfg.train.validate_tie_break = TieBreak::Angle;
        let rule = Rule::of(&cfg);
        assert_eq!(
            (rule.margin, rule.by),
            (Some(0.02f32 as f64), TieBreak::Angle)
        );
        assert_eq!(best_by(&rows, &rule).unwrap().step, 2);
        // The default breaks ties only with clear-water episodes, and then by their angle.
        cfg.train.validate_tie_break = TieBreak::ClearAngle;
        assert_eq!(Rule::of(&cfg).margin, None);
        assert_eq!(best_by(&rows, &Rule::of(&cfg)).unwrap().step, 1);
        cfg.train.validate_clear_episodes = 8;
        assert_eq!(
            best_by(&rows, &Rule::of(&cfg)).unwrap().step,
            1,
            "10 - 8 = 2 < 4.5"
        );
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
        // A log from before the clear-water column: eight fields, no clear-water angle.
        let r = read(&f).unwrap();
        assert_eq!(r.len(), 1);
        assert_eq!(
            (r[0].step, r[0].wall_s, r[0].success, r[0].dist_rmse),
            (10, 1.5, 0.5, 2.0)
        );
        assert!(r[0].clear_angle.is_nan());
        // A row with the clear-water column (logs since it was added).
        std::fs::write(&f, format!("{HEADER}\n10,1.5,320,0.5,0.1,2,3,1,2.25\n")).unwrap();
        assert_eq!(read(&f).unwrap()[0].clear_angle, 2.25);
        std::fs::remove_dir_all(&d).unwrap();
    }
}

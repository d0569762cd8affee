//! A run directory's integrity: one writer at a time (an OS file lock held for the process's
//! lifetime), `checkpoints/latest` and `checkpoints/best` pointers that can only name a `step_<k>` of this run, and logs
//! (`metrics.csv`, TensorBoard event files) cut back to the checkpoint a resumed run continues
//! from, so no step appears twice and no row outlives the state it came from.

use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};

use crate::error::InputError;

/// The lock file inside a run directory.
pub const LOCK_FILE: &str = ".lock";

/// Holds the run directory's lock until dropped (the OS releases it when the process ends, however
/// it ends).
#[derive(Debug)]
pub struct RunLock {
    _file: File,
}

/// Takes the run directory's exclusive lock, or says that another process holds it.
pub fn lock(run: &Path) -> Result<RunLock, InputError> {
    let path = run.join(LOCK_FILE);
    let file = OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|e| {
            InputError::new(format!(
                "{}: cannot open the lock file: {e}",
                path.display()
            ))
        })?;
    match file.try_lock() {
        Ok(()) => Ok(RunLock { _file: file }),
        Err(std::fs::TryLockError::WouldBlock) => Err(InputError::new(format!(
            "{}: another trainer process is writing to this run (it holds {}); wait for it to end or stop it",
            run.display(),
            LOCK_FILE
        ))),
        Err(std::fs::TryLockError::Error(e)) => Err(InputError::new(format!(
            "{}: cannot lock: {e}",
            path.display()
        ))),
    }
}

/// Whether `name` is a checkpoint directory name, `step_<k>` with `k` decimal digits.
pub fn is_checkpoint_name(name: &str) -> bool {
    name.strip_prefix("step_")
        .is_some_and(|k| !k.is_empty() && k.len() <= 20 && k.bytes().all(|b| b.is_ascii_digit()))
}

/// The checkpoint `checkpoints/latest` names: only a `step_<k>` directory inside this run's
/// `checkpoints/` (never a path that leads elsewhere).
pub fn latest_checkpoint(run: &Path) -> Result<PathBuf, InputError> {
    pointed(run, LATEST)?.ok_or_else(|| {
        InputError::new(format!(
            "{}: no checkpoint to resume from",
            run.join("checkpoints").join(LATEST).display()
        ))
    })
}

/// The checkpoint `checkpoints/best` names (the best on validation, with
/// `train.validate_episodes`), held to the same rules as `latest`; `None` without the pointer.
pub fn best_checkpoint(run: &Path) -> Result<Option<PathBuf>, InputError> {
    pointed(run, BEST)
}

/// The pointer to the run's latest checkpoint.
pub const LATEST: &str = "latest";
/// The pointer to the run's best checkpoint on validation.
pub const BEST: &str = "best";

/// The `step_<k>` directory that `checkpoints/<pointer>` names, `None` if there is no pointer.
fn pointed(run: &Path, pointer: &str) -> Result<Option<PathBuf>, InputError> {
    let file = run.join("checkpoints").join(pointer);
    let text = match std::fs::read_to_string(&file) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(InputError::new(format!("{}: {e}", file.display()))),
    };
    let name = text.trim();
    if !is_checkpoint_name(name) {
        return Err(InputError::new(format!(
            "{}: names `{}`, expected `step_<k>` of this run's checkpoints/",
            file.display(),
            name.escape_debug()
        )));
    }
    let ck = run.join("checkpoints").join(name);
    if !ck.is_dir() {
        return Err(InputError::new(format!(
            "{}: names `{name}`, which is not a directory in {}",
            file.display(),
            run.join("checkpoints").display()
        )));
    }
    Ok(Some(ck))
}

/// Points `checkpoints/<pointer>` at `step_<step>` (through a temporary file and a rename).
pub fn point(run: &Path, pointer: &str, step: u64) -> Result<(), InputError> {
    let file = run.join("checkpoints").join(pointer);
    super::write_atomic(&file, format!("step_{step}").as_bytes())
}

/// What [`truncate_logs`] dropped.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Dropped {
    /// `metrics.csv` rows after the checkpoint's step.
    pub metric_rows: usize,
    /// Their first and last steps.
    pub metric_steps: Option<(u64, u64)>,
    /// TensorBoard records after the checkpoint's step (or torn by a kill).
    pub events: usize,
    /// `validation.csv` rows after the checkpoint's step.
    pub validation_rows: usize,
}

impl std::fmt::Display for Dropped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.metric_steps {
            Some((a, b)) => write!(
                f,
                "{} metrics.csv rows (steps {a}–{b}), {} validation.csv rows and {} TensorBoard records",
                self.metric_rows, self.validation_rows, self.events
            ),
            None => write!(f, "{} TensorBoard records", self.events),
        }
    }
}

/// Cuts the run's logs back to batched step `step` (the checkpoint being resumed): rows of
/// `metrics.csv` and records of every `events.out.tfevents.*` file with a later step go, and so
/// does a torn last line or record. Each file is rewritten through a temporary name and a rename
/// (`runlog::write_atomic`).
pub fn truncate_logs(run: &Path, step: u64) -> Result<Dropped, InputError> {
    let mut dropped = Dropped::default();
    let (rows, steps) = truncate_csv(&run.join("metrics.csv"), step)?;
    dropped.metric_rows = rows;
    dropped.metric_steps = steps;
    dropped.validation_rows = truncate_csv(&run.join(VALIDATION_CSV), step)?.0;
    let entries =
        std::fs::read_dir(run).map_err(|e| InputError::new(format!("{}: {e}", run.display())))?;
    for entry in entries.flatten() {
        let path = entry.path();
        let is_events = path
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with("events.out.tfevents."));
        if !is_events {
            continue;
        }
        let bytes = std::fs::read(&path)
            .map_err(|e| InputError::new(format!("{}: {e}", path.display())))?;
        let records = crate::runlog::tensorboard::records(&bytes);
        let mut kept = Vec::with_capacity(bytes.len());
        let mut n_kept = 0;
        for (s, rec) in &records {
            if *s <= step as i64 {
                kept.extend_from_slice(rec);
                n_kept += 1;
            }
        }
        if kept.len() != bytes.len() {
            // Torn bytes count as one dropped record.
            let torn = records.iter().map(|r| r.1.len()).sum::<usize>() != bytes.len();
            dropped.events += records.len() - n_kept + torn as usize;
            super::write_atomic(&path, &kept)?;
        }
    }
    Ok(dropped)
}

/// The validation log of a run (`train.validate_episodes`).
pub const VALIDATION_CSV: &str = "validation.csv";

/// Keeps the header and the rows of the CSV file at `csv` (first column: the step) up to `step`,
/// dropping a torn last line; returns how many rows went and their first and last steps. A missing
/// file is nothing to cut.
fn truncate_csv(csv: &Path, step: u64) -> Result<(usize, Option<(u64, u64)>), InputError> {
    let (mut rows, mut steps) = (0, None);
    if !csv.exists() {
        return Ok((rows, steps));
    }
    let text = std::fs::read_to_string(csv)
        .map_err(|e| InputError::new(format!("{}: {e}", csv.display())))?;
    let mut kept = String::with_capacity(text.len());
    let complete = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        let torn = i + 1 == lines.len() && !complete;
        let row_step = line.split(',').next().and_then(|s| s.parse::<u64>().ok());
        match row_step {
            // The header (and any line without a step) stays; a torn header is rewritten.
            None if i == 0 && !torn => kept.push_str(line),
            None if i == 0 => continue,
            Some(s) if s <= step && !torn => kept.push_str(line),
            Some(s) => {
                rows += 1;
                let (a, b) = steps.unwrap_or((s, s));
                steps = Some((a.min(s), b.max(s)));
                continue;
            }
            None => {
                rows += 1;
                continue;
            }
        }
        kept.push('\n');
    }
    if kept.len() != text.len() {
        super::write_atomic(csv, kept.as_bytes())?;
    }
    Ok((rows, steps))
}

#[cfg(test)]
mod tests {
    //! The pointer must stay inside the run, and truncation must keep exactly the rows up to the
    //! checkpoint.
    use super::*;

    fn dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("shoal-rundir-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("checkpoints")).unwrap();
        d
    }

    #[test]
    fn latest_may_only_name_a_step_directory_of_this_run() {
        let d = dir("latest");
        std::fs::create_dir_all(d.join("checkpoints/step_100")).unwrap();
        for bad in [
            "../../other_run/checkpoints/step_100",
            "/tmp",
            "step_",
            "step_1x",
            "step_200",
        ] {
            std::fs::write(d.join("checkpoints/latest"), bad).unwrap();
            let e = latest_checkpoint(&d).unwrap_err().to_string();
            assert!(e.contains("checkpoints/latest"), "{bad}: {e}");
        }
        std::fs::write(d.join("checkpoints/latest"), "step_100\n").unwrap();
        assert_eq!(
            latest_checkpoint(&d).unwrap(),
            d.join("checkpoints/step_100")
        );
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn truncation_keeps_the_rows_up_to_the_checkpoint_and_drops_a_torn_line() {
        let d = dir("trunc");
        std::fs::write(d.join("metrics.csv"), "step,a\n10,1\n20,2\n30,3\n40,4\n5").unwrap();
        let dropped = truncate_logs(&d, 20).unwrap();
        assert_eq!(
            std::fs::read_to_string(d.join("metrics.csv")).unwrap(),
            "step,a\n10,1\n20,2\n"
        );
        assert_eq!(dropped.metric_rows, 3);
        assert_eq!(dropped.metric_steps, Some((5, 40)));
        // Nothing to drop: the file is left as it is.
        assert_eq!(truncate_logs(&d, 20).unwrap().metric_rows, 0);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_second_lock_on_a_run_is_refused_until_the_first_is_dropped() {
        let d = dir("lock");
        let first = lock(&d).unwrap();
        let e = lock(&d).unwrap_err().to_string();
        assert!(e.contains("another trainer process"), "{e}");
        drop(first);
        assert!(lock(&d).is_ok());
        std::fs::remove_dir_all(&d).unwrap();
    }
}

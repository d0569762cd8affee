//! What a run leaves on disk and how it stays consistent: the run directory's lock and checkpoint
//! pointer, logs cut back on resume, and the TensorBoard event files.
//!
//! - [`metrics`]: the metric names and `metrics.csv` read back as columns.
//! - [`rundir`]: one writer per run, `checkpoints/latest`, log truncation on resume.
//! - [`tensorboard`]: scalar event files TensorBoard opens, and their reader.
//! - [`RunSummary`]: `summary.json`, what `trainer export` needs of a finished run.

use std::path::Path;

use serde::{Deserialize, Serialize};

pub mod metrics;
pub mod rundir;
pub mod tensorboard;

/// `summary.json` of a run directory: written at the end of every `trainer train` (a resumed
/// run's wall time adds to the earlier total), read by `trainer export`. Fields in the file's
/// (alphabetical) order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Where it trained.
    pub device: String,
    /// Environments stepped together.
    pub envs: usize,
    /// Batched steps done.
    pub steps: u64,
    /// Training wall time over every invocation, s.
    pub wall_s: f64,
}

impl RunSummary {
    /// The file's path in `run`.
    pub fn path(run: &Path) -> std::path::PathBuf {
        run.join("summary.json")
    }

    /// The run's summary, if it has a readable one.
    pub fn read(run: &Path) -> Option<RunSummary> {
        let text = std::fs::read_to_string(Self::path(run)).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Writes it into `run` (one line of JSON).
    pub fn write(&self, run: &Path) -> Result<(), crate::error::InputError> {
        let path = Self::path(run);
        std::fs::write(&path, serde_json::to_string(self).expect("json"))
            .map_err(|e| crate::error::InputError::new(format!("{}: {e}", path.display())))
    }
}

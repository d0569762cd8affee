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

/// Writes `bytes` to `path` through a temporary file beside it (`.<name>.tmp`), synced, and a
/// rename: a reader sees the old file or the new one, never half of one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), crate::error::InputError> {
    let mut name = std::ffi::OsString::from(".");
    name.push(path.file_name().unwrap_or_default());
    name.push(".tmp");
    let tmp = path.with_file_name(name);
    std::fs::write(&tmp, bytes)
        .and_then(|_| std::fs::File::open(&tmp)?.sync_all())
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            crate::error::InputError::new(format!("{}: cannot write: {e}", path.display()))
        })
}

/// Where a run (or a policy) came from: the program, its source and how it was invoked.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The exact command line, arguments separated by spaces (quoted where they hold spaces).
    pub command_line: String,
    /// Where it ran.
    pub device: String,
    /// The git commit of the source tree the binary was built from (`unknown` outside git).
    pub git_commit: String,
    /// Whether that tree had uncommitted changes (`true`, `false`, `unknown`).
    pub git_dirty: String,
    /// shoal's version.
    pub shoal_version: String,
}

impl Provenance {
    /// This process's provenance, running on `device`.
    pub fn current(device: &str) -> Provenance {
        let args: Vec<String> = std::env::args()
            .map(|a| {
                if a.contains(char::is_whitespace) {
                    format!("'{a}'")
                } else {
                    a
                }
            })
            .collect();
        Provenance {
            command_line: args.join(" "),
            device: device.to_string(),
            git_commit: env!("SHOAL_GIT_COMMIT").to_string(),
            git_dirty: env!("SHOAL_GIT_DIRTY").to_string(),
            shoal_version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }
}

/// `summary.json` of a run directory: written at the end of every `trainer train` (a resumed
/// run's wall time adds to the earlier total), read by `trainer export`. Fields in the file's
/// (alphabetical) order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Where it trained.
    pub device: String,
    /// Environments stepped together.
    pub envs: usize,
    /// The last invocation that trained it (absent in runs from before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<Provenance>,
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
        write_atomic(
            &Self::path(run),
            serde_json::to_string(self).expect("json").as_bytes(),
        )
    }
}

//! What a run leaves on disk and how it stays consistent: the run directory's lock and checkpoint
//! pointer, logs cut back on resume, and the TensorBoard event files.
//!
//! - [`metrics`]: the metric names and `metrics.csv` read back as columns.
//! - [`rundir`]: one writer per run, `checkpoints/latest`, log truncation on resume.
//! - [`tensorboard`]: scalar event files TensorBoard opens, and their reader.

pub mod metrics;
pub mod rundir;
pub mod tensorboard;

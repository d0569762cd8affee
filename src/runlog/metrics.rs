//! The metric vocabulary of a run (CleanRL's names plus ours) shared by the writer (`train`), the
//! readers (`trainer plot`, `trainer export`) and the tests, and `metrics.csv` read back as
//! columns.

use std::path::Path;

use crate::config::ROLES;
use crate::error::InputError;
use crate::sim::reward::TERMS;

/// Formation-steps per second over the interval (wall clock).
pub const SPS: &str = "charts/SPS";
/// Episodes that ended in the interval.
pub const EPISODES: &str = "charts/episodes";
/// Their success rate.
pub const SUCCESS_RATE: &str = "charts/success_rate";
/// Their collision rate.
pub const COLLISION_RATE: &str = "charts/collision_rate";
/// Their time-out rate.
pub const TIMEOUT_RATE: &str = "charts/timeout_rate";

/// Mean episodic return of a role's vehicles.
pub fn episodic_return(role: &str) -> String {
    format!("charts/episodic_return/{role}")
}

/// A role's mean critic loss.
pub fn qf_loss(role: &str) -> String {
    format!("losses/qf_loss/{role}")
}

/// A role's mean actor loss.
pub fn actor_loss(role: &str) -> String {
    format!("losses/actor_loss/{role}")
}

/// A role's mean Q value on its mini-batches.
pub fn q_mean(role: &str) -> String {
    format!("losses/q_mean/{role}")
}

/// A role's mean reward term per vehicle-step.
pub fn reward_term(term: &str, role: &str) -> String {
    format!("reward/{term}/{role}")
}

/// Every metric in column order (`metrics.csv` after `step`, and the TensorBoard tags).
pub fn names() -> Vec<String> {
    let mut m: Vec<String> = [SPS, EPISODES, SUCCESS_RATE, COLLISION_RATE, TIMEOUT_RATE]
        .iter()
        .map(|s| s.to_string())
        .collect();
    for r in ROLES {
        m.push(episodic_return(r));
        m.push(qf_loss(r));
        m.push(actor_loss(r));
        m.push(q_mean(r));
        for t in TERMS {
            m.push(reward_term(t, r));
        }
    }
    m
}

/// A run's `metrics.csv` as columns: `(header, rows)`; empty cells are NaN.
pub fn read(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>), InputError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| InputError::new(format!("{}: cannot read: {e}", path.display())))?;
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .ok_or_else(|| InputError::new(format!("{}: empty", path.display())))?
        .split(',')
        .map(str::to_string)
        .collect();
    let mut rows = Vec::new();
    for (i, l) in lines.enumerate() {
        let r: Vec<f64> = l
            .split(',')
            .map(|c| {
                if c.is_empty() {
                    Ok(f64::NAN)
                } else {
                    c.parse::<f64>()
                }
            })
            .collect::<Result<_, _>>()
            .map_err(|_| InputError::new(format!("{}:{}: not a number", path.display(), i + 2)))?;
        if r.len() != header.len() {
            return Err(InputError::new(format!(
                "{}:{}: {} columns, header has {}",
                path.display(),
                i + 2,
                r.len(),
                header.len()
            )));
        }
        rows.push(r);
    }
    Ok((header, rows))
}

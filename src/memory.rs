//! Memory a run needs, estimated from its configuration before anything is allocated and compared
//! with what the machine has, so a configuration that cannot fit is one input error naming its
//! largest key (and the bytes needed and available), never an allocation abort part-way in.
//!
//! The estimates are upper bounds of the host memory the CPU path holds: the environment rows
//! ([`env_bytes`]), the three agents' replay rings and networks ([`training_needs`]). A wgpu
//! device's own limits are checked where its buffers are made (`wgsl_env`).

use crate::config::Config;
use crate::error::InputError;
use crate::sim::reward::NUM_TERMS;

/// Environment variable that caps the memory this process may plan for, bytes (for sharing a
/// machine, and for the tests); without it, what the OS reports as available.
pub const LIMIT_VAR: &str = "SHOAL_MEMORY_LIMIT_BYTES";

/// One part of a run's memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Need {
    /// The config key that sizes it.
    pub key: &'static str,
    /// What it is, for the message.
    pub what: &'static str,
    /// Bytes.
    pub bytes: f64,
}

/// Observation length of each role (leader, left, right) as the learners size them.
fn role_dims(cfg: &Config) -> [usize; 3] {
    let n = cfg.num_vehicles();
    let d = |v: usize| crate::sim::env::obs_dim(cfg, v.min(n - 1));
    [d(0), d(1), d(1)]
}

/// Bytes of `n` environment rows on the CPU reference: the rows' state (the delay history
/// included), the step outputs, and the copies the loops around it hold; doubled for allocator
/// slack.
pub fn env_bytes(cfg: &Config, n: usize) -> f64 {
    let nveh = cfg.num_vehicles() as f64;
    let obs_row: usize = (0..cfg.num_vehicles())
        .map(|v| crate::sim::env::obs_dim(cfg, v))
        .sum();
    let ring = if cfg.delay.enabled {
        (cfg.delay.max / cfg.vehicle.dt).ceil() as f64 + 1.0
    } else {
        1.0
    };
    let row = nveh * (24.0 + 12.0 + 4.0 + 4.0 + 8.0)
        + ring * nveh * 24.0
        + cfg.obstacles.count.max(crate::config::MAX_OBSTACLES as u32) as f64 * 12.0
        + 256.0;
    let output = obs_row as f64 * 8.0 + nveh * (8.0 + NUM_TERMS as f64 * 4.0) + 16.0;
    // Observations, actions and noise as the loops hold them (tensors, traces, records).
    let around = obs_row as f64 * 16.0 + nveh * 2.0 * 4.0 * 4.0 + 256.0;
    2.0 * n as f64 * (row + output + around)
}

/// What `trainer train` needs beyond the environment: replay rings, networks with their targets,
/// gradients and Adam moments, and the mini-batch activations, for the three agents.
pub fn training_needs(cfg: &Config) -> Vec<Need> {
    let t = &cfg.train;
    let [h0, h1] = t.td3.hidden.map(|h| h as f64);
    let batch = t.td3.batch_size as f64;
    let mut replay = 0.0;
    let mut nets = 0.0;
    let mut act = 0.0;
    for d in role_dims(cfg) {
        let d = d as f64;
        replay += t.replay_size as f64 * (2.0 * d + 5.0) * 4.0;
        let actor = (d + 1.0) * h0 + (h0 + 1.0) * h1 + (h1 + 1.0) * 2.0;
        let critic = (d + 3.0) * h0 + (h0 + 1.0) * h1 + (h1 + 1.0);
        // Parameters, targets, gradients, two Adam moments, and one spare copy (autodiff).
        nets += (actor + 2.0 * critic) * 4.0 * 6.0;
        // Forward and backward activations of the actor, two critics and their targets.
        act += batch * (h0 + h1) * 4.0 * 16.0 + batch * (2.0 * d + 5.0) * 4.0 * 2.0;
    }
    vec![
        Need {
            key: "train.replay_size",
            what: "replay rings",
            bytes: replay,
        },
        Need {
            key: "train.td3.hidden",
            what: "networks",
            bytes: nets,
        },
        Need {
            key: "train.td3.batch_size",
            what: "mini-batches",
            bytes: act,
        },
    ]
}

/// Bytes this process may plan for: [`LIMIT_VAR`] if set, else the smaller of the OS's available
/// memory and the cgroup's remaining limit; `None` where neither can be read.
pub fn available() -> Option<f64> {
    if let Some(v) = std::env::var_os(LIMIT_VAR) {
        return v.to_str().and_then(|s| s.trim().parse::<f64>().ok());
    }
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok().and_then(|s| {
        s.lines()
            .find(|l| l.starts_with("MemAvailable:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
            .map(|kb| kb * 1024.0)
    });
    let read = |p: &str| {
        std::fs::read_to_string(p)
            .ok()
            .and_then(|s| s.trim().parse::<f64>().ok())
    };
    let cgroup = read("/sys/fs/cgroup/memory.max")
        .map(|max| max - read("/sys/fs/cgroup/memory.current").unwrap_or(0.0));
    match (meminfo, cgroup) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// Bytes in a unit people read (GB/MB/kB, decimal).
pub fn human(bytes: f64) -> String {
    if bytes >= 1e9 {
        format!("{:.1} GB", bytes / 1e9)
    } else if bytes >= 1e6 {
        format!("{:.1} MB", bytes / 1e6)
    } else {
        format!("{:.0} kB", bytes / 1e3)
    }
}

/// Checks that `needs` fit in `available` bytes (unknown: no check); the error names the largest
/// part's key, every part, the total and what is available.
pub fn check(needs: &[Need], available: Option<f64>, origin: &str) -> Result<(), InputError> {
    let Some(avail) = available else {
        return Ok(());
    };
    let total: f64 = needs.iter().map(|n| n.bytes).sum();
    if total <= avail {
        return Ok(());
    }
    let largest = needs
        .iter()
        .max_by(|a, b| a.bytes.total_cmp(&b.bytes))
        .expect("at least one need");
    let parts: Vec<String> = needs
        .iter()
        .map(|n| format!("{} {}", n.what, human(n.bytes)))
        .collect();
    Err(InputError::new(format!(
        "{origin}: key `{}`: this run needs {} bytes ({}: {}) but {} bytes ({}) are available; make `{}` smaller",
        largest.key,
        total.round() as u64,
        human(total),
        parts.join(", "),
        avail.round() as u64,
        human(avail),
        largest.key
    )))
}

/// The environment's need for `n` rows, under the name of the key (or flag) that sets `n`.
pub fn env_need(cfg: &Config, n: usize, key: &'static str) -> Need {
    Need {
        key,
        what: "environments",
        bytes: env_bytes(cfg, n),
    }
}

#[cfg(test)]
mod tests {
    //! The estimate must grow with what sizes it, and the check must name the key that dominates.
    use super::*;

    #[test]
    fn a_billion_row_replay_names_replay_size_with_both_byte_counts() {
        let mut cfg = Config::default();
        cfg.train.replay_size = 100_000_000;
        let mut needs = training_needs(&cfg);
        needs.push(env_need(&cfg, cfg.envs as usize, "envs"));
        let e = check(&needs, Some(24e9), "c.toml").unwrap_err().to_string();
        assert!(e.contains("key `train.replay_size`"), "{e}");
        assert!(e.contains("24000000000 bytes"), "{e}");
        assert!(!e.contains('\n'));
        // The default fits in a few GB.
        let needs = training_needs(&Config::default());
        assert!(check(&needs, Some(4e9), "c.toml").is_ok());
    }

    #[test]
    fn wide_networks_name_hidden_and_long_delays_grow_the_environment() {
        let mut cfg = Config::default();
        cfg.train.td3.hidden = [4096, 4096];
        cfg.train.replay_size = 1000;
        let e = check(&training_needs(&cfg), Some(1e9), "c.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("key `train.td3.hidden`"), "{e}");
        let plain = env_bytes(&cfg, 4096);
        cfg.delay.enabled = true;
        cfg.delay.max = 10.0;
        cfg.vehicle.dt = 1e-3;
        assert!(env_bytes(&cfg, 4096) > 100.0 * plain);
        assert!(check(&[], None, "x").is_ok());
    }
}

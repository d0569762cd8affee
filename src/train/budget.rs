//! The memory `trainer train` needs beyond the environment rows, for the check before anything is
//! allocated (`crate::memory`).

use crate::config::Config;
use crate::memory::Need;

/// Observation length of each role (leader, left, right) as the learners size them.
fn role_dims(cfg: &Config) -> [usize; 3] {
    let n = cfg.num_vehicles();
    let d = |v: usize| crate::sim::env::obs_dim(cfg, v.min(n - 1));
    [d(0), d(1), d(1)]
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

#[cfg(test)]
mod tests {
    //! The replay and the networks must each be able to dominate the estimate.
    use super::*;
    use crate::memory::check;

    #[test]
    fn a_huge_replay_names_replay_size_and_wide_networks_name_hidden() {
        let mut cfg = Config::default();
        cfg.train.replay_size = 100_000_000;
        let e = check(&training_needs(&cfg), Some(24e9), "c.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("key `train.replay_size`"), "{e}");
        assert!(check(&training_needs(&Config::default()), Some(4e9), "c.toml").is_ok());
        cfg.train.replay_size = 1000;
        cfg.train.td3.hidden = [4096, 4096];
        let e = check(&training_needs(&cfg), Some(1e9), "c.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("key `train.td3.hidden`"), "{e}");
    }
}

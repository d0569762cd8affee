//! `trainer rollout`: steps a batch of formations on the CPU reference with a random policy and
//! reports throughput and how episodes ended — the end-to-end smoke run of the environment until
//! training lands.

use std::time::Instant;

use crate::config::Config;
use crate::error::InputError;
use crate::sim::env::{BatchedEnv, event, random_actions};

/// What a rollout measured.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct RolloutStats {
    /// Rows stepped together.
    pub envs: usize,
    /// Batched steps taken.
    pub steps: u32,
    /// Formation-steps per second (rows × steps / wall time).
    pub formation_steps_per_s: f64,
    /// Vehicles per formation.
    pub vehicles: usize,
    /// Episodes that ended.
    pub episodes: u64,
    /// Of those: leader reached the target.
    pub reached: u64,
    /// Of those: an obstacle collision happened.
    pub obstacle_collisions: u64,
    /// Of those: an AUV–AUV collision happened.
    pub auv_collisions: u64,
    /// Of those: a vehicle left the arena.
    pub left_arena: u64,
    /// Of those: the time limit was hit.
    pub timeouts: u64,
    /// Mean return of each vehicle over ended episodes.
    pub mean_return: Vec<f64>,
    /// Mean length of ended episodes, decisions.
    pub mean_length: f64,
}

/// Runs `steps` random-policy steps of `cfg.envs` rows on `threads` threads (0 = all cores).
pub fn run(cfg: &Config, steps: u32, threads: usize) -> Result<RolloutStats, InputError> {
    let n = cfg.envs as usize;
    let mut env = BatchedEnv::new(cfg, n, threads)?;
    let nveh = env.params().nveh;
    let mut actions = vec![0.0; n * nveh * 2];
    let mut st = RolloutStats {
        envs: n,
        steps,
        vehicles: nveh,
        mean_return: vec![0.0; nveh],
        ..Default::default()
    };
    let mut len_sum = 0u64;
    let start = Instant::now();
    for k in 1..=steps {
        random_actions(cfg.seed, k, n, nveh, &mut actions);
        let out = env.step(&actions);
        if let Some(i) = out.events.iter().position(|e| e & event::NONFINITE != 0) {
            return Err(InputError::new(format!(
                "non-finite vehicle state in env {i} at step {k}: the physics diverged (check vehicle.dt and the coefficients)"
            )));
        }
        if let Some(i) = out.reward.iter().position(|r| !r.is_finite()) {
            return Err(InputError::new(format!(
                "non-finite reward of env {} vehicle {} at step {k}",
                i / nveh,
                i % nveh
            )));
        }
        for i in 0..n {
            if !(out.terminated[i] || out.truncated[i]) {
                continue;
            }
            let ev = out.events[i];
            st.episodes += 1;
            st.reached += (ev & event::REACHED != 0) as u64;
            st.obstacle_collisions += (ev & event::OBSTACLE_COLLISION != 0) as u64;
            st.auv_collisions += (ev & event::AUV_COLLISION != 0) as u64;
            st.left_arena += (ev & event::LEFT_ARENA != 0) as u64;
            st.timeouts += (ev & event::TIME_LIMIT != 0) as u64;
            len_sum += out.episode_length[i] as u64;
            for v in 0..nveh {
                st.mean_return[v] += out.episode_return[i * nveh + v] as f64;
            }
        }
    }
    let secs = start.elapsed().as_secs_f64();
    st.formation_steps_per_s = (n as f64 * steps as f64) / secs.max(1e-9);
    if st.episodes > 0 {
        for r in &mut st.mean_return {
            *r /= st.episodes as f64;
        }
        st.mean_length = len_sum as f64 / st.episodes as f64;
    }
    Ok(st)
}

impl std::fmt::Display for RolloutStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "rollout: {} envs × {} steps, random policy",
            self.envs, self.steps
        )?;
        writeln!(
            f,
            "throughput: {:.0} formation-steps/s ({:.0} AUV-steps/s)",
            self.formation_steps_per_s,
            self.formation_steps_per_s * self.vehicles as f64
        )?;
        writeln!(
            f,
            "episodes ended: {} (mean length {:.1} decisions)",
            self.episodes, self.mean_length
        )?;
        writeln!(
            f,
            "  reached target {} | obstacle collision {} | AUV collision {} | left arena {} | time limit {}",
            self.reached,
            self.obstacle_collisions,
            self.auv_collisions,
            self.left_arena,
            self.timeouts
        )?;
        let names: Vec<String> = (0..self.vehicles)
            .map(|v| {
                if v == 0 {
                    "L".to_string()
                } else {
                    format!("F{v}")
                }
            })
            .collect();
        let rets: Vec<String> = names
            .iter()
            .zip(&self.mean_return)
            .map(|(n, r)| format!("{n} {r:.1}"))
            .collect();
        write!(f, "mean episode return: {}", rets.join(" | "))
    }
}

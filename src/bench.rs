//! Environment throughput, WGSL kernels against the CPU reference in one run so the ratio is fair:
//! behind `trainer bench` and `cargo bench`.
//!
//! Method: per batch size, build the environment, take a few warm-up steps (the first compiles the
//! kernel), then time whole steps until `min_secs` have passed (at least 5 steps). The WGSL path
//! cycles through action tensors already on the device and is synchronised (a read-back of one
//! value) before the clock stops, so the figure is device time, not enqueue time.

use std::time::Instant;

use burn::tensor::{Tensor, TensorData};
use rayon::prelude::*;
use serde::Serialize;

use crate::config::Config;
use crate::error::InputError;
use crate::gpu::device::WgpuDevice;
use crate::gpu::wgsl_env::WgslEnv;
use crate::sim::env::{BatchedEnv, random_actions};

/// One measurement.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    /// `wgsl` or `cpu`.
    pub backend: String,
    /// Adapter or CPU description.
    pub device: String,
    /// Formations stepped together.
    pub envs: usize,
    /// Steps timed.
    pub steps: u32,
    /// Formation-steps per second.
    pub formation_steps_per_s: f64,
    /// AUV-steps per second (formation-steps × vehicles).
    pub auv_steps_per_s: f64,
}

fn row(backend: &str, device: &str, envs: usize, steps: u32, secs: f64, nveh: usize) -> BenchRow {
    let fs = envs as f64 * steps as f64 / secs;
    BenchRow {
        backend: backend.into(),
        device: device.into(),
        envs,
        steps,
        formation_steps_per_s: fs,
        auv_steps_per_s: fs * nveh as f64,
    }
}

fn action_batches(seed: u64, n: usize, nveh: usize) -> Vec<Vec<f32>> {
    (0..8)
        .map(|k| {
            let mut a = vec![0.0; n * nveh * 2];
            random_actions(seed, k + 1, n, nveh, &mut a);
            a
        })
        .collect()
}

/// CPU reference throughput at `n` rows on `threads` threads (0 = all cores).
pub fn cpu(cfg: &Config, n: usize, threads: usize, min_secs: f64) -> Result<BenchRow, InputError> {
    let mut env = BatchedEnv::new(cfg, n, threads)?;
    let nveh = env.params().nveh;
    let batches = action_batches(cfg.seed, n, nveh);
    for b in batches.iter().take(2) {
        env.step(b);
    }
    let start = Instant::now();
    let mut steps = 0u32;
    while start.elapsed().as_secs_f64() < min_secs || steps < 5 {
        env.step(&batches[steps as usize % batches.len()]);
        steps += 1;
    }
    let secs = start.elapsed().as_secs_f64();
    let cores = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |c| c.get())
    } else {
        threads
    };
    Ok(row(
        "cpu",
        &format!("CPU reference, {cores} threads"),
        n,
        steps,
        secs,
        nveh,
    ))
}

/// WGSL throughput at `n` rows on `dev`.
pub fn wgsl(
    cfg: &Config,
    n: usize,
    dev: &WgpuDevice,
    min_secs: f64,
) -> Result<BenchRow, InputError> {
    let mut env = WgslEnv::new(cfg, n, &dev.device, dev.max_binding)?;
    let nveh = env.params().nveh;
    let batches: Vec<Tensor<1>> = action_batches(cfg.seed, n, nveh)
        .into_iter()
        .map(|a| {
            let len = a.len();
            Tensor::<1>::from_data(TensorData::new(a, [len]), &dev.device)
        })
        .collect();
    for b in batches.iter().take(3) {
        env.step(b.clone());
    }
    env.sync();
    let start = Instant::now();
    let mut steps = 0u32;
    // Enqueue in chunks and synchronise after each, so the clock sees device time.
    while start.elapsed().as_secs_f64() < min_secs || steps < 5 {
        for _ in 0..8 {
            env.step(batches[steps as usize % batches.len()].clone());
            steps += 1;
        }
        env.sync();
    }
    let secs = start.elapsed().as_secs_f64();
    Ok(row("wgsl", &dev.name, n, steps, secs, nveh))
}

/// A Markdown table of the rows, with the WGSL/CPU ratio per batch size.
pub fn markdown(rows: &[BenchRow]) -> String {
    let mut s = String::from(
        "| envs | backend | device | formation-steps/s | AUV-steps/s | WGSL / CPU |\n|---:|---|---|---:|---:|---:|\n",
    );
    for r in rows {
        let ratio = if r.backend == "wgsl" {
            rows.iter()
                .find(|c| c.backend == "cpu" && c.envs == r.envs)
                .map_or(String::from("—"), |c| {
                    format!("{:.2}×", r.formation_steps_per_s / c.formation_steps_per_s)
                })
        } else {
            String::from("—")
        };
        s += &format!(
            "| {} | {} | {} | {:.0} | {:.0} | {} |\n",
            r.envs, r.backend, r.device, r.formation_steps_per_s, r.auv_steps_per_s, ratio
        );
    }
    s
}

/// One learner measurement (`trainer bench --learner`; the JSON key `learner` holds a list).
#[derive(Clone, Debug, Serialize)]
pub struct LearnerRow {
    /// Which update: `shoal CPU learner` (hand-written) or `burn autodiff`.
    pub learner: String,
    /// Where it ran.
    pub device: String,
    /// Mini-batch size.
    pub batch: usize,
    /// Learners updating at once (tasks of rayon's pool).
    pub agents: usize,
    /// Updates done, all agents together.
    pub updates: u32,
    /// Updates per second, all agents together.
    pub updates_per_s: f64,
}

/// Learner throughput: TD3 updates per second (400/300 networks of the config, observation 9,
/// action 2 — a follower of approach 1) at `batch`, on `device`, with `agents` learners updating
/// at once, one update each per round as tasks of rayon's global pool, as `trainer train` runs
/// the three roles on the CPU path (`agents = 1`: one learner alone), each running `engine` (on the CPU device `Burn` is the comparison for
/// the hand-written update, [`crate::learn::td3::cpu`]). Every update reads its losses back, so
/// each one is synchronised. The rate counts the updates of all agents (its inverse, the wall
/// time per update, is what three learners cost per update when they share the cores).
pub fn learner(
    cfg: &Config,
    device: &burn::tensor::Device,
    device_name: &str,
    batch: usize,
    agents: usize,
    engine: crate::learn::td3::LearnerEngine,
    min_secs: f64,
) -> LearnerRow {
    use crate::config::Td3Config;
    use crate::learn::td3::{Batch, LearnerEngine, Td3};
    let td3 = Td3Config {
        batch_size: batch,
        ..cfg.train.td3.clone()
    };
    let rnd = |cols: usize| {
        Tensor::<2>::random(
            [batch, cols],
            burn::tensor::Distribution::Uniform(-1.0, 1.0),
            device,
        )
    };
    let b = Batch {
        obs: rnd(9),
        act: rnd(2),
        reward: rnd(1),
        next_obs: rnd(9),
        discount: rnd(1).lower_equal_elem(0.9).float().mul_scalar(0.99),
        demo: None,
    };
    let mut learners: Vec<Td3> = (0..agents)
        .map(|_| Td3::with_engine(9, 2, td3.clone(), device, engine))
        .collect();
    for l in &mut learners {
        l.update(&b);
    }
    let start = Instant::now();
    let mut rounds = 0u32;
    while start.elapsed().as_secs_f64() < min_secs || rounds < 5 {
        learners.par_iter_mut().for_each(|agent| {
            agent.update(&b);
        });
        rounds += 1;
    }
    let secs = start.elapsed().as_secs_f64();
    let updates = rounds * agents as u32;
    LearnerRow {
        learner: match engine {
            LearnerEngine::Cpu => "shoal CPU learner".into(),
            LearnerEngine::Burn => "burn autodiff".into(),
        },
        device: device_name.into(),
        batch,
        agents,
        updates,
        updates_per_s: updates as f64 / secs,
    }
}

/// A Markdown table of learner rows.
pub fn learner_markdown(rows: &[LearnerRow]) -> String {
    let mut s = String::from(
        "| batch | learner | device | agents at once | updates/s (all agents) | wall ms per update |\n|---:|---|---|---:|---:|---:|\n",
    );
    for r in rows {
        s += &format!(
            "| {} | {} | {} | {} | {:.1} | {:.1} |\n",
            r.batch,
            r.learner,
            r.device,
            r.agents,
            r.updates_per_s,
            1000.0 / r.updates_per_s
        );
    }
    s
}

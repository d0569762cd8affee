//! CPU reference throughput: formation-steps per second of `BatchedEnv::step` at 1, 64 and 4096
//! environments, on one thread and on every core, with the default config (approach 1, six
//! obstacles, paper observation) and random actions. `cargo bench` prints a Markdown table for
//! BENCHMARKS.md. (A plain harness: criterion as a dev-dependency would fork the build of burn,
//! see Cargo.toml.)
//!
//! Method: per configuration, warm up for 0.3 s, then time batches of steps until 2 s have passed;
//! report the median of the per-batch rates and the spread (min–max) across batches.

use std::time::{Duration, Instant};

use shoal::config::Config;
use shoal::env::{BatchedEnv, random_actions};

fn measure(cfg: &Config, n: usize, threads: usize) -> (f64, f64, f64) {
    let mut env = BatchedEnv::new(cfg, n, threads).unwrap();
    let nveh = env.params().nveh;
    // A fixed pool of action batches, cycled, so action generation is not measured.
    let batches: Vec<Vec<f32>> = (0..16)
        .map(|k| {
            let mut a = vec![0.0; n * nveh * 2];
            random_actions(1, k, n, nveh, &mut a);
            a
        })
        .collect();
    // Steps per timed batch: about 20 ms of work.
    let mut per_batch = 1usize;
    let mut sink = 0.0f32;
    let warm = Instant::now();
    let mut k = 0;
    while warm.elapsed() < Duration::from_millis(300) {
        let t = Instant::now();
        for _ in 0..per_batch {
            k = (k + 1) % batches.len();
            sink += env.step(&batches[k]).reward[0];
        }
        if t.elapsed() < Duration::from_millis(20) {
            per_batch *= 2;
        }
    }
    let mut rates = Vec::new();
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(2) || rates.len() < 5 {
        let t = Instant::now();
        for _ in 0..per_batch {
            k = (k + 1) % batches.len();
            sink += env.step(&batches[k]).reward[0];
        }
        rates.push((per_batch * n) as f64 / t.elapsed().as_secs_f64());
    }
    std::hint::black_box(sink);
    rates.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (rates[rates.len() / 2], rates[0], rates[rates.len() - 1])
}

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` would pass nothing useful: run only
    // when benchmarking.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let cfg = Config::default();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("| envs | threads | formation-steps/s (median) | min–max | AUV-steps/s |");
    println!("|---:|---:|---:|---:|---:|");
    for &n in &[1usize, 64, 4096] {
        for &threads in &[1usize, cores] {
            let (med, lo, hi) = measure(&cfg, n, threads);
            println!(
                "| {n} | {threads} | {med:.0} | {lo:.0}–{hi:.0} | {:.0} |",
                med * cfg.num_vehicles() as f64
            );
        }
    }
}

//! `cargo bench`: CPU reference throughput at 1, 64 and 4096 environments on one thread and on
//! every core, then the WGSL kernels against the CPU reference from 256 to 65 536 environments on
//! the wgpu adapter present (hardware first, else lavapipe), as Markdown tables for BENCHMARKS.md.
//! The measurement code is `shoal::bench`, shared with `trainer bench`. (A plain harness:
//! criterion as a dev-dependency would fork the build of burn, see Cargo.toml.)

use shoal::bench::{cpu, markdown, wgsl};
use shoal::config::Config;
use shoal::gpu::device::{DeviceChoice, Opened, open};

fn main() {
    // `cargo bench` passes `--bench`; under `cargo test --benches` do nothing.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let cfg = Config::default();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut rows = Vec::new();
    for &n in &[1usize, 64, 4096] {
        for &threads in &[1usize, cores] {
            rows.push(cpu(&cfg, n, threads, 2.0).unwrap());
        }
    }
    println!("CPU reference\n\n{}", markdown(&rows));
    let dev = open(DeviceChoice::Gpu).or_else(|_| open(DeviceChoice::Software));
    let Ok(Opened::Wgpu(dev)) = dev else {
        println!("no wgpu adapter: WGSL path not measured");
        return;
    };
    let mut rows = Vec::new();
    for &n in &[256usize, 4096, 65536] {
        rows.push(wgsl(&cfg, n, &dev, 2.0).unwrap());
        rows.push(cpu(&cfg, n, 0, 2.0).unwrap());
    }
    println!("WGSL against the CPU reference\n\n{}", markdown(&rows));
}

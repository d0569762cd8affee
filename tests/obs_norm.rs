//! Observation standardisation (`train.td3.obs_norm`, `shoal::learn::obs_norm`) end to end on the
//! CPU path: a run measures each role's statistics when it begins to learn and checkpoints them;
//! a resumed run keeps them rather than measuring again; the policy loaded from the run, and the
//! policy exported from it, take the raw observation and act as the standardising agents do; a
//! run without the key writes no statistics.

use burn::tensor::{Device, Distribution, Tensor};
use shoal::config::{Config, EvalActor, ROLES};
use shoal::gpu::device::DeviceChoice;
use shoal::learn::obs_norm::{FILE, ObsNorm};
use shoal::learn::policy;
use shoal::train::{RunOptions, new_learners, run};

mod common;
use common::{TempDir, assert_input_error, small_task, trainer};

fn short(obs_norm: bool, steps: u64) -> Config {
    let mut cfg = small_task();
    cfg.train.guide_envs = 0;
    cfg.train.td3.bc_weight = 0.0;
    cfg.train.steps = steps;
    cfg.train.learning_starts = 1600; // 50 batched steps of warm-up
    cfg.train.checkpoint_every = 100;
    cfg.train.eval_episodes = 4;
    cfg.train.td3.obs_norm = obs_norm;
    cfg
}

fn opts(root: &std::path::Path, resume: Option<std::path::PathBuf>) -> RunOptions {
    RunOptions {
        device: DeviceChoice::Cpu,
        out_root: root.to_path_buf(),
        resume,
        quiet: true,
    }
}

/// Each role's statistics in checkpoint `step` of `run` (observation widths `dims`).
fn statistics(run: &std::path::Path, step: u64, dims: &[usize; 3]) -> Vec<ObsNorm> {
    let ck = run.join("checkpoints").join(format!("step_{step}"));
    ROLES
        .iter()
        .zip(dims)
        .map(|(r, d)| {
            ObsNorm::read(&ck.join(r), *d)
                .unwrap()
                .unwrap_or_else(|| panic!("{r}: no {FILE} in {}", ck.display()))
        })
        .collect()
}

#[test]
fn a_standardised_run_keeps_its_statistics_and_its_policies_act_on_the_raw_observation() {
    let root = TempDir::new("obs-norm");
    let cfg = short(true, 200);
    let first = run(&cfg, &opts(&root, None)).unwrap();
    let p = shoal::sim::env::EnvParams::new(&cfg).unwrap();
    let dims = [p.obs_dim[0], p.obs_dim[1], p.obs_dim[1]];
    let stats = statistics(&first.run_dir, 200, &dims);
    for (r, n) in stats.iter().enumerate() {
        assert_eq!(n.dim(), dims[r], "{}: one statistic per element", ROLES[r]);
        // Measured, not the identity: the warm-up moved the observation.
        assert!(
            n.mean.iter().any(|m| m.abs() > 1e-3)
                && n.std
                    .iter()
                    .any(|s| (s - 1.0).abs() > 1e-2 && *s > 2.0 * shoal::learn::obs_norm::MIN_STD),
            "{}: {n:?}",
            ROLES[r]
        );
    }
    // Resumed for 100 more steps: the same statistics, not measured again over the new replay.
    let more = short(true, 300);
    run(&more, &opts(&root, Some(first.run_dir.clone()))).unwrap();
    assert_eq!(
        statistics(&first.run_dir, 300, &dims),
        stats,
        "fixed once measured"
    );

    // The agents as a resumed training holds them (standardising), against the policy loaded from
    // the run (statistics folded into the first layer) and the policy exported from it.
    let device = Device::flex();
    let mut agents = new_learners(&more, &dims, &device);
    let ck = first.run_dir.join("checkpoints").join("step_300");
    for (r, a) in agents.iter_mut().enumerate() {
        a.load(&ck.join(ROLES[r])).unwrap();
        assert!(a.obs_norm().is_some(), "{}: statistics loaded", ROLES[r]);
    }
    let loaded = policy::load(&first.run_dir, &device).unwrap();
    let out = root.join("exported");
    policy::export(&loaded, &out).unwrap();
    assert!(!out.join(FILE).exists() && !out.join("leader").exists());
    let exported = policy::load(&out, &device).unwrap();
    for r in 0..3 {
        // Raw observations of their scale: the heading terms reach ±π.
        let x = Tensor::<2>::random([64, dims[r]], Distribution::Uniform(-3.0, 3.0), &device);
        let agent = agents[r].act_as(EvalActor::Target, x.clone());
        for (what, pol) in [("loaded", &loaded), ("exported", &exported)] {
            let d = (pol.act(r, x.clone()) - agent.clone())
                .abs()
                .max()
                .into_scalar::<f32>();
            assert!(d < 1e-4, "{} {what}: actions differ by {d}", ROLES[r]);
        }
        // Without the fold the loaded actor would act differently: the check can fail.
        let unstandardised = loaded.act(r, stats[r].apply(x.clone()));
        let apart = (unstandardised - agent).abs().max().into_scalar::<f32>();
        assert!(
            apart > 1e-3,
            "{}: standardising made no difference ({apart})",
            ROLES[r]
        );
    }
}

#[test]
fn a_run_without_standardisation_writes_no_statistics() {
    let root = TempDir::new("obs-norm-off");
    let done = run(&short(false, 100), &opts(&root, None)).unwrap();
    let ck = done.run_dir.join("checkpoints").join("step_100");
    for r in ROLES {
        assert!(ck.join(r).join("actor.bpk").exists(), "{r}: checkpointed");
        assert!(!ck.join(r).join(FILE).exists(), "{r}: statistics written");
    }
}

#[test]
fn a_bad_statistics_file_is_one_error_line_naming_it() {
    let root = TempDir::new("obs-norm-bad");
    let done = run(&short(true, 100), &opts(&root, None)).unwrap();
    let file = done
        .run_dir
        .join("checkpoints")
        .join("step_100")
        .join("leader")
        .join(FILE);
    let run_dir = done.run_dir.display().to_string();
    for text in [
        "{\"mean\": [0.0]",                       // not JSON
        "{\"mean\": [0.0], \"std\": [1.0]}",      // one element for a wider observation
        "{\"mean\": [0.0, 1.0], \"std\": [1.0]}", // lengths differ
    ] {
        std::fs::write(&file, text).unwrap();
        let o = trainer(&["eval", "--policy", &run_dir, "--episodes", "1"]);
        assert_input_error(&o, &["leader", FILE]);
    }
}

//! `trainer train` end to end on the CPU path: a short training on a small formation task
//! improves the leader's and both followers' returns over the untrained policy by stated margins; the run directory
//! holds what the docs promise; a resumed run continues its step counter; Ctrl-C writes a
//! checkpoint and exits cleanly; resuming from nothing is an input error.

use std::path::{Path, PathBuf};
use std::process::Command;

use burn::tensor::Device;
use shoal::config::Config;
use shoal::eval::evaluate;
use shoal::gpu::device::DeviceChoice;
use shoal::train::{RunOptions, new_learners, run};

mod common;
use common::{Short, TempDir, small_task, spawn_train};

fn opts(root: &Path) -> RunOptions {
    RunOptions {
        device: DeviceChoice::Cpu,
        out_root: root.to_path_buf(),
        resume: None,
        quiet: true,
    }
}

#[test]
fn short_training_improves_the_leaders_and_followers_returns() {
    assert_training_improves_returns(small_task(), "train-learn");
}

/// The same with three-step returns (`train.td3.n_step`, `learn::nstep`) in the replay.
#[test]
fn short_training_with_three_step_returns_improves_the_returns_too() {
    let mut cfg = small_task();
    cfg.train.td3.n_step = 3;
    assert_training_improves_returns(cfg, "train-learn-nstep");
}

/// The same with the observation standardised (`train.td3.obs_norm`, `learn::obs_norm`).
#[test]
fn short_training_with_standardised_observations_improves_the_returns_too() {
    let mut cfg = small_task();
    cfg.train.td3.obs_norm = true;
    assert_training_improves_returns(cfg, "train-learn-obs-norm");
}

fn assert_training_improves_returns(cfg: shoal::config::Config, tag: &str) {
    let device = Device::flex();
    let p = shoal::sim::env::EnvParams::new(&cfg).unwrap();
    let fresh = new_learners(&cfg, &[p.obs_dim[0], p.obs_dim[1], p.obs_dim[1]], &device);
    // The same evaluation episodes as the run's final evaluation (deterministic policies, no
    // baseline: every vehicle is flown by its learned actor).
    let before = evaluate(
        &cfg,
        &fresh,
        &device,
        cfg.train.eval_episodes as usize,
        cfg.seed.wrapping_add(1_000_003),
    )
    .unwrap();
    let root = TempDir::new(tag);
    let after = run(&cfg, &opts(&root)).unwrap().eval;
    // Returns are negative (penalties); "improves by 25 %" = the penalty shrinks by a quarter.
    // Measured on seeds 0–2: leader −106 → −31…−34, left −81…−87 → −56…−60, right −80…−90 →
    // −55…−59 (followers +29…+39 %).
    for (role, margin) in [(0, 0.25), (1, 0.2), (2, 0.2)] {
        let (b, a) = (before.mean_return[role], after.mean_return[role]);
        assert!(
            a > b + margin * b.abs(),
            "{}: return {b:.1} untrained → {a:.1} trained (needs +{:.0} %)",
            shoal::config::ROLES[role],
            margin * 100.0
        );
    }
}

#[test]
fn run_directory_holds_config_metrics_events_and_checkpoints_and_resume_continues() {
    let mut cfg = Short {
        eval_episodes: 8,
        ..Short::default()
    }
    .config();
    let root = TempDir::new("train-dir");
    let s = run(&cfg, &opts(&root)).unwrap();
    let d = &s.run_dir;
    let name = d.file_name().unwrap().to_string_lossy().to_string();
    assert!(name.starts_with("approach1__0__"), "{name}");
    assert_eq!(
        Config::from_file(&d.join("config.toml")).unwrap(),
        cfg,
        "the resolved config is written"
    );
    let csv = std::fs::read_to_string(d.join("metrics.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert!(
        lines[0].starts_with(&format!("step,{},", shoal::runlog::metrics::SPS))
            && lines[0].contains(&shoal::runlog::metrics::qf_loss("leader"))
    );
    assert_eq!(
        lines[0],
        format!("step,{}", shoal::runlog::metrics::names().join(","))
    );
    assert_eq!(lines.len(), 1 + 3, "rows at steps 40, 80, 120");
    assert!(std::fs::read_dir(d).unwrap().any(|e| {
        e.unwrap()
            .file_name()
            .to_string_lossy()
            .starts_with("events.out.tfevents.")
    }));
    assert_eq!(
        std::fs::read_to_string(d.join("checkpoints/latest")).unwrap(),
        "step_120"
    );
    assert!(d.join("checkpoints/step_100/leader/actor.bpk").exists());
    assert!(d.join("eval.json").exists());
    // Provenance: program version, source commit (with its dirty flag), command line, device;
    // carried into an exported policy's metadata.toml.
    let summary = shoal::runlog::RunSummary::read(d).expect("summary.json");
    let prov = summary.provenance.expect("provenance");
    assert_eq!(prov.shoal_version, env!("CARGO_PKG_VERSION"));
    assert!(
        prov.git_commit.len() == 40 || prov.git_commit == "unknown",
        "{prov:?}"
    );
    assert!(["true", "false", "unknown"].contains(&prov.git_dirty.as_str()));
    assert!(!prov.command_line.is_empty() && prov.device == summary.device);
    let exported = root.join("exported");
    let dev = burn::tensor::Device::flex();
    let p = shoal::learn::policy::load(d, &dev).unwrap();
    shoal::learn::policy::export(&p, &exported).unwrap();
    let meta = shoal::learn::policy::read_meta(&exported).unwrap();
    assert_eq!(meta.provenance.as_ref(), Some(&prov));
    // Resume for 60 more steps: the step counter continues and metrics are appended.
    cfg.train.steps = 180;
    let s2 = run(
        &cfg,
        &RunOptions {
            resume: Some(d.clone()),
            ..opts(&root)
        },
    )
    .unwrap();
    assert_eq!(s2.steps, 180);
    assert_eq!(
        std::fs::read_to_string(d.join("checkpoints/latest")).unwrap(),
        "step_180"
    );
    let csv = std::fs::read_to_string(d.join("metrics.csv")).unwrap();
    assert!(
        csv.lines().last().unwrap().starts_with("160,")
            || csv.lines().last().unwrap().starts_with("180,")
    );
}

#[test]
fn resume_without_a_checkpoint_is_an_input_error() {
    let dir = TempDir::new("train-nockpt");
    let o = Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args([
            "train",
            "--device",
            "cpu",
            "--resume",
            dir.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--resume") && err.contains("checkpoints/latest"),
        "{err}"
    );
}

#[test]
fn ctrl_c_writes_a_checkpoint_and_exits_cleanly() {
    let root = TempDir::new("train-sigint");
    let child = spawn_train(
        &root,
        "envs = 8\n[train]\nsteps = 100000000\nlearning_starts = 0\nlog_every = 10\neval_episodes = 4\nreplay_size = 100000\n[train.td3]\nhidden = [32, 32]\nbatch_size = 32\n",
    );
    // Wait until it is training (a metrics row exists), then interrupt.
    let t0 = std::time::Instant::now();
    loop {
        let csv = std::fs::read_dir(&root)
            .unwrap()
            .filter_map(|e| e.ok())
            .map(|e| e.path().join("metrics.csv"))
            .find(|p| p.exists());
        if csv.is_some_and(|p| {
            std::fs::read_to_string(p)
                .unwrap_or_default()
                .lines()
                .count()
                > 1
        }) {
            break;
        }
        assert!(t0.elapsed().as_secs() < 60, "training did not start");
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let pid = child.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-INT", &pid])
            .status()
            .unwrap()
            .success()
    );
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("interrupted, checkpoint written"),
        "{stdout}"
    );
    let run_dir = std::fs::read_dir(&root)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .find(|p| p.is_dir())
        .unwrap();
    assert!(run_dir.join("checkpoints/latest").exists());
}

#[test]
fn training_on_the_software_adapter_keeps_env_replay_and_learners_on_the_device() {
    let Some(_) = shoal::gpu::device::test_adapter("training_on_the_software_adapter") else {
        return;
    };
    // Demonstrations come from the CPU baseline: the device path has none.
    let mut cfg = Short::tiny().config();
    cfg.train.td3.bc_weight = 0.0;
    cfg.train.updates_per_step = 1;
    cfg.train.replay_size = 10_000;
    cfg.train.td3.hidden = [16, 16];
    cfg.train.td3.batch_size = 16;
    let root = TempDir::new("train-gpu");
    let s = run(
        &cfg,
        &RunOptions {
            device: DeviceChoice::Software,
            ..opts(&root)
        },
    )
    .unwrap();
    assert!(s.device.contains("software wgpu adapter"), "{}", s.device);
    assert_eq!(s.steps, 30);
    let csv = std::fs::read_to_string(s.run_dir.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3);
    // After learning starts, losses are logged.
    let last: Vec<&str> = csv.lines().last().unwrap().split(',').collect();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let q = header
        .iter()
        .position(|h| *h == shoal::runlog::metrics::qf_loss("leader"))
        .unwrap();
    assert!(
        last[q].parse::<f64>().unwrap().is_finite(),
        "critic loss logged: {}",
        last[q]
    );
    assert_eq!(s.eval.episodes, 4);
}

#[test]
fn same_seed_trains_the_same_policies_although_agents_update_in_parallel() {
    // The three agents' updates run on separate threads (CPU path); their randomness is keyed by
    // (seed, agent, update), so thread scheduling cannot change the result.
    let mut cfg = Short {
        steps: 150,
        log_every: 50,
        checkpoint_every: 600,
        eval_episodes: 16,
        ..Short::default()
    }
    .config();
    let root = TempDir::new("train-repro");
    let a = run(&cfg, &opts(&root)).unwrap();
    let b = run(&cfg, &opts(&root)).unwrap();
    // Debug strings, since NaN (no formation error after a 30 s episode) never equals itself.
    assert_eq!(
        format!("{:?}", a.eval),
        format!("{:?}", b.eval),
        "same seed, same evaluation"
    );
    let returns = |d: &Path| {
        let csv = std::fs::read_to_string(d.join("metrics.csv")).unwrap();
        // Everything but the wall-clock column (charts/SPS).
        csv.lines()
            .map(|l| {
                l.split(',')
                    .enumerate()
                    .filter(|(i, _)| *i != 1)
                    .map(|(_, v)| v.to_string())
                    .collect::<Vec<_>>()
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(
        returns(&a.run_dir),
        returns(&b.run_dir),
        "same seed, same training curves and losses"
    );
    cfg.seed = 1;
    let c = run(&cfg, &opts(&root)).unwrap();
    assert_ne!(
        format!("{:?}", a.eval),
        format!("{:?}", c.eval),
        "another seed, another run"
    );
}

#[test]
fn a_diverged_checkpoint_is_refused_by_resume_and_eval_naming_the_file_and_is_kept() {
    let mut cfg = Short::tiny().config();
    let root = TempDir::new("train-diverged");
    let first = run(&cfg, &opts(&root)).unwrap();
    // Overwrite the leader actor's last parameter bytes (its output bias) with NaN bit patterns.
    let ckpt = first.run_dir.join("checkpoints/step_30");
    // Both actors: training resumes from the online one, evaluation flies the target one.
    for file in ["leader/actor.bpk", "leader/actor_target.bpk"] {
        let actor = ckpt.join(file);
        let mut bytes = std::fs::read(&actor).unwrap();
        let len = bytes.len();
        bytes[len - 8..].fill(0xff);
        std::fs::write(&actor, bytes).unwrap();
    }
    cfg.train.steps = 60;
    let resumed = RunOptions {
        resume: Some(first.run_dir.clone()),
        ..opts(&root)
    };
    // Resuming from it is refused on load, naming the file (it used to train on and blame the
    // network's divergence at the first step).
    let err = run(&cfg, &resumed).unwrap_err().to_string();
    assert!(
        err.contains("step_30/leader/actor.bpk: non-finite parameters"),
        "{err}"
    );
    assert!(ckpt.join("leader/critic.bpk").exists(), "checkpoint kept");
    // Evaluating that checkpoint is an input error naming the file, not a table of NaN.
    let o = Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args([
            "eval",
            "--policy",
            ckpt.to_str().unwrap(),
            "--episodes",
            "2",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("leader/actor_target.bpk: non-finite parameters (the leader actor diverged"),
        "{err}"
    );
}

/// The steps of every record of every TensorBoard file in `dir`, per file.
fn event_steps(dir: &Path) -> Vec<(PathBuf, Vec<i64>)> {
    let mut out: Vec<(PathBuf, Vec<i64>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("events.out.tfevents.")
        })
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            let steps = shoal::runlog::tensorboard::records(&bytes)
                .iter()
                .map(|r| r.0)
                .collect();
            (p, steps)
        })
        .collect();
    out.sort();
    out
}

#[test]
fn resume_after_a_kill_cuts_the_logs_back_to_the_checkpoint() {
    let mut cfg = Short::default().config();
    let root = TempDir::new("train-cut");
    let d = run(&cfg, &opts(&root)).unwrap().run_dir;
    // As if killed after the row of step 120 but before its checkpoint: latest is step_100, and a
    // torn half-row follows.
    std::fs::write(d.join("checkpoints/latest"), "step_100").unwrap();
    let mut csv = std::fs::read_to_string(d.join("metrics.csv")).unwrap();
    csv.push_str("130,12");
    std::fs::write(d.join("metrics.csv"), csv).unwrap();
    let before = event_steps(&d);
    assert!(before[0].1.contains(&120));
    cfg.train.steps = 180;
    run(
        &cfg,
        &RunOptions {
            resume: Some(d.clone()),
            ..opts(&root)
        },
    )
    .unwrap();
    let csv = std::fs::read_to_string(d.join("metrics.csv")).unwrap();
    let steps: Vec<u64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(
        steps,
        vec![40, 80, 120, 160, 180],
        "each step once, in order:\n{csv}"
    );
    let after = event_steps(&d);
    assert_eq!(
        after.len(),
        2,
        "the resumed process writes its own event file"
    );
    let old = after.iter().find(|(p, _)| *p == before[0].0).unwrap();
    assert!(
        old.1.iter().all(|s| *s <= 100),
        "old file cut at the checkpoint: {:?}",
        old.1
    );
    assert!(old.1.len() < before[0].1.len());
}

#[test]
fn a_second_writer_of_a_run_is_refused_while_the_first_holds_it() {
    let mut cfg = Short {
        guide_envs: 0,
        steps: 20,
        log_every: 10,
        checkpoint_every: 20,
        eval_episodes: 2,
        ..Short::default()
    }
    .config();
    let root = TempDir::new("train-lock");
    let d = run(&cfg, &opts(&root)).unwrap().run_dir;
    let csv = std::fs::read_to_string(d.join("metrics.csv")).unwrap();
    let held = shoal::runlog::rundir::lock(&d).unwrap();
    cfg.train.steps = 40;
    let err = run(
        &cfg,
        &RunOptions {
            resume: Some(d.clone()),
            ..opts(&root)
        },
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("another trainer process"), "{err}");
    assert_eq!(
        std::fs::read_to_string(d.join("metrics.csv")).unwrap(),
        csv,
        "nothing touched"
    );
    drop(held);
    assert_eq!(
        run(
            &cfg,
            &RunOptions {
                resume: Some(d.clone()),
                ..opts(&root)
            }
        )
        .unwrap()
        .steps,
        40
    );
}

#[test]
fn ctrl_c_during_the_final_evaluation_stops_it_with_interrupted() {
    let root = TempDir::new("train-sigeval");
    let mut child = spawn_train(
        &root,
        "envs = 4\n[train]\nsteps = 2\nlearning_starts = 0\nlog_every = 1\neval_episodes = 100000\nreplay_size = 1000\n[train.td3]\nhidden = [16, 16]\nbatch_size = 16\n",
    );
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        use std::io::BufRead;
        for line in std::io::BufReader::new(stderr).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let mut seen = Vec::new();
    loop {
        let line = rx
            .recv_timeout(std::time::Duration::from_secs(120))
            .expect("the evaluation starts");
        seen.push(line.clone());
        if line.contains("evaluating the deterministic policy") {
            break;
        }
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    let t0 = std::time::Instant::now();
    assert!(
        Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status()
            .unwrap()
            .success()
    );
    let status = child.wait().unwrap();
    let rest: Vec<String> = rx.try_iter().collect();
    assert!(t0.elapsed().as_secs() < 60, "stopped promptly");
    assert_eq!(status.code(), Some(130), "{seen:?} {rest:?}");
    assert!(
        rest.iter()
            .any(|l| l.contains("interrupted: Ctrl-C during the evaluation")),
        "{rest:?}"
    );
}

#[test]
fn several_seeds_are_evaluated_on_the_same_episodes_and_aggregated_by_iqm() {
    let root = TempDir::new("train-seeds");
    let mut dirs = Vec::new();
    for seed in [0, 1] {
        let mut cfg = Short::tiny().config();
        cfg.seed = seed;
        dirs.push(run(&cfg, &opts(&root)).unwrap().run_dir);
    }
    let eval = |policies: &[&PathBuf]| {
        let mut args = vec![
            "eval".to_string(),
            "--episodes".into(),
            "24".into(),
            "--json".into(),
        ];
        for p in policies {
            args.push("--policy".into());
            args.push(p.display().to_string());
        }
        let o = Command::new(env!("CARGO_BIN_EXE_trainer"))
            .args(&args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    let both = eval(&[&dirs[0], &dirs[1]]);
    let seeds = both["policies"].as_array().unwrap();
    assert_eq!(seeds.len(), 2);
    // Each seed's numbers are those of evaluating it alone: the same episodes.
    for (k, d) in dirs.iter().enumerate() {
        let alone = eval(&[d]);
        for key in ["success_rate", "formation_dist_rmse_m", "mean_return"] {
            assert_eq!(seeds[k][key], alone[key], "seed {k}, {key}");
        }
        assert_eq!(seeds[k]["training_seed"], k as u64);
        assert_eq!(
            alone["training_seed"], k as u64,
            "a single report names its seed too"
        );
    }
    // Two seeds: the IQM trims nothing, so it is their mean; the interval spans their values.
    let r: Vec<f64> = (0..2)
        .map(|k| seeds[k]["mean_return"][0].as_f64().unwrap())
        .collect();
    let agg = &both["across_seeds"]["mean_return_leader"];
    assert!(
        (agg["iqm"].as_f64().unwrap() - (r[0] + r[1]) / 2.0).abs() < 1e-9,
        "{agg}"
    );
    let (lo, hi) = (
        agg["ci95"][0].as_f64().unwrap(),
        agg["ci95"][1].as_f64().unwrap(),
    );
    assert!(
        lo >= r[0].min(r[1]) - 1e-9 && hi <= r[0].max(r[1]) + 1e-9,
        "{agg}"
    );
    assert_eq!(agg["per_seed"].as_array().unwrap().len(), 2);
    // Saved single-seed reports of the same episodes merge into the same across-seeds report
    // (seeds evaluated apart: on other machines, or before their runs were deleted).
    let saved = |name: &str, policy: &PathBuf, extra: &[&str]| {
        let mut args = vec!["eval", "--episodes", "24", "--json"];
        args.extend_from_slice(extra);
        let p = policy.display().to_string();
        args.extend_from_slice(&["--policy", &p]);
        let o = Command::new(env!("CARGO_BIN_EXE_trainer"))
            .args(&args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let f = root.path().join(name);
        std::fs::write(&f, &o.stdout).unwrap();
        f.display().to_string()
    };
    let (f0, f1) = (
        saved("s0.json", &dirs[0], &[]),
        saved("s1.json", &dirs[1], &[]),
    );
    let merge = |files: &[&str], json: bool| {
        let mut args = vec!["eval"];
        for f in files {
            args.extend_from_slice(&["--merge", f]);
        }
        if json {
            args.push("--json");
        }
        Command::new(env!("CARGO_BIN_EXE_trainer"))
            .args(&args)
            .output()
            .unwrap()
    };
    let o = merge(&[&f0, &f1], true);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let merged: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(merged["across_seeds"], both["across_seeds"]);
    assert_eq!(merged["policies"], both["policies"]);
    for key in ["approach", "seed", "vehicles", "disturbances", "scenarios"] {
        assert_eq!(merged[key], both[key], "{key}");
    }
    assert_eq!(merged["merged_from"].as_array().unwrap().len(), 2);
    // An across-seeds report merges too, seed by seed; the table names each seed.
    let fb = root.path().join("both.json");
    std::fs::write(&fb, both.to_string()).unwrap();
    let table = merge(&[fb.to_str().unwrap(), &f0], false);
    assert_eq!(table.status.code(), Some(2), "training seed 0 twice");
    assert!(String::from_utf8_lossy(&table.stderr).contains("training_seed"));
    // Reports of other episodes, a baseline's, or a single seed are one error line, exit code 2.
    let other = saved("other.json", &dirs[1], &["--seed", "7"]);
    for (files, must) in [
        (
            vec![f0.as_str(), other.as_str()],
            vec!["other.json", "`seed`", "same episodes"],
        ),
        (vec![f0.as_str()], vec!["--merge", "at least two"]),
    ] {
        let o = merge(&files, true);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        for m in must {
            assert!(err.contains(m), "{m} in {err}");
        }
    }
    let base = root.path().join("baseline.json");
    let o = Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args(["eval", "--baseline", "--episodes", "4", "--json"])
        .output()
        .unwrap();
    std::fs::write(&base, &o.stdout).unwrap();
    let o = merge(&[&f0, base.to_str().unwrap()], true);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("`controller`"));
}

//! Model selection during training (`train.validate_episodes`): one validation row per checkpoint,
//! `checkpoints/best` naming the best-ranked step, the final evaluation of that checkpoint,
//! `trainer eval`/`export` of the run loading it, a resume that re-reads it; and the main job's
//! device-dependent recipe with `--envs` keeping the updates per transition.

mod common;

use common::{TempDir, first_run, stderr, trainer};
use shoal::train::validate::{self, Row};

const TINY: &str = "envs = 4\nobservation = \"extended\"\n[env]\nmax_steps = 40\n[train]\nsteps = 120\nlearning_starts = 64\nlog_every = 20\ncheckpoint_every = 30\nvalidate_episodes = 6\nvalidate_max_dist_rmse = 1000.0\neval_episodes = 4\n[train.td3]\nhidden = [16, 16]\nbatch_size = 32\n";

/// `trainer train --device cpu --config DIR/c.toml --out DIR/runs EXTRA…` on `config`; returns the
/// runs folder and the output, whatever the exit status.
fn train_output(
    dir: &std::path::Path,
    config: &str,
    extra: &[&str],
) -> (std::path::PathBuf, std::process::Output) {
    let cfg = dir.join("c.toml");
    std::fs::write(&cfg, config).unwrap();
    let runs = dir.join("runs");
    let mut args = vec![
        "train",
        "--device",
        "cpu",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        runs.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = trainer(&args);
    (runs, o)
}

/// [`train_output`] that must succeed; returns its run directory.
fn train(
    dir: &std::path::Path,
    config: &str,
    extra: &[&str],
) -> (std::path::PathBuf, std::process::Output) {
    let (runs, o) = train_output(dir, config, extra);
    assert!(o.status.success(), "{}", stderr(&o));
    (first_run(&runs), o)
}

fn best_step(run: &std::path::Path) -> u64 {
    let text = std::fs::read_to_string(run.join("checkpoints/best")).unwrap();
    text.trim().strip_prefix("step_").unwrap().parse().unwrap()
}

#[test]
fn every_checkpoint_is_validated_and_the_best_is_evaluated_and_loaded() {
    let dir = TempDir::new("val-best");
    let (run, o) = train(&dir, TINY, &[]);
    let rows = validate::read(&run.join("validation.csv")).unwrap();
    // Checkpoints at 30, 60, 90 and 120: one row each, wall time increasing.
    assert_eq!(
        rows.iter().map(|r| r.step).collect::<Vec<_>>(),
        vec![30, 60, 90, 120]
    );
    assert!(rows.windows(2).all(|w| w[1].wall_s >= w[0].wall_s));
    let best = validate::best_of(&rows, 1000.0).unwrap();
    assert_eq!(best_step(&run), best.step);
    // The `best` column marks each new best, the last marked being the pointer's.
    let text = std::fs::read_to_string(run.join("validation.csv")).unwrap();
    let marked: Vec<u64> = text
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(7) == Some("1"))
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(*marked.last().unwrap(), best.step);
    let out = String::from_utf8_lossy(&o.stdout);
    if best.step != 120 {
        assert!(
            out.contains(&format!("the checkpoint of step {}", best.step)),
            "{out}"
        );
    }
    // trainer eval of the run directory evaluates the same checkpoint as eval of step_<best>.
    let ck = run.join(format!("checkpoints/step_{}", best.step));
    let a = trainer(&[
        "eval",
        "--policy",
        run.to_str().unwrap(),
        "--episodes",
        "6",
        "--json",
    ]);
    let b = trainer(&[
        "eval",
        "--policy",
        ck.to_str().unwrap(),
        "--episodes",
        "6",
        "--json",
    ]);
    assert!(a.status.success() && b.status.success(), "{}", stderr(&a));
    let ja: serde_json::Value = serde_json::from_slice(&a.stdout).unwrap();
    let jb: serde_json::Value = serde_json::from_slice(&b.stdout).unwrap();
    assert_eq!(ja["success_rate"], jb["success_rate"]);
    assert_eq!(ja["mean_return"], jb["mean_return"]);
}

#[test]
fn the_validation_angle_breaks_the_ties_when_asked_with_no_clear_water_episodes() {
    let dir = TempDir::new("val-angle");
    // A margin of 1: every qualified checkpoint ties, so the lowest validation angle is best.
    let cfg = TINY.replace("max_steps = 40", "max_steps = 200").replace(
        "validate_episodes = 6\n",
        "validate_episodes = 6\nvalidate_tie_break = \"angle\"\nvalidate_success_margin = 1.0\n",
    );
    let (run, _) = train(&dir, &cfg, &["--seed", "11"]);
    let rows = validate::read(&run.join("validation.csv")).unwrap();
    assert_eq!(rows.len(), 4);
    assert!(
        rows.iter().all(|r| r.clear_angle.is_nan()),
        "no clear-water episodes: {rows:?}"
    );
    // TINY's distance line is 1 000 m: every row qualifies.
    let lowest = rows
        .iter()
        .filter(|r| r.dist_rmse <= 1000.0 && r.angle.is_finite())
        .min_by(|a, b| a.angle.total_cmp(&b.angle))
        .expect("episodes long enough to form up");
    assert_eq!(best_step(&run), lowest.step, "{rows:?}");
    let top = rows
        .iter()
        .max_by(|a, b| a.success.total_cmp(&b.success))
        .unwrap();
    assert!(lowest.angle <= top.angle, "{rows:?}");
    let bad = TINY.replace(
        "validate_episodes = 6\n",
        "validate_episodes = 6\nvalidate_tie_break = \"steepest\"\n",
    );
    let (_, o) = train_output(&dir, &bad, &[]);
    common::assert_input_error(&o, &["validate_tie_break"]);
}

#[test]
fn clear_water_validation_logs_the_angle_trainer_eval_measures_and_breaks_the_ties_by_it() {
    let dir = TempDir::new("val-clear");
    // A margin of 1: every qualified checkpoint ties, so the lowest clear-water angle is best.
    // Episodes long enough to form up (TINY's 40 decisions end before it).
    let cfg = TINY.replace("max_steps = 40", "max_steps = 200").replace(
        "validate_episodes = 6\n",
        "validate_episodes = 6\nvalidate_clear_episodes = 5\nvalidate_success_margin = 1.0\n",
    );
    let (run, _) = train(&dir, &cfg, &["--seed", "11"]);
    let rows = validate::read(&run.join("validation.csv")).unwrap();
    assert_eq!(rows.len(), 4);
    assert!(rows.iter().all(|r| r.clear_angle.is_finite()), "{rows:?}");
    let lowest = rows
        .iter()
        .filter(|r| r.dist_rmse <= 1000.0)
        .min_by(|a, b| a.clear_angle.total_cmp(&b.clear_angle))
        .unwrap();
    assert_eq!(best_step(&run), lowest.step);
    let rule = validate::Rule {
        max_dist_rmse: 1000.0,
        margin: Some(1.0),
        by: shoal::config::TieBreak::ClearAngle,
    };
    assert_eq!(validate::best_by(&rows, &rule).unwrap().step, lowest.step);
    // The same five episodes as `trainer eval` of the checkpoint on the validation seed with no
    // obstacle (and no current, delay or navigation error, eval's default).
    let r = &rows[1];
    let ck = run.join(format!("checkpoints/step_{}", r.step));
    let seed = validate::validation_seed(11).to_string();
    let o = trainer(&[
        "eval",
        "--policy",
        ck.to_str().unwrap(),
        "--episodes",
        "5",
        "--seed",
        &seed,
        "--set",
        "obstacles.count=0",
        "--set",
        "obstacles.count_min=0",
        "--set",
        "obstacles.on_path=0",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let a = j["formation_angle_rmse_deg"].as_f64().unwrap();
    assert!(
        (a - r.clear_angle).abs() < 1e-9,
        "eval {a} vs validation {}",
        r.clear_angle
    );
}

#[test]
fn a_resumed_run_cuts_the_validation_log_back_and_keeps_its_best() {
    let dir = TempDir::new("val-resume");
    let (run, _) = train(&dir, TINY, &[]);
    // Pretend the run was killed after step 60: later checkpoints and rows are gone.
    std::fs::write(run.join("checkpoints/latest"), "step_60").unwrap();
    for s in [90, 120] {
        std::fs::remove_dir_all(run.join(format!("checkpoints/step_{s}"))).unwrap();
    }
    let o = trainer(&[
        "train",
        "--device",
        "cpu",
        "--resume",
        run.to_str().unwrap(),
        "--steps",
        "150",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = validate::read(&run.join("validation.csv")).unwrap();
    assert_eq!(
        rows.iter().map(|r| r.step).collect::<Vec<_>>(),
        vec![30, 60, 90, 120, 150]
    );
    // Rows 90 and 120 are this invocation's, wall time continuing from step 60's.
    assert!(rows[2].wall_s >= rows[1].wall_s);
    assert_eq!(
        best_step(&run),
        validate::best_of(&rows, 1000.0).unwrap().step
    );
    assert!(
        run.join(format!("checkpoints/step_{}", best_step(&run)))
            .is_dir()
    );
}

#[test]
fn the_best_needs_the_followers_in_formation() {
    let far = Row {
        step: 1,
        wall_s: 1.0,
        success: 0.9,
        dist_rmse: 150.0,
        angle: f64::NAN,
        clear_angle: f64::NAN,
    };
    let near = Row {
        step: 2,
        wall_s: 2.0,
        success: 0.4,
        dist_rmse: 2.0,
        angle: f64::NAN,
        clear_angle: f64::NAN,
    };
    assert!(near.beats(&far, 3.0) && !far.beats(&near, 3.0));
    assert!(
        far.beats(&near, 200.0),
        "with a loose limit success decides"
    );
}

#[test]
fn plot_draws_validation_against_wall_time_for_runs_that_validated() {
    let dir = TempDir::new("val-plot");
    let (run, _) = train(&dir, TINY, &[]);
    let out = dir.join("figs");
    let o = trainer(&[
        "plot",
        "--run",
        run.to_str().unwrap(),
        "--run",
        run.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let svg = std::fs::read_to_string(out.join("validation.svg")).unwrap();
    assert!(
        svg.contains("Validation success") && svg.contains("95 %"),
        "{}",
        &svg[..200.min(svg.len())]
    );
    assert!(out.join("validation.png").exists());
}

#[test]
fn envs_away_from_the_recipe_scale_updates_per_step_unless_set() {
    let dir = TempDir::new("val-utd");
    let cfg = TINY.replace("steps = 120\n", "steps = 2\nupdates_per_step = 3\n");
    let (run, o) = train(&dir, &cfg, &["--envs", "8"]);
    assert!(
        stderr(&o).contains("6 updates per batched step instead of 3"),
        "{}",
        stderr(&o)
    );
    let toml = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(toml.contains("updates_per_step = 6"), "{toml}");
    let dir = TempDir::new("val-utd-set");
    let (run, o) = train(
        &dir,
        &cfg,
        &["--envs", "8", "--set", "train.updates_per_step=2"],
    );
    assert!(
        !stderr(&o).contains("updates per batched step instead"),
        "{}",
        stderr(&o)
    );
    assert!(
        std::fs::read_to_string(run.join("config.toml"))
            .unwrap()
            .contains("updates_per_step = 2")
    );
}

#[test]
fn the_main_job_on_the_cpu_trains_the_cpu_recipe_and_says_so_first() {
    let dir = TempDir::new("val-main");
    let runs = dir.join("runs");
    let o = trainer(&[
        "--device",
        "cpu",
        "--minutes",
        "0.01",
        "--set",
        "train.eval_episodes=8",
        "--out",
        runs.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.lines()
            .next()
            .unwrap()
            .starts_with("main job on the CPU"),
        "{out}"
    );
    let run = first_run(&runs);
    let cfg = shoal::config::Config::from_file(&run.join("config.toml")).unwrap();
    let mut want = shoal::config::Config::embedded_main_cpu();
    want.train.minutes = 0.01;
    want.train.steps = 1_000_000_000;
    want.train.eval_episodes = 8;
    assert_eq!(cfg, want);
    // A config file is what it says, on any device: no recipe line.
    let dir = TempDir::new("val-main-cfg");
    let (_, o) = train(&dir, TINY, &["--steps", "2"]);
    assert!(!String::from_utf8_lossy(&o.stdout).contains("main job"));
}

#[test]
fn bad_validation_keys_are_one_line_naming_the_key_before_any_run_directory() {
    let dir = TempDir::new("val-bad");
    for (set, key) in [
        ("train.validate_episodes=2000000", "train.validate_episodes"),
        (
            "train.validate_max_dist_rmse=-1.0",
            "train.validate_max_dist_rmse",
        ),
    ] {
        let (runs, o) = train_output(&dir, TINY, &["--set", set]);
        common::assert_input_error(&o, &[key]);
        assert!(!runs.exists(), "no run directory on an input error");
    }
}

/// A run evaluates, exports and loads the actor its `train.eval_actor` names: the target
/// (Polyak-averaged) one by default, read from `actor_target.bpk`.
#[test]
fn a_run_loads_its_target_actor_unless_told_the_online_one() {
    use shoal::learn::policy;
    let dir = TempDir::new("val-actor");
    let (run, _) = train(&dir, TINY, &[]);
    let dev = burn::tensor::Device::flex();
    let obs_of = |p: &policy::Policy| {
        let d = policy::role_dims(&p.meta.config)[0];
        let x: Vec<f32> = (0..8 * d)
            .map(|i| ((i * 37 % 17) as f32 / 8.5) - 1.0)
            .collect();
        burn::tensor::Tensor::<2>::from_data(burn::tensor::TensorData::new(x, [8, d]), &dev)
    };
    let act = |p: &policy::Policy| -> Vec<f32> {
        p.act(0, obs_of(p))
            .into_data()
            .as_slice::<f32>()
            .unwrap()
            .to_vec()
    };
    let target = policy::load(&run, &dev).unwrap();
    assert_eq!(
        target.meta.config.train.eval_actor,
        shoal::config::EvalActor::Target
    );
    // The same run told to use the online actor.
    let online_run = dir.join("online_run");
    std::fs::create_dir_all(online_run.join("checkpoints")).unwrap();
    let text = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(text.contains("eval_actor = \"target\""), "{text}");
    let text = text.replace("eval_actor = \"target\"", "eval_actor = \"online\"");
    std::fs::write(online_run.join("config.toml"), text).unwrap();
    let best = std::fs::read_to_string(run.join("checkpoints/best")).unwrap();
    let ck = run.join("checkpoints").join(best.trim());
    let copy = online_run.join("checkpoints").join(best.trim());
    for r in shoal::config::ROLES {
        std::fs::create_dir_all(copy.join(r)).unwrap();
        std::fs::copy(ck.join(r).join("actor.bpk"), copy.join(r).join("actor.bpk")).unwrap();
        std::fs::copy(
            ck.join(r).join("actor_target.bpk"),
            copy.join(r).join("actor_target.bpk"),
        )
        .unwrap();
    }
    std::fs::copy(ck.join("step"), copy.join("step")).unwrap();
    let online = policy::load(&copy, &dev).unwrap();
    assert_ne!(act(&target), act(&online), "the two actors act alike");
    // Swap the files: the online reading of the target file is the default reading.
    for r in shoal::config::ROLES {
        std::fs::copy(
            ck.join(r).join("actor_target.bpk"),
            copy.join(r).join("actor.bpk"),
        )
        .unwrap();
    }
    let swapped = policy::load(&copy, &dev).unwrap();
    assert_eq!(act(&target), act(&swapped));
}

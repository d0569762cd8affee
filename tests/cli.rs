//! The `trainer` binary as a user meets it: the README's main command runs on the embedded default,
//! `simulate` writes the documented CSV, and bad input — a config typo, an out-of-range value, a
//! malformed or missing action file — gives one error line naming the file and key, exit code 2,
//! and leaves files already written untouched.

use std::path::Path;

mod common;
use common::{TempDir, assert_input_error, stderr, trainer, write};

#[test]
fn rollout_runs_on_the_smoke_config() {
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/smoke.toml");
    let o = trainer(&["rollout", "--config", cfg, "--steps", "50", "--envs", "16"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("16 envs × 50 steps") && out.contains("formation-steps/s"),
        "{out}"
    );
}

#[test]
fn simulate_writes_the_documented_csv() {
    let dir = TempDir::new("cli-1");
    let actions = write(
        dir.path(),
        "a.csv",
        "t_end,x_prop,rudder_deg\n2.0,13,0\n3.0,8,-10\n",
    );
    let o = trainer(&["simulate", "--actions", &actions]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "t,x,y,psi,u,v,r");
    assert_eq!(lines.len(), 1 + 31, "t = 0 .. 3 s every 0.1 s");
    let last: Vec<f32> = lines[31].split(',').map(|f| f.parse().unwrap()).collect();
    assert!((last[0] - 3.0).abs() < 1e-4 && last[1] > 0.0 && last[4] > 0.0);
    // With a current and to a file.
    let out = dir.path().join("traj.csv");
    let o = trainer(&[
        "simulate",
        "--actions",
        &actions,
        "--current",
        "0.3,90",
        "--preset",
        "prestero",
        "--dt",
        "0.05",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(&out).unwrap().lines().count(),
        1 + 61
    );
}

#[test]
fn config_typo_names_file_and_key() {
    let dir = TempDir::new("cli-2");
    let cfg = write(dir.path(), "bad.toml", "[env]\nmax_step = 3\n");
    let o = trainer(&["rollout", "--config", &cfg, "--steps", "1"]);
    assert_input_error(&o, &["bad.toml", "env.max_step"]);
}

#[test]
fn out_of_range_config_value_names_the_range() {
    let dir = TempDir::new("cli-3");
    let cfg = write(dir.path(), "range.toml", "[obstacles]\ncount = 1000\n");
    let o = trainer(&["rollout", "--config", &cfg, "--steps", "1"]);
    assert_input_error(&o, &["range.toml", "obstacles.count", "[0, 64]"]);
    let o = trainer(&["rollout", "--approach", "7", "--steps", "1"]);
    assert_input_error(&o, &["approach", "[1, 2]"]);
}

#[test]
fn extended_parts_must_be_known_names_and_need_the_extended_observation() {
    let dir = TempDir::new("cli-parts");
    for (file, text, must) in [
        (
            "parts.toml",
            "extended_parts = [\"heading_difference\"]\n",
            &["parts.toml", "extended_parts", "extended"][..],
        ),
        (
            "typo.toml",
            "observation = \"extended\"\nextended_parts = [\"heading\"]\n",
            &["typo.toml", "extended_parts", "heading_difference"][..],
        ),
    ] {
        let cfg = write(dir.path(), file, text);
        let o = trainer(&["rollout", "--config", &cfg, "--steps", "1"]);
        assert_input_error(&o, must);
    }
    let cfg = write(
        dir.path(),
        "good.toml",
        "observation = \"extended\"\nextended_parts = [\"own_rates\", \"heading_difference\"]\n",
    );
    let o = trainer(&["rollout", "--config", &cfg, "--steps", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn set_overrides_are_validated_together_whatever_their_order() {
    // ou_sigma_max must be >= ou_sigma: raising both works in either order.
    for order in [
        ["train.ou_sigma=0.2", "train.ou_sigma_max=0.2"],
        ["train.ou_sigma_max=0.2", "train.ou_sigma=0.2"],
    ] {
        let o = trainer(&[
            "rollout", "--steps", "1", "--set", order[0], "--set", order[1],
        ]);
        assert!(o.status.success(), "{order:?}: {}", stderr(&o));
    }
    // A conflict that remains is one line naming the flags and the key.
    let o = trainer(&["rollout", "--steps", "1", "--set", "train.ou_sigma=0.2"]);
    assert_input_error(
        &o,
        &["--set train.ou_sigma=0.2", "train.ou_sigma_max", "[0.2"],
    );
    let o = trainer(&["rollout", "--steps", "1", "--set", "env.max_steps=0"]);
    assert_input_error(&o, &["--set env.max_steps=0", "env.max_steps"]);
}

#[test]
fn malformed_toml_and_missing_files_are_input_errors() {
    let dir = TempDir::new("cli-4");
    let cfg = write(dir.path(), "broken.toml", "[env\nmax_steps = 3\n");
    assert_input_error(&trainer(&["rollout", "--config", &cfg]), &["broken.toml"]);
    assert_input_error(
        &trainer(&["rollout", "--config", "/nonexistent/x.toml"]),
        &["/nonexistent/x.toml"],
    );
    assert_input_error(
        &trainer(&["simulate", "--actions", "/nonexistent/a.csv"]),
        &["/nonexistent/a.csv"],
    );
}

#[test]
fn bad_action_file_fails_without_touching_the_existing_output() {
    let dir = TempDir::new("cli-5");
    let out = write(dir.path(), "keep.csv", "precious\n");
    let actions = write(dir.path(), "bad.csv", "1.0,8,0\n2.0,20,0\n");
    let o = trainer(&["simulate", "--actions", &actions, "--out", &out]);
    assert_input_error(&o, &["bad.csv:2", "x_prop", "[3, 13]"]);
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "precious\n");
    let o = trainer(&["simulate", "--actions", &actions, "--current", "fast"]);
    assert_input_error(&o, &["--current"]);
}

#[test]
fn demonstrations_on_a_wgpu_device_are_an_input_error_before_any_run_directory() {
    let dir = TempDir::new("cli-guide");
    let cfg = write(
        dir.path(),
        "g.toml",
        "envs = 8\n[train]\nsteps = 10\nguide_envs = 4\n",
    );
    let out = dir.path().join("runs");
    let o = trainer(&[
        "train",
        "--config",
        &cfg,
        "--device",
        "software",
        "--out",
        out.to_str().unwrap(),
    ]);
    // Without an adapter the device error comes first; either way nothing is created.
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!out.exists(), "no run directory on an input error");
}

// ── hardening (issue 11): every bad input is one line naming the key, exit code 2 ──

#[test]
fn a_config_that_cannot_fit_in_memory_names_the_key_and_both_byte_counts() {
    let dir = TempDir::new("cli-mem");
    let cfg = write(
        dir.path(),
        "big.toml",
        "envs = 16\n[train]\nreplay_size = 100000000\nsteps = 1\n",
    );
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args(["train", "--device", "cpu", "--config", &cfg, "--out"])
        .arg(dir.path())
        .env(shoal::memory::LIMIT_VAR, "2000000000")
        .output()
        .unwrap();
    assert_input_error(
        &o,
        &[
            "key `train.replay_size`",
            "bytes",
            "2000000000 bytes (2.0 GB) are available",
        ],
    );
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "no run directory is made"
    );
    // The documented maxima are what validation enforces.
    let cfg = write(
        dir.path(),
        "max.toml",
        "[train]\nreplay_size = 1000000000\n",
    );
    assert_input_error(
        &trainer(&["rollout", "--config", &cfg, "--steps", "1"]),
        &["train.replay_size", "100000000"],
    );
    let cfg = write(
        dir.path(),
        "wide.toml",
        "[train.td3]\nhidden = [65536, 65536]\n",
    );
    assert_input_error(
        &trainer(&["rollout", "--config", &cfg, "--steps", "1"]),
        &["train.td3.hidden[0]", "[1, 4096]"],
    );
}

#[test]
fn over_long_arrays_and_tables_given_as_arrays_are_rejected_by_key() {
    let dir = TempDir::new("cli-shape");
    for (text, key, what) in [
        (
            "[train.td3]\nhidden = [64, 64, 64]\n",
            "train.td3.hidden",
            "invalid length 3",
        ),
        (
            "[formation]\nleader_start = [250, 250, 999]\n",
            "formation.leader_start",
            "invalid length 3",
        ),
        ("[train]\ntd3 = []\n", "train.td3", "expected a table"),
        (
            "vehicle = [\"prestero\", 0.2]\n",
            "vehicle",
            "expected a table",
        ),
        ("current = []\n", "current", "expected a table"),
        (
            "[[formation.followers]]\nstart = [1, 2, 3]\n",
            "formation.followers[0].start",
            "invalid length 3",
        ),
    ] {
        let cfg = write(dir.path(), "s.toml", text);
        assert_input_error(
            &trainer(&["rollout", "--config", &cfg, "--steps", "1"]),
            &["s.toml", &format!("key `{key}`"), what],
        );
    }
    let cfg = write(
        dir.path(),
        "b.toml",
        "envs = 4\n[train]\nreplay_size = 100\n[train.td3]\nbatch_size = 256\n",
    );
    assert_input_error(
        &trainer(&["rollout", "--config", &cfg, "--steps", "1"]),
        &[
            "train.td3.batch_size",
            "must not exceed train.replay_size = 100",
        ],
    );
    // Values print as written, not as f32 noise widened to f64.
    let cfg = write(
        dir.path(),
        "v.toml",
        "[vehicle]\ndt = 0.1\n[env]\ndecision_interval = 20.1\n",
    );
    let o = trainer(&["rollout", "--config", &cfg, "--steps", "1"]);
    assert_input_error(&o, &["env.decision_interval", "got 20.1)"]);
    assert!(!stderr(&o).contains("0000001"), "{}", stderr(&o));
}

fn scenario_error(dir: &Path, body: &str, must: &[&str]) {
    let f = write(dir, "sc.toml", &format!("[[scenario]]\n{body}"));
    let o = trainer(&["eval", "--baseline", "--scenarios", &f]);
    assert_input_error(&o, must);
}

#[test]
fn impossible_scenarios_are_one_line_naming_the_key_as_written() {
    let dir = TempDir::new("cli-scen");
    let d = dir.path();
    scenario_error(
        d,
        "name = \"a\"\ntarget = [250, 450]\nepisodes = 1000000000\n",
        &["`episodes`", "[1, 1000000]"],
    );
    scenario_error(
        d,
        "name = \"\"\ntarget = [250, 450]\n",
        &["`name`", "empty"],
    );
    scenario_error(
        d,
        "name = \"a\"\ntarget = [250, 450]\nobstacles = [[900, 900, 10]]\n",
        &["obstacles[0]", "wholly outside"],
    );
    scenario_error(
        d,
        "name = \"a\"\ntarget = [250, 450]\nleader = [250, 250, 90]\nfollowers = [[250, 250, 90], [280, 220, 90]]\n",
        &["followers[0]", "on top of"],
    );
    scenario_error(
        d,
        "name = \"a\"\ntarget = [250, 251]\nleader = [250, 250, 90]\n",
        &["`target`", "target radius"],
    );
    scenario_error(
        d,
        "name = \"a\"\ntarget = [250, 450]\ncurrent = { speed = -0.2, direction_deg = 0 }\n",
        &["key `current.speed`", "(got -0.2)"],
    );
    scenario_error(
        d,
        "name = \"a\"\ntarget = [250, 450]\ncurrent = { speed = 2.5, direction_deg = 0, speed_variation = 0.5 }\n",
        &["key `current.speed_variation`"],
    );
    scenario_error(
        d,
        "name = \"a\"\ntarget = [250, 450]\nleader = [250, 250, nan]\n",
        &["`leader`", "heading is not a finite number"],
    );
    scenario_error(
        d,
        "name = \"a\"\ntarget = [250, 450]\ncurrent = []\n",
        &["`scenario[0].current`", "expected a table"],
    );
    scenario_error(
        d,
        "name = \"a\"\ntarget = [250, 450, 3]\n",
        &["`scenario[0].target`", "invalid length 3"],
    );
    // A byte-order mark is not an error.
    let f = write(
        d,
        "bom.toml",
        "\u{feff}[[scenario]]\nname = \"a\"\ntarget = [250, 450]\n",
    );
    let o = trainer(&["eval", "--baseline", "--scenarios", &f, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn simulate_bounds_its_step_and_length_and_rejects_a_segment_shorter_than_a_step() {
    let dir = TempDir::new("cli-simb");
    let ok = write(
        dir.path(),
        "ok.csv",
        "\u{feff}t_end,x_prop,rudder_deg\n1,5,0\n",
    );
    let o = trainer(&["simulate", "--actions", &ok]);
    assert!(
        o.status.success(),
        "a BOM before the header: {}",
        stderr(&o)
    );
    assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 1 + 11);
    assert_input_error(
        &trainer(&["simulate", "--actions", &ok, "--dt", "1e-30"]),
        &["--dt", "[0.001, 1]"],
    );
    let huge = write(dir.path(), "huge.csv", "3e38,5,0\n");
    assert_input_error(
        &trainer(&["simulate", "--actions", &huge]),
        &["huge.csv:1", "t_end", "10000000 integration steps"],
    );
    let long = write(dir.path(), "long.csv", "1e7,5,0\n");
    assert_input_error(
        &trainer(&["simulate", "--actions", &long]),
        &["long.csv:1", "t_end"],
    );
    let short = write(dir.path(), "short.csv", "0.04,5,0\n10,5,0\n");
    assert_input_error(
        &trainer(&["simulate", "--actions", &short]),
        &["short.csv:1", "shorter than one integration step"],
    );
}

#[test]
fn thread_counts_run_names_and_usage_errors_are_one_line() {
    assert_input_error(
        &trainer(&[
            "rollout",
            "--threads",
            "100000",
            "--steps",
            "1",
            "--envs",
            "4",
        ]),
        &["--threads", "[0, 256]"],
    );
    assert_input_error(
        &trainer(&[
            "export",
            "--run",
            "/nonexistent/run",
            "--out",
            "/nonexistent/out",
        ]),
        &["--run /nonexistent/run"],
    );
    let o = trainer(&["export", "--run", "/nonexistent/run", "--out", "/x"]);
    assert!(!stderr(&o).contains("--policy"), "{}", stderr(&o));
    for args in [
        &["--bogus"][..],
        &["eval", "--episodes", "many"],
        &["simulate"],
        &["rollout", "--steps"],
    ] {
        let o = trainer(args);
        assert_input_error(&o, &["trainer --help"]);
    }
    assert!(trainer(&["--help"]).status.success());
}

#[test]
fn set_overrides_any_key_validated_like_a_config_file_and_is_recorded() {
    let dir = TempDir::new("cli-set");
    let out = dir.join("resolved.toml");
    let o = trainer(&[
        "rollout",
        "--envs",
        "4",
        "--steps",
        "2",
        "--set",
        "env.max_steps=7",
        "--set",
        "observation=extended",
        "--set",
        "train.td3.hidden=[16, 8]",
        "--write-config",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let cfg = shoal::config::Config::from_file(&out).unwrap();
    assert_eq!(cfg.env.max_steps, 7);
    assert_eq!(cfg.observation, shoal::config::ObservationKind::Extended);
    assert_eq!(cfg.train.td3.hidden, [16, 8]);
    for (set, must) in [
        ("env.max_step=7", "unknown key `env.max_step`"),
        ("env.max_steps=0", "[1, 10000000]"),
        ("env.max_steps=many", "env.max_steps"),
        ("train.td3.hidden=[1, 2, 3]", "invalid length 3"),
        (
            "reward.formation_share=-0.5",
            "`reward.formation_share`: must be in [0, 10]",
        ),
        (
            "reward.failure_share=1.5",
            "`reward.failure_share`: must be in [0, 1]",
        ),
        (
            "reward.clear_water_gain=11",
            "`reward.clear_water_gain`: must be in [0, 10]",
        ),
        (
            "train.validate_clear_episodes=2000000",
            "`train.validate_clear_episodes`: must be in [0, 1000000]",
        ),
        (
            "train.validate_success_margin=1.5",
            "`train.validate_success_margin`: must be in [0, 1]",
        ),
        (
            "reward.angle_bonus=-0.1",
            "`reward.angle_bonus`: must be in [0, 10]",
        ),
        (
            "reward.angle_bonus_width_deg=0",
            "`reward.angle_bonus_width_deg`: must be in [0.1, 90]",
        ),
        (
            "reward.d_safe_leader=-1",
            "`reward.d_safe_leader`: must be in [0, 100]",
        ),
        (
            "env.geofence_range=0.5",
            "`env.geofence_range`: must be in [1, 500]",
        ),
        (
            "env.neighbour_range=0",
            "`env.neighbour_range`: must be in [1, 500]",
        ),
        (
            "reward.d_safe_auv=-1",
            "`reward.d_safe_auv`: must be in [0, 100]",
        ),
        ("reward.d_safe_auv=near", "reward.d_safe_auv"),
        ("max_steps", "key.path=value"),
    ] {
        let o = trainer(&["rollout", "--steps", "1", "--set", set]);
        assert_input_error(&o, &[&format!("--set {set}"), must]);
    }
}

#[test]
fn a_memory_limit_that_is_not_a_number_is_one_error_line() {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args(["rollout", "--envs", "4", "--steps", "1"])
        .env(shoal::memory::LIMIT_VAR, "lots")
        .output()
        .unwrap();
    assert_input_error(&o, &[shoal::memory::LIMIT_VAR, "`lots`"]);
}

#[test]
fn several_policies_must_share_a_task_and_animate_needs_a_writable_folder() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let (a1, a2) = (
        root.join("policies/approach1"),
        root.join("policies/approach2"),
    );
    let (a1, a2) = (a1.to_str().unwrap(), a2.to_str().unwrap());
    assert_input_error(
        &trainer(&["eval", "--policy", a1, "--policy", a2, "--episodes", "2"]),
        &["--policy", "trained on another task"],
    );
    let dir = TempDir::new("cli-multi");
    assert_input_error(
        &trainer(&[
            "eval",
            "--policy",
            a1,
            "--policy",
            a1,
            "--episodes",
            "2",
            "--plots",
            dir.to_str().unwrap(),
        ]),
        &["--plots", "single --policy"],
    );
    let file = write(dir.path(), "a_file", "not a folder");
    assert_input_error(
        &trainer(&[
            "eval",
            "--baseline",
            "--scenario",
            "free_q1",
            "--animate",
            &file,
        ]),
        &["a_file"],
    );
}

/// Runs `scripts/formation_diagnosis.py` with the binary under test; `None` (said on stderr)
/// where the machine has no `python3`.
fn formation_diagnosis(policy: &str) -> Option<std::process::Output> {
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scripts/formation_diagnosis.py"
    );
    let mut cmd = std::process::Command::new("python3");
    cmd.arg(script)
        .args(["--trainer", env!("CARGO_BIN_EXE_trainer"), policy]);
    output_unless_missing(cmd, script)
}

/// `cmd`'s output; `None` (said on stderr) where its program is not installed here.
fn output_unless_missing(
    mut cmd: std::process::Command,
    what: &str,
) -> Option<std::process::Output> {
    match cmd.output() {
        Ok(o) => Some(o),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            eprintln!(
                "SKIPPED: no {:?} on this machine for {what}",
                cmd.get_program()
            );
            None
        }
        Err(e) => panic!("run {:?}: {e}", cmd.get_program()),
    }
}

#[test]
fn formation_diagnosis_pools_the_same_angle_error_as_eval_and_names_a_bad_policy() {
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/policies/approach1");
    let Some(o) = formation_diagnosis(shipped) else {
        return;
    };
    assert!(o.status.success(), "{}", stderr(&o));
    let d: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let p = &d["policies"][0];
    let eval = trainer(&[
        "eval",
        "--policy",
        shipped,
        "--scenario",
        "obstacle_free",
        "--json",
    ]);
    assert!(eval.status.success(), "{}", stderr(&eval));
    let e: serde_json::Value = serde_json::from_slice(&eval.stdout).unwrap();
    let want = e["formation_angle_rmse_deg"].as_f64().unwrap();
    let got = p["follower_angle_rms_deg"].as_f64().unwrap();
    assert!(
        (got - want).abs() < 1e-3,
        "script {got} against eval {want}"
    );
    for k in ["leader_weave_deg", "follower_bias_deg"] {
        let x = p[k].as_f64().unwrap();
        assert!(x.is_finite() && x >= 0.0, "{k} = {x}");
    }
    let o = formation_diagnosis("/nonexistent/policy").unwrap();
    assert_input_error(&o, &["formation_diagnosis", "/nonexistent/policy"]);
}

/// Runs a copy of `scripts/NAME` from `root/scripts/` (so that it works in `root`, not in this
/// checkout) with `env` set; `None` (said on stderr) where the machine has no `bash`.
fn script_in(
    root: &Path,
    name: &str,
    args: &[&str],
    env: &[(&str, &str)],
) -> Option<std::process::Output> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scripts")
        .join(name);
    std::fs::create_dir_all(root.join("scripts")).unwrap();
    let copy = root.join("scripts").join(name);
    std::fs::copy(&src, &copy).unwrap();
    let mut cmd = std::process::Command::new("bash");
    cmd.arg(&copy).args(args);
    for (k, v) in env {
        cmd.env(k, v);
    }
    output_unless_missing(cmd, name)
}

#[test]
fn evidence_scripts_reject_a_bad_trainer_or_run_before_writing_anything() {
    let dir = TempDir::new("cli-scripts");
    let root = dir.path();
    // Evidence already there must survive a failed call.
    let kept = root.join("docs/results/x/keep.txt");
    std::fs::create_dir_all(kept.parent().unwrap()).unwrap();
    std::fs::write(&kept, "old").unwrap();
    let not_a_run = root.join("not_a_run");
    std::fs::create_dir_all(&not_a_run).unwrap();
    let folder = root.to_str().unwrap();
    let bin = env!("CARGO_BIN_EXE_trainer");
    let nr = not_a_run.to_str().unwrap();
    let empty = root.join("empty_run");
    std::fs::create_dir_all(empty.join("checkpoints")).unwrap();
    let empty_run = empty.to_str().unwrap();
    let cases: Vec<(&str, Vec<&str>, Vec<(&str, &str)>, Vec<&str>)> = vec![
        // A folder is not a trainer, though `test -x` alone would take it.
        (
            "results.sh",
            vec!["5"],
            vec![("SHOAL_TRAINER", folder)],
            vec!["SHOAL_TRAINER", folder],
        ),
        (
            "results.sh",
            vec!["5"],
            vec![("SHOAL_TRAINER", "/nonexistent/trainer")],
            vec!["/nonexistent/trainer"],
        ),
        (
            "main_job_results.sh",
            vec!["--runs", "x"],
            vec![("SHOAL_TRAINER", bin)],
            vec!["--runs", "NAME"],
        ),
        (
            "main_job_results.sh",
            vec!["--runs", "a/b", nr],
            vec![("SHOAL_TRAINER", bin)],
            vec!["`a/b`"],
        ),
        (
            "main_job_results.sh",
            vec!["--runs", "x", nr],
            vec![("SHOAL_TRAINER", folder)],
            vec!["trainer", folder],
        ),
        (
            "main_job_results.sh",
            vec!["--runs", "x", nr],
            vec![("SHOAL_TRAINER", bin)],
            vec!["not_a_run/config.toml"],
        ),
        (
            "main_job_results.sh",
            vec!["no_store"],
            vec![("SHOAL_TRAINER", bin)],
            vec!["no_store/trials"],
        ),
        (
            "select_checkpoint.sh",
            vec![],
            vec![],
            vec!["usage", "RUN_DIR"],
        ),
        (
            "select_checkpoint.sh",
            vec![nr],
            vec![("SHOAL_TRAINER", bin)],
            vec!["not_a_run/checkpoints"],
        ),
        (
            "select_checkpoint.sh",
            vec![empty_run, "x"],
            vec![("SHOAL_TRAINER", bin)],
            vec!["FROM_STEP", "`x`"],
        ),
        (
            "select_checkpoint.sh",
            vec![empty_run, "0", "0"],
            vec![("SHOAL_TRAINER", bin)],
            vec!["EPISODES", "`0`"],
        ),
        (
            "select_checkpoint.sh",
            vec![empty_run],
            vec![("SHOAL_TRAINER", bin)],
            vec!["no step_* checkpoints"],
        ),
        (
            "select_checkpoint.sh",
            vec![empty_run],
            vec![("SHOAL_TRAINER", folder)],
            vec!["SHOAL_TRAINER", folder],
        ),
    ];
    for (name, args, env, must) in cases {
        let Some(o) = script_in(root, name, &args, &env) else {
            return;
        };
        assert_input_error(&o, &must);
        assert_eq!(
            std::fs::read_to_string(&kept).unwrap(),
            "old",
            "{name} {args:?}"
        );
        let entries: Vec<_> = std::fs::read_dir(root.join("docs/results"))
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(entries, ["x"], "{name} {args:?} wrote into docs/results");
        assert!(
            !root.join("docs/figures").exists(),
            "{name} {args:?} made docs/figures"
        );
        assert!(
            std::fs::read_dir(root.join("docs/results/x"))
                .unwrap()
                .count()
                == 1,
            "{name} {args:?} wrote into docs/results/x"
        );
    }
}

/// Runs `scripts/goals.py` with `args`; `None` (said on stderr) where the machine has no `python3`.
fn goals(args: &[&str]) -> Option<std::process::Output> {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/goals.py");
    let mut cmd = std::process::Command::new("python3");
    cmd.arg(script).args(args);
    output_unless_missing(cmd, script)
}

/// An `eval_across_seeds_<cond>.json` holding `per_seed` lists only, as `trainer eval` writes them.
fn across_seeds(dir: &std::path::Path, cond: &str, metrics: &[(&str, &[f64])]) {
    let across: serde_json::Map<String, serde_json::Value> = metrics
        .iter()
        .map(|(k, v)| (k.to_string(), serde_json::json!({ "per_seed": v })))
        .collect();
    let doc = serde_json::json!({ "across_seeds": across });
    std::fs::write(
        dir.join(format!("eval_across_seeds_{cond}.json")),
        doc.to_string(),
    )
    .unwrap();
}

#[test]
fn the_goals_table_judges_the_median_seed_against_each_line() {
    let d = common::TempDir::new("goals");
    // Success: median 0.975 ≥ 0.97 although one seed is below; collisions: median 0.012 > 0.01.
    across_seeds(
        &d,
        "nominal",
        &[
            ("success_rate", &[0.96, 0.975, 0.99]),
            ("collision_rate", &[0.005, 0.012, 0.03]),
            ("formation_dist_rmse_m", &[0.9, 1.1, 0.8]),
            ("formation_angle_rmse_deg", &[4.0, 6.0, 4.9]),
            ("mean_rudder_rate_deg_s", &[3.0, 3.0, 5.0]),
        ],
    );
    let Some(o) = goals(&["--a1", d.to_str().unwrap()]) else {
        return;
    };
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8(o.stdout).unwrap();
    let verdict = |goal: &str| {
        let line = out
            .lines()
            .find(|l| l.starts_with(&format!("| {goal} |")))
            .unwrap_or_else(|| panic!("no row {goal}: {out}"));
        line.split('|').nth(4).unwrap().trim().to_string()
    };
    assert_eq!(verdict("success"), "**97.5 %** MET");
    assert_eq!(verdict("collisions"), "**1.2 %** NOT MET");
    assert_eq!(verdict("formation distance RMS"), "**0.90 m** MET");
    assert_eq!(verdict("formation angle RMS"), "**4.90 °** MET");
    assert_eq!(verdict("mean rudder rate"), "**3.00 °/s** MET");
    // Conditions with no file are said to be unmeasured, not passed.
    assert_eq!(verdict("success with current"), "not measured");
    assert_eq!(verdict("time to 95 % validation success"), "not measured");
}

#[test]
fn the_goals_table_names_a_missing_folder_or_key_in_one_line() {
    let Some(o) = goals(&["--a1", "/nonexistent/results"]) else {
        return;
    };
    assert_input_error(&o, &["goals.py", "--a1", "/nonexistent/results"]);
    let d = common::TempDir::new("goals-key");
    across_seeds(&d, "nominal", &[("success_rate", &[0.97, 0.98, 0.99])]);
    let o = goals(&["--a1", d.to_str().unwrap()]).unwrap();
    assert_input_error(&o, &["eval_across_seeds_nominal.json", "collision_rate"]);
    // Nothing of the table is printed before the error, and a value that is not a number is named.
    assert!(
        o.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    std::fs::write(
        d.join("eval_across_seeds_nominal.json"),
        r#"{"across_seeds": {"success_rate": {"per_seed": ["0.97"]}}}"#,
    )
    .unwrap();
    let o = goals(&["--a1", d.to_str().unwrap()]).unwrap();
    assert_input_error(
        &o,
        &["eval_across_seeds_nominal.json", "success_rate", "numbers"],
    );
    let o = goals(&["--a3", "x"]).unwrap();
    assert_input_error(&o, &["goals.py", "--a3"]);
}

/// Runs `scripts/validation_matched.py` with `args` and `LABELS=a,b`; `None` (said on stderr)
/// where the machine has no `python3`.
fn validation_matched(args: &[&str]) -> Option<std::process::Output> {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/validation_matched.py");
    let mut cmd = std::process::Command::new("python3");
    cmd.arg(script).args(args).env("LABELS", "a,b");
    output_unless_missing(cmd, script)
}

/// `dir/seed_1/validation.csv` with `rows` of (step, success, best) and fixed other columns.
fn validation_csv(dir: &std::path::Path, rows: &[(u64, f64, u8)]) {
    let d = dir.join("seed_1");
    std::fs::create_dir_all(&d).unwrap();
    let mut text = String::from(
        "step,wall_s,formation_steps,success_rate,collision_rate,formation_dist_rmse_m,formation_angle_rmse_deg,best\n",
    );
    for (step, success, best) in rows {
        text += &format!("{step},1.0,32,{success},0.01,1.0,10.0,{best}\n");
    }
    std::fs::write(d.join("validation.csv"), text).unwrap();
}

#[test]
fn validation_matched_averages_only_the_steps_both_runs_validated() {
    let d = common::TempDir::new("vmatched");
    let (a, b) = (d.join("a"), d.join("b"));
    // Window 10 000-27 500: a has 10 000 and 12 500, b only 12 500 (and 15 000 outside a's).
    validation_csv(&a, &[(10000, 0.5, 1), (12500, 0.7, 1)]);
    validation_csv(&b, &[(12500, 0.9, 1), (15000, 0.1, 0)]);
    let Some(o) = validation_matched(&[a.to_str().unwrap(), b.to_str().unwrap(), "1"]) else {
        return;
    };
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8(o.stdout).unwrap();
    assert!(
        out.contains("seed 1: 1 matched validations, last step 12500"),
        "{out}"
    );
    assert!(
        out.contains("( 1)  a: 70.00 / 1.00 / 1.00 / 10.00   b: 90.00 / 1.00 / 1.00 / 10.00"),
        "{out}"
    );
    assert!(
        out.contains("kept checkpoint b: step 12500 90.0 % success"),
        "{out}"
    );
}

#[test]
fn validation_matched_names_a_missing_file_or_bad_value_in_one_line() {
    let d = common::TempDir::new("vmatched-bad");
    let (a, b) = (d.join("a"), d.join("b"));
    validation_csv(&a, &[(10000, 0.5, 1)]);
    let Some(o) = validation_matched(&[a.to_str().unwrap(), b.to_str().unwrap(), "1"]) else {
        return;
    };
    assert_input_error(&o, &["validation_matched.py", "b/seed_1/validation.csv"]);
    assert!(o.stdout.is_empty(), "nothing printed before the error");
    std::fs::create_dir_all(b.join("seed_1")).unwrap();
    std::fs::write(
        b.join("seed_1/validation.csv"),
        "step,success_rate,collision_rate,formation_dist_rmse_m,formation_angle_rmse_deg,best\n2500,high,0,1,1,1\n",
    )
    .unwrap();
    let o = validation_matched(&[a.to_str().unwrap(), b.to_str().unwrap(), "1"]).unwrap();
    assert_input_error(&o, &["b/seed_1/validation.csv", "line 2", "success_rate"]);
    let o = validation_matched(&[a.to_str().unwrap()]).unwrap();
    assert_input_error(&o, &["validation_matched.py", "usage"]);
}

/// Runs `scripts/near_best_spread.py` with `args` and a stand-in trainer at `trainer` (`None`,
/// said on stderr, without python3).
fn near_best_spread(args: &[&str], trainer: &std::path::Path) -> Option<std::process::Output> {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/near_best_spread.py");
    let mut cmd = std::process::Command::new("python3");
    cmd.arg(script).args(args).env("SHOAL_TRAINER", trainer);
    output_unless_missing(cmd, script)
}

/// A run directory with `rows` of (step, success) in `validation.csv` (validation angle 20 −
/// step / 1000) and a checkpoint folder for each, and a stand-in trainer whose `eval --json`
/// reports the checkpoint's step / 1000 as its angle and step / 100 000 as its distance, and
/// appends its arguments to `calls.log` beside it.
#[cfg(unix)]
fn near_best_fixture(
    d: &std::path::Path,
    rows: &[(u64, f64)],
) -> (std::path::PathBuf, std::path::PathBuf) {
    use std::os::unix::fs::PermissionsExt;
    let run = d.join("run");
    let mut text = String::from(
        "step,wall_s,formation_steps,success_rate,collision_rate,formation_dist_rmse_m,formation_angle_rmse_deg,best\n",
    );
    for (step, success) in rows {
        // A distance RMS over 3 m disqualifies (the step 12 500 row of the first test).
        let dist = if *step == 12500 { 4.0 } else { 1.0 };
        let angle = 20.0 - *step as f64 / 1000.0;
        text += &format!("{step},1.0,32,{success},0.01,{dist},{angle},0\n");
        std::fs::create_dir_all(run.join(format!("checkpoints/step_{step}"))).unwrap();
    }
    std::fs::write(run.join("validation.csv"), text).unwrap();
    std::fs::write(run.join("config.toml"), "seed = 7\n").unwrap();
    let trainer = d.join("trainer");
    std::fs::write(
        &trainer,
        "#!/bin/sh\necho \"$*\" >> \"$(dirname \"$0\")/calls.log\"\n\
         while [ \"$1\" != --policy ]; do shift; done\ns=${2##*step_}\n\
         echo \"{\\\"formation_angle_rmse_deg\\\": $(( s / 1000 )), \\\"formation_dist_rmse_m\\\": $(( s / 100000 ))}\"\n",
    )
    .unwrap();
    std::fs::set_permissions(&trainer, std::fs::Permissions::from_mode(0o755)).unwrap();
    (run, trainer)
}

#[cfg(unix)]
#[test]
fn near_best_spread_evaluates_only_the_checkpoints_within_the_margin_of_the_best() {
    let d = common::TempDir::new("nbspread");
    // Best 0.99 at 10 000 (12 500's 1.0 is over the distance line); within 1 point: 7 500
    // (0.985) and 10 000, not 5 000 (0.97); with --max-step 7500 the best is 0.985 and 5 000
    // falls out too.
    let (run, trainer) = near_best_fixture(
        &d,
        &[(5000, 0.97), (7500, 0.985), (10000, 0.99), (12500, 1.0)],
    );
    let Some(o) = near_best_spread(&[run.to_str().unwrap()], &trainer) else {
        return;
    };
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8(o.stdout).unwrap();
    assert!(!out.contains("step 5000"), "{out}");
    assert!(
        out.contains("seed 7 step 7500 success 98.50 % angle 7.000 deg"),
        "{out}"
    );
    assert!(
        out.contains("seed 7 step 10000 success 99.00 % angle 10.000 deg"),
        "{out}"
    );
    assert!(
        out.contains("seed 7: 2 checkpoints within 1 points of the best; obstacle_free angle median 8.50 deg [7.00, 10.00]"),
        "{out}"
    );
    let o = near_best_spread(&["--max-step", "7500", run.to_str().unwrap()], &trainer).unwrap();
    let out = String::from_utf8(o.stdout).unwrap();
    assert!(
        out.contains("seed 7: 1 checkpoints within 1 points"),
        "{out}"
    );
    assert!(
        !out.contains("step 5000") && !out.contains("step 10000"),
        "{out}"
    );
}

#[cfg(unix)]
#[test]
fn near_best_spread_flies_random_episodes_and_names_the_lowest_validation_angle() {
    let d = common::TempDir::new("nbspread-random");
    let (run, trainer) = near_best_fixture(
        &d,
        &[(5000, 0.97), (7500, 0.985), (10000, 0.99), (12500, 1.0)],
    );
    let Some(o) = near_best_spread(&["--random", "200", run.to_str().unwrap()], &trainer) else {
        return;
    };
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8(o.stdout).unwrap();
    let calls = std::fs::read_to_string(d.join("calls.log")).unwrap();
    assert!(
        calls.contains("--episodes 200") && !calls.contains("--scenario"),
        "{calls}"
    );
    assert!(
        out.contains("random (200 episodes) angle median 8.50 deg [7.00, 10.00]"),
        "{out}"
    );
    // Validation angles 12.5 (step 7 500) and 10.0 (step 10 000): the rule picks 10 000.
    assert!(
        out.contains("seed 7: lowest validation angle 10.00 deg at step 10000: random (200 episodes) angle 10.00 deg"),
        "{out}"
    );
    let o = near_best_spread(
        &[
            "--random",
            "200",
            "--scenario",
            "fig10",
            run.to_str().unwrap(),
        ],
        &trainer,
    )
    .unwrap();
    assert_input_error(&o, &["--random and --scenario"]);
    let o = near_best_spread(&["--random", "0", run.to_str().unwrap()], &trainer).unwrap();
    assert_input_error(&o, &["--random", "above 0"]);
}

#[cfg(unix)]
#[test]
fn near_best_spread_names_a_missing_checkpoint_or_bad_argument_in_one_line() {
    let d = common::TempDir::new("nbspread-bad");
    let (run, trainer) = near_best_fixture(&d, &[(5000, 0.97), (7500, 0.99)]);
    std::fs::remove_dir(run.join("checkpoints/step_7500")).unwrap();
    let Some(o) = near_best_spread(&[run.to_str().unwrap()], &trainer) else {
        return;
    };
    assert_input_error(&o, &["checkpoints/step_7500", "missing"]);
    assert!(o.stdout.is_empty(), "nothing printed before the error");
    let o = near_best_spread(&["--within", "5", run.to_str().unwrap()], &trainer).unwrap();
    assert_input_error(&o, &["--within", "[0, 1]"]);
    let o = near_best_spread(&["--max-step", "many", run.to_str().unwrap()], &trainer).unwrap();
    assert_input_error(&o, &["--max-step", "many"]);
    let o = near_best_spread(&[d.join("nothing").to_str().unwrap()], &trainer).unwrap();
    assert_input_error(&o, &["nothing/validation.csv"]);
    let o = near_best_spread(&[], &trainer).unwrap();
    assert_input_error(&o, &["usage"]);
}

#[test]
fn validation_matched_keeps_the_checkpoint_best_checkpoint_txt_names() {
    let d = common::TempDir::new("vmatched-kept");
    let (a, b) = (d.join("a"), d.join("b"));
    validation_csv(&a, &[(10000, 0.5, 1), (12500, 0.7, 1)]);
    validation_csv(&b, &[(10000, 0.8, 1), (12500, 0.9, 1)]);
    // The tie rule returned b's pointer to its first row after marking the second.
    std::fs::write(b.join("seed_1/best_checkpoint.txt"), "step_10000\n").unwrap();
    let Some(o) = validation_matched(&[a.to_str().unwrap(), b.to_str().unwrap(), "1"]) else {
        return;
    };
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8(o.stdout).unwrap();
    assert!(
        out.contains("kept checkpoint a: step 12500 70.0 %"),
        "{out}"
    );
    assert!(
        out.contains("kept checkpoint b: step 10000 80.0 %"),
        "{out}"
    );
    std::fs::write(b.join("seed_1/best_checkpoint.txt"), "step_7500\n").unwrap();
    let o = validation_matched(&[a.to_str().unwrap(), b.to_str().unwrap(), "1"]).unwrap();
    assert_input_error(&o, &["b/seed_1/best_checkpoint.txt", "step_7500"]);
    assert!(o.stdout.is_empty(), "nothing printed before the error");
}

/// `scripts/validation_stats.py`'s `rule_of` + `pick_best` (what `matched_budget.py` picks
/// offline) choose the checkpoint `train::validate::best_by` chooses under the rule of the same
/// run's config.toml, for each tie-break: success alone, the clear-water angle, the validation
/// angle.
#[test]
fn the_offline_pick_mirrors_the_trainings_rule_for_each_tie_break() {
    use shoal::config::{Config, TieBreak};
    use shoal::train::validate::{Row, Rule, best_by};
    let d = common::TempDir::new("offline_pick");
    // Steps 2 500-12 500: success, distance, validation angle, clear-water angle. 12 500 has the
    // best success but a distance over the 3 m line.
    let table = [
        (2500u64, 0.95, 1.0, 9.0, 1.0),
        (5000, 0.99, 1.0, 8.0, 5.0),
        (7500, 0.985, 1.0, 2.0, 3.0),
        (10000, 0.981, 1.0, 7.0, 0.5),
        (12500, 1.0, 4.0, 1.0, 0.1),
    ];
    let mut csv = String::from(
        "step,wall_s,formation_steps,success_rate,collision_rate,formation_dist_rmse_m,formation_angle_rmse_deg,best,clear_angle_rmse_deg\n",
    );
    let rows: Vec<Row> = table
        .iter()
        .map(|&(step, success, dist_rmse, angle, clear_angle)| {
            csv += &format!("{step},1.0,32,{success},0.0,{dist_rmse},{angle},0,{clear_angle}\n");
            Row {
                step,
                wall_s: 1.0,
                success,
                dist_rmse,
                angle,
                clear_angle,
            }
        })
        .collect();
    let mut seen = Vec::new();
    for (name, clear, by) in [
        ("alone", 0, TieBreak::ClearAngle),
        ("clear", 64, TieBreak::ClearAngle),
        ("angle", 0, TieBreak::Angle),
    ] {
        let mut cfg = Config::default();
        cfg.train.validate_clear_episodes = clear;
        cfg.train.validate_tie_break = by;
        let run = d.join(name);
        std::fs::create_dir_all(&run).unwrap();
        std::fs::write(run.join("validation.csv"), &csv).unwrap();
        std::fs::write(run.join("config.toml"), cfg.to_toml()).unwrap();
        let want = best_by(&rows, &Rule::of(&cfg)).unwrap().step;
        let code = format!(
            "import sys; sys.path.insert(0, {scripts:?}); import validation_stats as v; \
             print(int(v.pick_best(v.rows({run:?}), **v.rule_of({run:?}))['step']))",
            scripts = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts"),
            run = run.to_str().unwrap(),
        );
        let mut cmd = std::process::Command::new("python3");
        cmd.args(["-c", &code]);
        let Some(o) = output_unless_missing(cmd, "validation_stats.py") else {
            return;
        };
        assert!(o.status.success(), "{}", stderr(&o));
        let got: u64 = String::from_utf8(o.stdout).unwrap().trim().parse().unwrap();
        assert_eq!(got, want, "{name}");
        seen.push(got);
    }
    assert_eq!(seen, [5000, 10000, 7500], "three rules, three picks");
}

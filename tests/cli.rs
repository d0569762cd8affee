//! The `trainer` binary as a user meets it: the README's main command runs on the embedded default,
//! `simulate` writes the documented CSV, and bad input — a config typo, an out-of-range value, a
//! malformed or missing action file — gives one error line naming the file and key, exit code 2,
//! and leaves files already written untouched.

use std::path::Path;

mod common;
use common::{assert_input_error, stderr, trainer};

/// A fresh directory under the system temp dir, removed when dropped.
struct TempDir(std::path::PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        let p = std::env::temp_dir().join(format!("shoal-cli-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        TempDir(p)
    }

    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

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
    let dir = TempDir::new("1");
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
    let dir = TempDir::new("2");
    let cfg = write(dir.path(), "bad.toml", "[env]\nmax_step = 3\n");
    let o = trainer(&["rollout", "--config", &cfg, "--steps", "1"]);
    assert_input_error(&o, &["bad.toml", "env.max_step"]);
}

#[test]
fn out_of_range_config_value_names_the_range() {
    let dir = TempDir::new("3");
    let cfg = write(dir.path(), "range.toml", "[obstacles]\ncount = 1000\n");
    let o = trainer(&["rollout", "--config", &cfg, "--steps", "1"]);
    assert_input_error(&o, &["range.toml", "obstacles.count", "[0, 64]"]);
    let o = trainer(&["rollout", "--approach", "7", "--steps", "1"]);
    assert_input_error(&o, &["approach", "[1, 2]"]);
}

#[test]
fn malformed_toml_and_missing_files_are_input_errors() {
    let dir = TempDir::new("4");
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
    let dir = TempDir::new("5");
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
    let dir = TempDir::new("guide");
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

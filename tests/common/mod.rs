//! Helpers shared by the tests that run the `trainer` binary.
#![allow(dead_code)]

use std::process::{Command, Output};

/// Runs the binary under test with `args`.
pub fn trainer(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args(args)
        .output()
        .expect("run trainer")
}

/// Writes `text` to `dir/name`; returns the path as a string (for command lines).
pub fn write(dir: &std::path::Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

/// Its stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit code 2 and one stderr line containing every string of `must_contain`.
pub fn assert_input_error(o: &Output, must_contain: &[&str]) {
    assert_eq!(o.status.code(), Some(2), "exit code; stderr: {}", stderr(o));
    let err = stderr(o);
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    for s in must_contain {
        assert!(err.contains(s), "`{s}` missing from: {err}");
    }
}

/// A fresh directory under the system temp dir (named by `tag` and the process id), removed when
/// dropped; it derefs to its path.
pub struct TempDir(std::path::PathBuf);

impl TempDir {
    /// Creates (or empties) `shoal-<tag>-<pid>` in the temp dir.
    pub fn new(tag: &str) -> TempDir {
        let p = std::env::temp_dir().join(format!("shoal-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        TempDir(p)
    }

    /// Its path.
    pub fn path(&self) -> &std::path::Path {
        &self.0
    }
}

impl std::ops::Deref for TempDir {
    type Target = std::path::Path;
    fn deref(&self) -> &std::path::Path {
        &self.0
    }
}

impl AsRef<std::path::Path> for TempDir {
    fn as_ref(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A small task that a few thousand updates can improve: no obstacles, 30 s episodes, followers
/// starting near their slots, the extended observation (followers see their own yaw rate, which
/// the unstable yaw mode needs), small networks with a faster critic. Desired speed 2 m/s leaves
/// a follower that gets ahead of its slot room to fall back (at 1.5 m/s it can only slow to
/// 1.36 m/s); a quarter of the environments are flown by the classical baseline and the actor
/// loss has the TD3+BC term on their rows (`train.guide_envs`, `train.td3.bc_weight`): plain TD3
/// followers need far more than a test's budget (docs/RESULTS.md).
pub fn small_task() -> shoal::config::Config {
    let mut cfg = shoal::config::Config::default();
    cfg.envs = 32;
    cfg.observation = shoal::config::ObservationKind::Extended;
    cfg.obstacles.count = 0;
    cfg.obstacles.on_path = 0;
    cfg.env.max_steps = 60;
    cfg.env.randomize_start = true;
    cfg.env.desired_speed = 2.0;
    cfg.train.guide_envs = 8;
    cfg.train.td3.bc_weight = 2.5;
    cfg.train.steps = 1500;
    cfg.train.learning_starts = 3000;
    cfg.train.updates_per_step = 2;
    cfg.train.log_every = 200;
    cfg.train.checkpoint_every = 600;
    cfg.train.eval_episodes = 128;
    cfg.train.replay_size = 200_000;
    cfg.train.ou_sigma = 0.2;
    cfg.train.ou_sigma_max = 0.2;
    cfg.train.td3.hidden = [64, 64];
    cfg.train.td3.critic_lr = 1e-3;
    cfg.train.td3.batch_size = 128;
    cfg.train.td3.gamma = 0.9;
    cfg
}

/// A short run of [`small_task`] on 8 environments (the tests of the run directory, resume,
/// locking and reproducibility): what differs between them, named; the default is 120 steps with
/// two demonstration rows, learning from 400 transitions, a row every 40 steps, a checkpoint every
/// 100, 4 evaluation episodes.
pub struct Short {
    /// Rows flown by the baseline (`train.guide_envs`).
    pub guide_envs: u32,
    /// `train.steps`.
    pub steps: u64,
    /// `train.learning_starts`.
    pub learning_starts: u64,
    /// `train.log_every`.
    pub log_every: u64,
    /// `train.checkpoint_every`.
    pub checkpoint_every: u64,
    /// `train.eval_episodes`.
    pub eval_episodes: u32,
}

impl Default for Short {
    fn default() -> Short {
        Short {
            guide_envs: 2,
            steps: 120,
            learning_starts: 400,
            log_every: 40,
            checkpoint_every: 100,
            eval_episodes: 4,
        }
    }
}

impl Short {
    /// Thirty steps with no demonstrations, learning from 80 transitions, a row every 10 steps
    /// and a checkpoint at the end.
    pub fn tiny() -> Short {
        Short {
            guide_envs: 0,
            steps: 30,
            learning_starts: 80,
            log_every: 10,
            checkpoint_every: 30,
            ..Short::default()
        }
    }

    /// The configuration.
    pub fn config(&self) -> shoal::config::Config {
        let mut cfg = small_task();
        cfg.envs = 8;
        cfg.train.guide_envs = self.guide_envs;
        cfg.train.steps = self.steps;
        cfg.train.learning_starts = self.learning_starts;
        cfg.train.log_every = self.log_every;
        cfg.train.checkpoint_every = self.checkpoint_every;
        cfg.train.eval_episodes = self.eval_episodes;
        cfg
    }
}

/// Starts `trainer train --device cpu --config <root>/c.toml --out <root>` with `config` as the
/// file, stdout and stderr piped.
/// The run directory a training wrote under `runs` (the first entry: tests train one run there).
pub fn first_run(runs: &std::path::Path) -> std::path::PathBuf {
    std::fs::read_dir(runs)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path()
}

pub fn spawn_train(root: &std::path::Path, config: &str) -> std::process::Child {
    let cfg_path = root.join("c.toml");
    std::fs::write(&cfg_path, config).unwrap();
    Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args(["train", "--device", "cpu", "--config"])
        .arg(&cfg_path)
        .arg("--out")
        .arg(root)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

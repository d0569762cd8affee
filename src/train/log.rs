//! Interval logging of a training: episode outcomes, returns, losses and reward terms averaged
//! over `train.log_every` steps, written as one `metrics.csv` row and TensorBoard scalars (the
//! names of `runlog::metrics`), and one progress line on stderr (redrawn in place on a terminal).

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::tensor::Tensor;

use crate::config::{Config, ROLES, role_of};
use crate::error::InputError;
use crate::gpu::launch::host;
use crate::learn::td3::UpdateStats;
use crate::runlog::tensorboard::EventWriter;
use crate::sim::env::event;
use crate::sim::reward::NUM_TERMS;
use crate::vec_env::Transition;

/// Sums over one logging interval.
#[derive(Default)]
pub struct Interval {
    episodes: u64,
    success: u64,
    collision: u64,
    timeout: u64,
    returns: [f64; 3],
    return_counts: [u64; 3],
    losses: [[f64; 3]; 3],
    loss_counts: [[u64; 3]; 3],
    terms: Option<Tensor<1>>,
    steps: u64,
}

impl Interval {
    /// Adds a step: the policy's own episodes that ended (not the demonstrations', rows below
    /// `guide_envs`) and the reward terms.
    pub fn add_step(&mut self, cfg: &Config, tr: &Transition) {
        for end in tr
            .ends
            .iter()
            .filter(|e| e.row >= cfg.train.guide_envs as usize)
        {
            self.episodes += 1;
            let ev = end.events;
            let collided = ev & (event::OBSTACLE_COLLISION | event::AUV_COLLISION) != 0;
            self.success += (ev & event::REACHED != 0 && !collided) as u64;
            self.collision += collided as u64;
            self.timeout += (ev & event::TIME_LIMIT != 0) as u64;
            for (v, ret) in end.returns.iter().enumerate() {
                let r = role_of(cfg, v);
                self.returns[r] += *ret as f64;
                self.return_counts[r] += 1;
            }
        }
        self.terms = Some(match self.terms.take() {
            None => tr.terms_sum.clone(),
            Some(acc) => acc + tr.terms_sum.clone(),
        });
        self.steps += 1;
    }

    /// Adds agent `r`'s update.
    pub fn add_update(&mut self, r: usize, st: &UpdateStats) {
        self.losses[r][0] += st.critic_loss as f64;
        self.loss_counts[r][0] += 1;
        if let Some(a) = st.actor_loss {
            self.losses[r][1] += a as f64;
            self.loss_counts[r][1] += 1;
        }
        self.losses[r][2] += st.q_mean as f64;
        self.loss_counts[r][2] += 1;
    }

    /// The metric values in `runlog::metrics::names()` order (NaN where there is nothing to
    /// average); `secs` is the interval's wall time, `n` the environments.
    fn values(&self, cfg: &Config, secs: f64, n: usize) -> Vec<f64> {
        let rate = |k: u64| {
            if self.episodes > 0 {
                k as f64 / self.episodes as f64
            } else {
                f64::NAN
            }
        };
        let mut v = vec![
            self.steps as f64 * n as f64 / secs,
            self.episodes as f64,
            rate(self.success),
            rate(self.collision),
            rate(self.timeout),
        ];
        let terms = self.terms.clone().map(host);
        let nveh = cfg.num_vehicles();
        for r in 0..3 {
            let mean = |s: f64, c: u64| if c > 0 { s / c as f64 } else { f64::NAN };
            v.push(mean(self.returns[r], self.return_counts[r]));
            for k in 0..3 {
                v.push(mean(self.losses[r][k], self.loss_counts[r][k]));
            }
            let vs: Vec<usize> = (0..nveh).filter(|x| role_of(cfg, *x) == r).collect();
            for k in 0..NUM_TERMS {
                let val = match (&terms, vs.is_empty()) {
                    (Some(t), false) => {
                        vs.iter().map(|x| t[x * NUM_TERMS + k] as f64).sum::<f64>()
                            / (vs.len() as f64 * self.steps.max(1) as f64 * n as f64)
                    }
                    _ => f64::NAN,
                };
                v.push(val);
            }
        }
        v
    }
}

/// Where a run's intervals go: `metrics.csv`, the TensorBoard file, stderr.
pub struct Logger {
    csv: std::fs::File,
    csv_path: PathBuf,
    tb: EventWriter,
    run_dir: PathBuf,
    names: Vec<String>,
    tty: bool,
    quiet: bool,
    interval: Interval,
    interval_start: Instant,
    last_success: f64,
}

impl Logger {
    /// Opens the run's logs for appending (a new `metrics.csv` gets its header; the TensorBoard
    /// file is always a new one).
    pub fn open(
        run_dir: &Path,
        quiet: bool,
        cfg: &Config,
        provenance: &crate::runlog::Provenance,
        step: u64,
    ) -> Result<Logger, InputError> {
        let io =
            |e: std::io::Error, what: &Path| InputError::new(format!("{}: {e}", what.display()));
        let csv_path = run_dir.join("metrics.csv");
        let names = crate::runlog::metrics::names();
        let new_csv = !csv_path.exists();
        let mut csv = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&csv_path)
            .map_err(|e| io(e, &csv_path))?;
        if new_csv {
            writeln!(csv, "step,{}", names.join(",")).map_err(|e| io(e, &csv_path))?;
        }
        let mut tb = EventWriter::create(run_dir).map_err(|e| io(e, run_dir))?;
        // The resolved config and where the run came from, as text summaries.
        let prov = serde_json::to_string_pretty(provenance).expect("json");
        tb.text("config", step, &format!("```toml\n{}\n```", cfg.to_toml()))
            .and_then(|_| tb.text("provenance", step, &format!("```json\n{prov}\n```")))
            .and_then(|_| {
                let table: toml::Table = cfg.to_toml().parse().expect("a config re-parses");
                tb.hparams(step, &crate::runlog::tensorboard::hparams_of(&table))
            })
            .and_then(|_| tb.flush())
            .map_err(|e| io(e, run_dir))?;
        Ok(Logger {
            csv,
            csv_path,
            tb,
            run_dir: run_dir.to_path_buf(),
            names,
            tty: std::io::stderr().is_terminal(),
            quiet,
            interval: Interval::default(),
            interval_start: Instant::now(),
            last_success: 0.0,
        })
    }

    /// Starts the first interval's clock now (the loop's start).
    pub fn restart_clock(&mut self) {
        self.interval_start = Instant::now();
    }

    /// The interval being summed.
    pub fn interval(&mut self) -> &mut Interval {
        &mut self.interval
    }

    /// A progress line (redrawn in place on a terminal).
    pub fn say(&self, line: &str) {
        if !self.quiet {
            if self.tty {
                eprint!("\r\x1b[2K{line}");
            } else {
                eprintln!("{line}");
            }
        }
    }

    /// A line that stays (not redrawn over).
    pub fn note(&self, line: &str) {
        if !self.quiet {
            eprintln!("{line}");
        }
    }

    /// Scalars outside the interval's columns (validation), to TensorBoard.
    pub fn scalars(&mut self, step: u64, values: &[(&str, f64)]) -> Result<(), InputError> {
        let io = |e: std::io::Error| InputError::new(format!("{}: {e}", self.run_dir.display()));
        for (name, v) in values {
            if v.is_finite() {
                self.tb.scalar(name, step, *v as f32).map_err(io)?;
            }
        }
        self.tb.flush().map_err(io)
    }

    /// Ends the in-place line (before other output).
    pub fn newline(&self) {
        if self.tty && !self.quiet {
            eprintln!();
        }
    }

    /// Writes the interval ending at `step` (of `cfg.train.steps`, `started` being the run's
    /// start) and begins the next.
    pub fn write(&mut self, cfg: &Config, step: u64, started: Instant) -> Result<(), InputError> {
        let t = &cfg.train;
        let n = cfg.envs as usize;
        let io =
            |e: std::io::Error, what: &Path| InputError::new(format!("{}: {e}", what.display()));
        let secs = self.interval_start.elapsed().as_secs_f64().max(1e-9);
        let values = self.interval.values(cfg, secs, n);
        let line: Vec<String> = values
            .iter()
            .map(|v| {
                if v.is_nan() {
                    String::new()
                } else {
                    format!("{v}")
                }
            })
            .collect();
        writeln!(self.csv, "{step},{}", line.join(",")).map_err(|e| io(e, &self.csv_path))?;
        for (name, v) in self.names.iter().zip(&values) {
            if !v.is_nan() {
                self.tb
                    .scalar(name, step, *v as f32)
                    .map_err(|e| io(e, &self.run_dir))?;
            }
        }
        self.tb.flush().map_err(|e| io(e, &self.run_dir))?;
        let iv = &self.interval;
        if iv.episodes > 0 {
            self.last_success = iv.success as f64 / iv.episodes as f64;
        }
        let sps = values[0];
        let mut eta = (t.steps - step) as f64 * n as f64 / sps.max(1e-9);
        let mut progress = format!(
            "step {step}/{} ({:.1}%)",
            t.steps,
            100.0 * step as f64 / t.steps as f64
        );
        if t.minutes > 0.0 {
            let left = 60.0 * t.minutes - started.elapsed().as_secs_f64();
            if left < eta {
                eta = left.max(0.0);
                progress = format!(
                    "step {step} ({:.1} of {:.1} min)",
                    started.elapsed().as_secs_f64() / 60.0,
                    t.minutes
                );
            }
        }
        let rets: Vec<String> = (0..3)
            .map(|r| {
                let c = iv.return_counts[r];
                if c > 0 {
                    format!("{} {:.1}", ROLES[r], iv.returns[r] / c as f64)
                } else {
                    format!("{} —", ROLES[r])
                }
            })
            .collect();
        self.say(&format!(
            "{progress} | {sps:.0} env-steps/s | ETA {}:{:02} | success {:.1}% | return {}",
            (eta / 60.0) as u64,
            (eta % 60.0) as u64,
            100.0 * self.last_success,
            rets.join(", ")
        ));
        self.interval = Interval::default();
        self.interval_start = Instant::now();
        Ok(())
    }
}

//! `trainer train`: three TD3 agents — leader, left followers, right followers — trained on the
//! batched transitions of the environment (the CPU reference and the hand-written CPU learner on the CPU
//! path; the WGSL environment and wgpu learners on one device on the GPU path).
//!
//! [`run`] reads top to bottom like CleanRL's `td3_continuous_action.py`: act → step → store →
//! update → log → checkpoint, each a named step of a `Session` (its setup included). Every
//! follower of a side shares that side's agent (so a five-vehicle tree trains with the same three
//! agents).
//!
//! - [`budget`]: the memory a training needs, checked before anything is allocated.
//! - [`checkpoint`]: run directories and checkpoints.
//! - [`validate`]: validation at each checkpoint and `checkpoints/best` (model selection).
//! - `explore`, `log`, `diagnose`: exploration noise, interval logging, why a run stopped.

pub mod budget;
pub mod checkpoint;
mod diagnose;
mod explore;
mod log;
pub mod validate;

use std::path::PathBuf;
use std::time::Instant;

use burn::tensor::{Device, Tensor, TensorData};
use rayon::prelude::*;

use crate::config::{Config, role_of};
use crate::error::InputError;
use crate::eval::baseline::Baseline;
use crate::eval::{EvalMetrics, evaluate};
use crate::gpu::device::{DeviceChoice, Opened, open};
use crate::gpu::launch::to_device;
use crate::gpu::wgsl_env::WgslEnv;
use crate::learn::noise::{OuDevice, OuNoise};
use crate::learn::nstep::{NStep, Step};
use crate::learn::replay::Replay;
use crate::learn::roles::act_all;
use crate::learn::td3::{Td3, UpdateStats};
use crate::runlog::RunSummary;
use crate::sim::env::BatchedEnv;
use crate::vec_env::{Transition, VecEnv};
use explore::Noise;
use log::Logger;

/// How a run is started.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Where the learners and the environment run.
    pub device: DeviceChoice,
    /// Folder under which the run directory is created (`runs/`).
    pub out_root: PathBuf,
    /// Continue this run directory instead of starting a new one.
    pub resume: Option<PathBuf>,
    /// Print nothing but errors.
    pub quiet: bool,
}

/// What a finished run reports.
#[derive(Clone, Debug)]
pub struct TrainSummary {
    /// The run directory.
    pub run_dir: PathBuf,
    /// Batched steps done (including those of earlier runs when resumed).
    pub steps: u64,
    /// Wall time of this invocation, s.
    pub wall_s: f64,
    /// Where it ran.
    pub device: String,
    /// Whether Ctrl-C ended it early.
    pub interrupted: bool,
    /// Deterministic evaluation at the end.
    pub eval: EvalMetrics,
    /// The checkpoint that evaluation is of: the last, or the best on validation.
    pub evaluated_step: u64,
}

/// The three roles' untrained learners of a run with `cfg.seed` (leader, left, right; `obs_dims`
/// per role). Network initialisation draws from the device's generator, which is global to the
/// process: seeding it and drawing happen under one lock, so runs in parallel threads (the tests)
/// cannot interleave their draws.
pub fn new_learners(cfg: &Config, obs_dims: &[usize; 3], device: &Device) -> Vec<Td3> {
    static INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = INIT.lock().unwrap_or_else(|e| e.into_inner());
    device.seed(cfg.seed);
    obs_dims
        .iter()
        .enumerate()
        .map(|(r, d)| Td3::new(*d, 2, cfg.train.td3.clone(), device).seeded(cfg.seed, r as u32))
        .collect()
}

/// Trains per `cfg` and `opts`; returns the summary after the final evaluation.
pub fn run(cfg: &Config, opts: &RunOptions) -> Result<TrainSummary, InputError> {
    let t = &cfg.train;
    crate::learn::subnormal::set_learner_threads(t.flush_subnormals);
    let mut s = Session::start(cfg, opts)?;
    let started = Instant::now();
    s.log.restart_clock();
    let mut obs = s.env.obs(&s.device);
    let mut prev: Option<Transition> = None;
    let mut step = s.start_step;
    let mut interrupted = false;
    while step < t.steps {
        step += 1;
        s.curriculum(step);
        let actions = s.act(step, &obs, prev.as_ref());
        let tr = s
            .env
            .step(actions.clone(), &s.device)
            .map_err(|e| diagnose::failed_step(e, &actions, cfg, step, &s.run_dir))?;
        s.store(&obs, &actions, &tr);
        if s.learning(step) {
            s.update(step)?;
        }
        s.log.interval().add_step(cfg, &tr);
        obs = tr.obs.clone();
        prev = Some(tr);
        if step % t.log_every == 0 || step == t.steps {
            s.log.write(cfg, step, started)?;
        }
        let out_of_time = t.minutes > 0.0 && started.elapsed().as_secs_f64() > 60.0 * t.minutes;
        interrupted = crate::interrupt::take();
        if step % t.checkpoint_every == 0 || step == t.steps || out_of_time || interrupted {
            checkpoint::checkpoint(&s.run_dir, step, &s.agents)?;
            s.validate(step, started)?;
        }
        if out_of_time || interrupted {
            break;
        }
    }
    s.log.newline();
    s.finish(step, started, interrupted)
}

/// Everything a training holds: device, environment, agents with their replay rings, exploration,
/// demonstrations, the run directory (locked) and its logs.
struct Session<'a> {
    cfg: &'a Config,
    opts: &'a RunOptions,
    device: Device,
    device_name: String,
    env: VecEnv,
    agents: Vec<Td3>,
    replays: Vec<Replay>,
    /// Each agent's window of its last `train.td3.n_step` steps (the replay gets their returns).
    nsteps: Vec<NStep>,
    noise: Noise,
    guide: Option<Guide>,
    run_dir: PathBuf,
    _lock: crate::runlog::rundir::RunLock,
    start_step: u64,
    log: Logger,
    validator: Option<validate::Validator>,
}

/// Demonstrations: the first `guide_envs` rows fly the classical baseline (CPU path), flagged in
/// the replay.
struct Guide {
    baseline: Baseline,
    /// The demonstration flags of one step's rows (constant: the first `guide_envs`).
    flags: Tensor<2>,
}

impl<'a> Session<'a> {
    /// Opens the device, checks the memory, builds environment, agents, replay and noise, and
    /// makes (or locks and restores) the run directory.
    fn start(cfg: &'a Config, opts: &'a RunOptions) -> Result<Session<'a>, InputError> {
        let opened = open(opts.device)?;
        let (device, device_name) = match &opened {
            Opened::Wgpu(d) => (d.device.clone(), opened.describe()),
            Opened::Cpu => (Device::flex(), "CPU reference + CPU learner".to_string()),
        };
        let n = cfg.envs as usize;
        let t = &cfg.train;
        // Everything this run will hold, before any of it is allocated.
        let mut needs = budget::training_needs(cfg);
        needs.push(crate::sim::env::memory_need(cfg, n, "envs"));
        crate::memory::check(&needs, crate::memory::available()?, "config")?;
        let mut env = match &opened {
            Opened::Wgpu(d) => VecEnv::Wgsl(
                Box::new(WgslEnv::new(cfg, n, &d.device, d.max_binding)?),
                None,
            ),
            Opened::Cpu => VecEnv::Cpu(BatchedEnv::new(cfg, n, 0)?),
        };
        let p = env.params().clone();
        let nveh = p.nveh;
        if t.guide_envs > 0 && !matches!(env, VecEnv::Cpu(_)) {
            return Err(InputError::new(
                "train.guide_envs: demonstrations need the CPU path (--device cpu)",
            ));
        }
        let guide = (t.guide_envs > 0).then(|| {
            let g = t.guide_envs as usize;
            Guide {
                baseline: Baseline::new(n, nveh),
                flags: to_device(
                    (0..n).map(|i| (i < g) as u8 as f32).collect(),
                    n,
                    1,
                    &device,
                ),
            }
        });
        let obs_dims = [
            p.obs_dim[0],
            p.obs_dim.get(1).copied().unwrap_or(1),
            p.obs_dim.get(1).copied().unwrap_or(1),
        ];
        let mut agents = new_learners(cfg, &obs_dims, &device);
        let cap = t.replay_size as usize;
        let replays: Vec<Replay> = obs_dims
            .iter()
            .map(|d| Replay::new(cap, *d, 2, &device))
            .collect();
        let nsteps = obs_dims
            .iter()
            .map(|_| NStep::new(t.td3.n_step as usize, t.td3.gamma))
            .collect();
        let sigma = explore::sigmas(n, t.ou_sigma, t.ou_sigma_max);
        let (alpha, mu) = (t.ou_alpha, t.ou_mu);
        let noise = match &opened {
            Opened::Wgpu(_) => Noise::Device(OuDevice::new(
                &device,
                cfg.seed,
                n,
                nveh * 2,
                alpha,
                mu,
                &sigma,
            )),
            Opened::Cpu => Noise::Host(OuNoise::new(cfg.seed, n, nveh * 2, alpha, mu, sigma)),
        };
        if opts.resume.is_some()
            && matches!(opened, Opened::Cpu)
            && std::env::var_os("BURN_DEVICE").is_none()
        {
            // burn materialises loaded optimiser state on the default device (wgpu first) before
            // moving it; on the CPU path keep that on the CPU, so a machine without a GPU can resume.
            // SAFETY: nothing else reads or writes BURN_DEVICE concurrently.
            unsafe { std::env::set_var("BURN_DEVICE", "flex") };
        }
        let (run_dir, lock, start_step) = match &opts.resume {
            Some(dir) => {
                // One writer per run: a second `--resume` of a running run stops here, before it
                // touches a file.
                let lock = crate::runlog::rundir::lock(dir)?;
                let step = checkpoint::resume(dir, &mut agents)?;
                let dropped = crate::runlog::rundir::truncate_logs(dir, step)?;
                if !opts.quiet && dropped != crate::runlog::rundir::Dropped::default() {
                    eprintln!(
                        "train: resuming at step {step}: dropped {dropped} written after that checkpoint"
                    );
                }
                (dir.clone(), lock, step)
            }
            None => {
                let dir = checkpoint::new_run_dir(cfg, &opts.out_root)?;
                let lock = crate::runlog::rundir::lock(&dir)?;
                (dir, lock, 0)
            }
        };
        if t.obstacles_from_step > start_step {
            // Curriculum: formation keeping first, obstacles from `obstacles_from_step` on.
            env.set_obstacles_active(false);
            env.reset_all();
        }
        let config_path = run_dir.join("config.toml");
        std::fs::write(&config_path, cfg.to_toml())
            .map_err(|e| InputError::new(format!("{}: {e}", config_path.display())))?;
        let provenance = crate::runlog::Provenance::current(&device_name);
        let log = Logger::open(&run_dir, opts.quiet, cfg, &provenance, start_step)?;
        let validator = validate::Validator::open(cfg, &run_dir, start_step)?;
        crate::interrupt::install();
        log.say(&format!(
            "train: {} | {n} envs | approach {} | run {}",
            device_name,
            cfg.approach,
            run_dir.display()
        ));
        log.newline();
        Ok(Session {
            cfg,
            opts,
            device,
            device_name,
            env,
            agents,
            replays,
            nsteps,
            noise,
            guide,
            run_dir,
            _lock: lock,
            start_step,
            log,
            validator,
        })
    }

    /// Validates the checkpoint just written at `step` (with `train.validate_episodes`).
    fn validate(&mut self, step: u64, started: Instant) -> Result<(), InputError> {
        let Some(v) = self.validator.as_mut() else {
            return Ok(());
        };
        let (row, m) = v.check(
            self.cfg,
            &self.agents,
            &self.device,
            &self.run_dir,
            step,
            started.elapsed().as_secs_f64(),
        )?;
        let best = v.best().cloned().expect("a validated run has a best");
        self.log.scalars(
            step,
            &[
                ("val/success_rate", m.success_rate.value),
                ("val/collision_rate", m.collision_rate.value),
                ("val/formation_dist_rmse_m", m.formation_dist_rmse_m.value),
                (
                    "val/formation_angle_rmse_deg",
                    m.formation_angle_rmse_deg.value,
                ),
            ],
        )?;
        self.log.newline();
        self.log.note(&format!(
            "validation at step {step} ({:.1} min): success {:.1}%, collisions {:.1}%, formation {:.2} m / {:.1}° | best {:.1}% at step {}",
            row.wall_s / 60.0,
            100.0 * row.success,
            100.0 * m.collision_rate.value,
            m.formation_dist_rmse_m.value,
            m.formation_angle_rmse_deg.value,
            100.0 * best.success,
            best.step
        ));
        Ok(())
    }

    /// The curriculum of §5.3: obstacles from `train.obstacles_from_step` on; and the ramps of
    /// `reward.formation_share` (`train.formation_share_ramp`) and `reward.slot_speed`
    /// (`train.slot_speed_ramp`).
    fn curriculum(&mut self, step: u64) {
        let from = self.cfg.train.obstacles_from_step;
        if from > 0 && step == from {
            self.env.set_obstacles_active(true);
        }
        let share = ramped_share(
            self.cfg.reward.formation_share,
            self.cfg.train.formation_share_ramp,
            step,
        );
        if share != self.env.formation_share() {
            self.env.set_formation_share(share);
        }
        let gain = ramped_share(
            self.cfg.reward.slot_speed,
            self.cfg.train.slot_speed_ramp,
            step,
        );
        if gain != self.env.slot_speed() {
            self.env.set_slot_speed(gain);
        }
    }

    /// Whether `step` still collects random transitions (a fresh run before `learning_starts`).
    fn warming_up(&self, step: u64) -> bool {
        let n = self.cfg.envs as u64;
        (step - 1) * n <= self.cfg.train.learning_starts && self.start_step == 0
    }

    /// Whether the agents update at `step`: not while warming up, nor while a resumed run's empty
    /// replay is refilled with `learning_starts` transitions of the restored policy (instead of
    /// overfitting a few rows).
    fn learning(&self, step: u64) -> bool {
        let n = self.cfg.envs as u64;
        let refilling = self.start_step > 0
            && (step - self.start_step - 1) * n <= self.cfg.train.learning_starts;
        !self.warming_up(step) && !refilling
    }

    /// The actions of `step`: random while warming up, else the policy plus OU noise; the
    /// demonstration rows fly the baseline.
    fn act(&mut self, step: u64, obs: &Tensor<2>, prev: Option<&Transition>) -> Tensor<2> {
        let cfg = self.cfg;
        let (n, nveh) = (cfg.envs as usize, cfg.num_vehicles());
        let actions = if self.warming_up(step) {
            // From the counter generator, not the device's: the run stays reproducible even when
            // something else in the process draws from the device generator meanwhile.
            let mut a = vec![0.0f32; n * nveh * 2];
            crate::sim::env::random_actions(cfg.seed, step as u32, n, nveh, &mut a);
            to_device(a, n, nveh * 2, &self.device)
        } else {
            let policy = act_all(&self.agents, cfg, self.env.params(), obs);
            self.noise.apply(step as u32, policy, prev, &self.device)
        };
        let (Some(guide), VecEnv::Cpu(e)) = (self.guide.as_mut(), &self.env) else {
            return actions;
        };
        let g = cfg.train.guide_envs as usize;
        if let Some(prev) = prev {
            for i in 0..g {
                if prev.ended[i] {
                    guide.baseline.reset_row(i, nveh);
                }
            }
        }
        let demo = guide.baseline.act(e);
        let demo = to_device(demo[..g * nveh * 2].to_vec(), g, nveh * 2, &self.device);
        Tensor::cat(vec![demo, actions.slice([g..n, 0..nveh * 2])], 0)
    }

    /// Stores the step's transitions: one batch per agent, its vehicles' rows stacked
    /// (demonstration rows flagged), through the agent's n-step window.
    fn store(&mut self, obs: &Tensor<2>, actions: &Tensor<2>, tr: &Transition) {
        let cfg = self.cfg;
        let p = self.env.params();
        let (n, nveh) = (cfg.envs as usize, p.nveh);
        // Which rows' episodes ended (terminated or truncated): only the n-step sums need it.
        let ended = (cfg.train.td3.n_step > 1).then(|| {
            let e: Vec<f32> = tr.ended.iter().map(|e| *e as u8 as f32).collect();
            Tensor::<2>::from_data(TensorData::new(e, [n, 1]), &self.device)
        });
        let windows = self.nsteps.iter_mut();
        for ((r, replay), window) in self.replays.iter_mut().enumerate().zip(windows) {
            let vs: Vec<usize> = (0..nveh).filter(|v| role_of(cfg, *v) == r).collect();
            if vs.is_empty() {
                continue;
            }
            let cols = |x: &Tensor<2>, v: usize| {
                x.clone()
                    .slice([0..n, p.obs_offset[v]..p.obs_offset[v] + p.obs_dim[v]])
            };
            let cat =
                |f: &dyn Fn(usize) -> Tensor<2>| Tensor::cat(vs.iter().map(|v| f(*v)).collect(), 0);
            let step = Step {
                obs: cat(&|v| cols(obs, v)),
                act: cat(&|v| actions.clone().slice([0..n, 2 * v..2 * v + 2])),
                reward: cat(&|v| tr.reward.clone().slice([0..n, v..v + 1])),
                next_obs: cat(&|v| cols(&tr.final_obs, v)),
                terminated: cat(&|_| tr.terminated.clone()),
                ended: ended.as_ref().map(|e| cat(&|_| e.clone())),
                demo: self.guide.as_ref().map(|g| cat(&|_| g.flags.clone())),
            };
            if let Some(b) = window.push(step) {
                replay.push(&b);
            }
        }
    }

    /// `train.td3.obs_norm`: each agent's observation statistics, measured over its replay the
    /// first time it learns (the warm-up transitions) and fixed from then on; a resumed run reads
    /// them from its checkpoint.
    fn measure_obs_norm(&mut self) {
        if !self.cfg.train.td3.obs_norm {
            return;
        }
        for (agent, replay) in self.agents.iter_mut().zip(&self.replays) {
            if agent.obs_norm().is_none() && !replay.is_empty() {
                agent.set_obs_norm(replay.obs_statistics());
            }
        }
    }

    /// `train.updates_per_step` updates of every agent. The three agents are independent: on the
    /// CPU path their updates overlap on the cores (tasks of rayon's global pool); on a wgpu
    /// device they are queued in turn.
    fn update(&mut self, step: u64) -> Result<(), InputError> {
        self.measure_obs_norm();
        let batch = self.cfg.train.td3.batch_size;
        let parallel = matches!(self.env, VecEnv::Cpu(_));
        // `run` set the subnormal mode on this thread and on rayon's pool, where the updates run.
        for _ in 0..self.cfg.train.updates_per_step {
            let one = |agent: &mut Td3, replay: &Replay| -> Option<UpdateStats> {
                (!replay.is_empty()).then(|| {
                    let b = replay.sample(batch, agent.key());
                    agent.update(&b)
                })
            };
            let pairs = self.agents.iter_mut().zip(&self.replays);
            let stats: Vec<Option<UpdateStats>> = if parallel {
                // As tasks of rayon's global pool, where each update's own halves run too: one
                // thread per core for all of it (three more threads per update oversubscribed
                // the cores; BENCHMARKS.md, "Training throughput").
                let mut work: Vec<_> = pairs.collect();
                work.par_iter_mut().map(|(a, rp)| one(a, rp)).collect()
            } else {
                pairs.map(|(a, rp)| one(a, rp)).collect()
            };
            for (r, st) in stats.into_iter().enumerate() {
                let Some(st) = st else { continue };
                if !st.critic_loss.is_finite() || st.actor_loss.is_some_and(|a| !a.is_finite()) {
                    return Err(diagnose::non_finite_loss(
                        r,
                        &self.replays[r],
                        step,
                        &self.run_dir,
                    ));
                }
                self.log.interval().add_update(r, &st);
            }
        }
        Ok(())
    }

    /// The deterministic evaluation on the CPU reference (Ctrl-C stops it: `interrupted`,
    /// non-zero), `eval.json` and `summary.json`.
    fn finish(
        self,
        steps: u64,
        started: Instant,
        interrupted: bool,
    ) -> Result<TrainSummary, InputError> {
        let (cfg, t) = (self.cfg, &self.cfg.train);
        let mut agents = self.agents;
        // With validation, the final evaluation is of the best checkpoint on it.
        let mut evaluated_step = steps;
        if let Some(best) = self.validator.as_ref().and_then(|v| v.best()) {
            if best.step != steps {
                let ck = self
                    .run_dir
                    .join("checkpoints")
                    .join(format!("step_{}", best.step));
                for (r, a) in agents.iter_mut().enumerate() {
                    a.load(&ck.join(crate::config::ROLES[r]))
                        .map_err(|e| InputError::new(format!("{}: {e}", ck.display())))?;
                }
            }
            evaluated_step = best.step;
        }
        if !self.opts.quiet && t.eval_episodes > 0 {
            eprintln!(
                "train: evaluating the deterministic policy of step {evaluated_step}{} on {} episodes (Ctrl-C stops)",
                if evaluated_step == steps {
                    ""
                } else {
                    " (the best on validation)"
                },
                t.eval_episodes
            );
        }
        let eval = evaluate(
            cfg,
            &agents,
            &self.device,
            t.eval_episodes as usize,
            cfg.seed.wrapping_add(1_000_003),
        )?;
        let eval_path = self.run_dir.join("eval.json");
        std::fs::write(
            &eval_path,
            serde_json::to_string_pretty(&eval).expect("json"),
        )
        .map_err(|e| InputError::new(format!("{}: {e}", eval_path.display())))?;
        // Wall time and device for `trainer export` (a resumed run adds to the earlier total).
        let earlier = RunSummary::read(&self.run_dir)
            .filter(|_| self.opts.resume.is_some())
            .map_or(0.0, |s| s.wall_s);
        RunSummary {
            device: self.device_name.clone(),
            envs: cfg.envs as usize,
            provenance: Some(crate::runlog::Provenance::current(&self.device_name)),
            steps,
            wall_s: earlier + started.elapsed().as_secs_f64(),
        }
        .write(&self.run_dir)?;
        Ok(TrainSummary {
            run_dir: self.run_dir,
            steps,
            wall_s: started.elapsed().as_secs_f64(),
            device: self.device_name,
            interrupted,
            eval,
            evaluated_step,
        })
    }
}

/// `reward.formation_share` at batched step `step` under `train.formation_share_ramp = [from, to]`
/// (and likewise `reward.slot_speed` under `train.slot_speed_ramp`):
/// 0 before `from`, then rising linearly in steps of 1 % of the ramp (so the WGSL environment
/// re-uploads its parameters at most 100 times), `share` from `to` on; `[0, 0]` = `share` always.
pub fn ramped_share(share: f32, [from, to]: [u64; 2], step: u64) -> f32 {
    if step >= to {
        share
    } else if step < from {
        0.0
    } else {
        let percent = (100 * (step - from)) / (to - from);
        share * percent as f32 / 100.0
    }
}

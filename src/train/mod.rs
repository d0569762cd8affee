//! `trainer train`: three TD3 agents — leader, left followers, right followers — trained on the
//! batched transitions of the environment (the CPU reference and the hand-written CPU learner on the CPU
//! path; the WGSL environment and wgpu learners on one device on the GPU path).
//!
//! [`run`] reads top to bottom like CleanRL's `td3_continuous_action.py`: act → step → store →
//! train → log → checkpoint. Every follower of a side shares that side's agent (so a five-vehicle
//! tree trains with the same three agents).

pub mod budget;

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::tensor::{Device, Tensor, TensorData};

use crate::config::{Config, ROLES, role_of};
use crate::learn::roles::act_all;
use crate::gpu::device::{DeviceChoice, Opened, open};
use crate::sim::env::{BatchedEnv, EnvParams, event};
use crate::error::InputError;
use crate::eval::{EvalMetrics, evaluate};
use crate::learn::noise::{OuDevice, OuNoise};
use crate::learn::replay::Replay;
use crate::sim::reward::NUM_TERMS;
use crate::learn::td3::{Batch, Td3, UpdateStats};
use crate::runlog::tensorboard::EventWriter;
use crate::gpu::launch::host;
use crate::gpu::wgsl_env::WgslEnv;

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
}

/// The environment the loop steps, on the learner's device.
enum TrainEnv {
    Cpu(BatchedEnv),
    Wgsl(WgslEnv),
}

/// One step's transitions as learner tensors, plus the host-side facts logging needs.
struct Step {
    obs: Tensor<2>,
    final_obs: Tensor<2>,
    reward: Tensor<2>,
    terminated: Tensor<2>,
    terms_sum: Tensor<1>,
    /// `(row, events, length, per-vehicle returns)` of episodes that ended.
    ends: Vec<(usize, u32, u32, Vec<f32>)>,
    ended_rows: Vec<bool>,
    done: Option<Tensor<1>>,
}

fn tensor2(data: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::<2>::from_data(TensorData::new(data, [rows, cols]), device)
}

impl TrainEnv {
    fn params(&self) -> &EnvParams {
        match self {
            TrainEnv::Cpu(e) => e.params(),
            TrainEnv::Wgsl(e) => e.params(),
        }
    }

    fn set_obstacles_active(&mut self, on: bool) {
        match self {
            TrainEnv::Cpu(e) => e.set_obstacles_active(on),
            TrainEnv::Wgsl(e) => e.set_obstacles_active(on),
        }
    }

    fn reset_all(&mut self) {
        match self {
            TrainEnv::Cpu(e) => e.reset_all(),
            TrainEnv::Wgsl(e) => e.reset_all(),
        }
    }

    fn obs(&self, device: &Device) -> Tensor<2> {
        let p = self.params();
        match self {
            TrainEnv::Cpu(e) => tensor2(e.output().obs.clone(), e.len(), p.obs_row, device),
            TrainEnv::Wgsl(e) => e.output().obs.clone().reshape([e.len(), p.obs_row]),
        }
    }

    fn step(&mut self, actions: Tensor<2>, device: &Device) -> Result<Step, InputError> {
        let p = self.params().clone();
        let nveh = p.nveh;
        let (obs, final_obs, reward, terms, done, ret) = match self {
            TrainEnv::Cpu(e) => {
                let a = host(actions);
                let n = e.len();
                let o = e.step(&a);
                // A NaN or infinity in what the learners will store: name where it came from.
                let fields: [(&str, &[f32], usize); 3] = [
                    ("observation", &o.final_obs, p.obs_row),
                    ("observation", &o.obs, p.obs_row),
                    ("reward", &o.reward, nveh),
                ];
                for (what, xs, width) in fields {
                    if let Some(k) = xs.iter().position(|x| !x.is_finite()) {
                        let (i, col) = (k / width, k % width);
                        let v = if what == "reward" {
                            col
                        } else {
                            (0..nveh).rfind(|&v| p.obs_offset[v] <= col).unwrap_or(0)
                        };
                        let row = &xs[i * width..(i + 1) * width];
                        return Err(InputError::new(format!(
                            "non-finite {what} of vehicle {v} in environment {i} (column {col} of {row:?}; the row's reward terms {:?}): training stopped (the last checkpoint is kept)",
                            &o.terms[i * nveh * NUM_TERMS..(i + 1) * nveh * NUM_TERMS]
                        )));
                    }
                }
                let done: Vec<f32> = (0..n)
                    .flat_map(|i| {
                        [
                            o.terminated[i] as u8 as f32,
                            o.truncated[i] as u8 as f32,
                            o.events[i] as f32,
                            o.episode_length[i] as f32,
                        ]
                    })
                    .collect();
                (
                    tensor2(o.obs.clone(), n, p.obs_row, device),
                    tensor2(o.final_obs.clone(), n, p.obs_row, device),
                    tensor2(o.reward.clone(), n, nveh, device),
                    tensor2(o.terms.clone(), n, nveh * NUM_TERMS, device),
                    done,
                    o.episode_return.clone(),
                )
            }
            TrainEnv::Wgsl(e) => {
                let n = e.len();
                let o = e.step(actions.reshape([n * nveh * 2])).clone();
                // One read-back per step (the flags); the returns only when an episode ended.
                let done = host(o.done.clone());
                let ended = done.chunks(4).any(|d| d[0] != 0.0 || d[1] != 0.0);
                let ret = if ended {
                    host(o.episode_return.clone())
                } else {
                    vec![0.0; n * nveh]
                };
                (
                    o.obs.reshape([n, p.obs_row]),
                    o.final_obs.reshape([n, p.obs_row]),
                    o.reward.reshape([n, nveh]),
                    o.terms.reshape([n, nveh * NUM_TERMS]),
                    done,
                    ret,
                )
            }
        };
        let n = done.len() / 4;
        let mut ends = Vec::new();
        let mut ended_rows = vec![false; n];
        let mut term = vec![0.0f32; n];
        for i in 0..n {
            let d = &done[4 * i..4 * i + 4];
            term[i] = d[0];
            if d[2] as u32 & event::NONFINITE != 0 {
                return Err(InputError::new(format!(
                    "non-finite vehicle state in environment {i}: training stopped (the last checkpoint is kept)"
                )));
            }
            if d[0] != 0.0 || d[1] != 0.0 {
                ended_rows[i] = true;
                ends.push((
                    i,
                    d[2] as u32,
                    d[3] as u32,
                    ret[i * nveh..(i + 1) * nveh].to_vec(),
                ));
            }
        }
        let done_t = match self {
            TrainEnv::Wgsl(e) => Some(e.output().done.clone()),
            TrainEnv::Cpu(_) => None,
        };
        Ok(Step {
            obs,
            final_obs,
            reward,
            terminated: tensor2(term, n, 1, device),
            terms_sum: terms.sum_dim(0).reshape([nveh * NUM_TERMS]),
            ends,
            ended_rows,
            done: done_t,
        })
    }
}

/// Exploration noise on the host (CPU path) or on the device (GPU path).
enum Noise {
    Host(OuNoise),
    Device(OuDevice),
}

impl Noise {
    fn apply(
        &mut self,
        step: u32,
        policy: Tensor<2>,
        prev: &Option<Step>,
        device: &Device,
    ) -> Tensor<2> {
        let [n, m] = policy.dims();
        match self {
            Noise::Host(ou) => {
                let ended = prev
                    .as_ref()
                    .map_or(vec![true; n], |s| s.ended_rows.clone());
                let p = host(policy);
                tensor2(ou.apply(step, &p, &ended), n, m, device)
            }
            Noise::Device(ou) => {
                let done = prev
                    .as_ref()
                    .and_then(|s| s.done.clone())
                    .unwrap_or_else(|| Tensor::<1>::ones([n * 4], device));
                ou.apply(step, policy.reshape([n * m]), done)
                    .reshape([n, m])
            }
        }
    }
}

/// Averages over one logging interval.
#[derive(Default)]
struct Interval {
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
    // ── setup: device, environment, agents, replay, noise, run directory ──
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
    crate::memory::check(&needs, crate::memory::available(), "config")?;
    let mut env = match &opened {
        Opened::Wgpu(d) => TrainEnv::Wgsl(WgslEnv::new(cfg, n, &d.device, d.max_binding)?),
        Opened::Cpu => TrainEnv::Cpu(BatchedEnv::new(cfg, n, 0)?),
    };
    let p = env.params().clone();
    let nveh = p.nveh;
    if t.guide_envs > 0 && !matches!(env, TrainEnv::Cpu(_)) {
        return Err(InputError::new(
            "train.guide_envs: demonstrations need the CPU path (--device cpu)",
        ));
    }
    let mut guide = (t.guide_envs > 0).then(|| crate::eval::baseline::Baseline::new(n, nveh));
    // The replay's demonstration flags of one step's rows (constant: the first `guide_envs`).
    let demo_col = (t.guide_envs > 0).then(|| {
        let g = t.guide_envs as usize;
        tensor2(
            (0..n).map(|i| (i < g) as u8 as f32).collect(),
            n,
            1,
            &device,
        )
    });
    let obs_dims = [
        p.obs_dim[0],
        p.obs_dim.get(1).copied().unwrap_or(1),
        p.obs_dim.get(1).copied().unwrap_or(1),
    ];
    let mut agents = new_learners(cfg, &obs_dims, &device);
    let cap = t.replay_size as usize;
    let mut replays: Vec<Replay> = obs_dims
        .iter()
        .map(|d| Replay::new(cap, *d, 2, &device))
        .collect();
    let sigma: Vec<f32> = (0..n)
        .map(|i| {
            if n > 1 {
                t.ou_sigma + (t.ou_sigma_max - t.ou_sigma) * i as f32 / (n - 1) as f32
            } else {
                t.ou_sigma
            }
        })
        .collect();
    let mut noise = match &opened {
        Opened::Wgpu(_) => Noise::Device(OuDevice::new(
            &device,
            cfg.seed,
            n,
            nveh * 2,
            t.ou_alpha,
            t.ou_mu,
            &sigma,
        )),
        Opened::Cpu => Noise::Host(OuNoise::new(
            cfg.seed,
            n,
            nveh * 2,
            t.ou_alpha,
            t.ou_mu,
            sigma,
        )),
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
    let (run_dir, _lock, mut start_step) = match &opts.resume {
        Some(dir) => {
            // One writer per run: a second `--resume` of a running run stops here, before it
            // touches a file.
            let lock = crate::runlog::rundir::lock(dir)?;
            let step = resume(dir, &mut agents)?;
            let dropped = crate::runlog::rundir::truncate_logs(dir, step)?;
            if !opts.quiet && dropped != crate::runlog::rundir::Dropped::default() {
                eprintln!(
                    "train: resuming at step {step}: dropped {dropped} written after that checkpoint"
                );
            }
            (dir.clone(), lock, step)
        }
        None => {
            let dir = new_run_dir(cfg, &opts.out_root)?;
            let lock = crate::runlog::rundir::lock(&dir)?;
            (dir, lock, 0)
        }
    };
    if t.obstacles_from_step > start_step {
        // Curriculum: formation keeping first, obstacles from `obstacles_from_step` on.
        env.set_obstacles_active(false);
        env.reset_all();
    }
    let io = |e: std::io::Error, what: &Path| InputError::new(format!("{}: {e}", what.display()));
    std::fs::write(run_dir.join("config.toml"), cfg.to_toml())
        .map_err(|e| io(e, &run_dir.join("config.toml")))?;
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
    let mut tb = EventWriter::create(&run_dir).map_err(|e| io(e, &run_dir))?;
    crate::interrupt::install();
    let tty = std::io::stderr().is_terminal();
    let say = |line: &str| {
        if !opts.quiet {
            if tty {
                eprint!("\r\x1b[2K{line}");
            } else {
                eprintln!("{line}");
            }
        }
    };
    say(&format!(
        "train: {} | {n} envs | approach {} | run {}",
        device_name,
        cfg.approach,
        run_dir.display()
    ));
    if tty && !opts.quiet {
        eprintln!();
    }

    // ── the loop ──
    let started = Instant::now();
    let mut interval = Interval::default();
    let mut interval_start = Instant::now();
    let mut last_success = 0.0;
    let mut prev: Option<Step> = None;
    let mut obs = env.obs(&device);
    let mut interrupted = false;
    let mut step = start_step;
    while step < t.steps {
        step += 1;
        if t.obstacles_from_step > 0 && step == t.obstacles_from_step {
            env.set_obstacles_active(true);
        }
        // act: random until learning starts, then the policy plus OU noise
        let warmup = (step - 1) * n as u64 <= t.learning_starts && start_step == 0;
        // A resumed run's replay starts empty: refill it with the policy's own transitions
        // (`learning_starts` of them) before updating again, instead of overfitting a few rows.
        let refilling = start_step > 0 && (step - start_step - 1) * n as u64 <= t.learning_starts;
        let mut actions = if warmup {
            // From the counter generator, not the device's: the run stays reproducible even when
            // something else in the process draws from the device generator meanwhile.
            let mut a = vec![0.0f32; n * nveh * 2];
            crate::sim::env::random_actions(cfg.seed, step as u32, n, nveh, &mut a);
            tensor2(a, n, nveh * 2, &device)
        } else {
            let policy = act_all(&agents, cfg, &p, &obs);
            noise.apply(step as u32, policy, &prev, &device)
        };
        // Demonstrations: the first `guide_envs` rows fly the classical baseline.
        if let (Some(b), TrainEnv::Cpu(e)) = (guide.as_mut(), &env) {
            let g = t.guide_envs as usize;
            if let Some(prev) = &prev {
                for i in 0..g {
                    if prev.ended_rows[i] {
                        b.reset_row(i, nveh);
                    }
                }
            }
            let demo = b.act(e);
            let demo = tensor2(demo[..g * nveh * 2].to_vec(), g, nveh * 2, &device);
            actions = Tensor::cat(vec![demo, actions.slice([g..n, 0..nveh * 2])], 0);
        }
        // step the batch (auto-reset inside; next_obs = final_obs)
        let s = match env.step(actions.clone(), &device) {
            Ok(s) => s,
            // A diverged actor puts NaN into the physics: when the step fails, say which network
            // it was, not only which environment went non-finite (read back only on failure).
            Err(e) => {
                let host = host(actions.clone().reshape([-1]));
                let Some(k) = host.iter().position(|x| !x.is_finite()) else {
                    return Err(e);
                };
                let (i, v) = (k / (nveh * 2), (k % (nveh * 2)) / 2);
                return Err(InputError::new(format!(
                    "non-finite action of the {} agent (vehicle {v}, environment {i}) at step {step}: its network diverged; training stopped (the last checkpoint in {} is kept)",
                    ROLES[role_of(cfg, v)],
                    run_dir.display()
                )));
            }
        };
        // store one batch of transitions per agent (demonstration rows flagged)
        for (r, replay) in replays.iter_mut().enumerate() {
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
            replay.push(&Batch {
                obs: cat(&|v| cols(&obs, v)),
                act: cat(&|v| actions.clone().slice([0..n, 2 * v..2 * v + 2])),
                reward: cat(&|v| s.reward.clone().slice([0..n, v..v + 1])),
                next_obs: cat(&|v| cols(&s.final_obs, v)),
                terminated: cat(&|_| s.terminated.clone()),
                demo: demo_col.as_ref().map(|d| cat(&|_| d.clone())),
            });
        }
        // train every agent
        if !warmup && !refilling {
            for _ in 0..t.updates_per_step {
                // The three agents are independent: on the CPU path their updates overlap on the
                // cores (one thread each); on a wgpu device they are queued in turn.
                let parallel = matches!(env, TrainEnv::Cpu(_));
                let stats: Vec<Option<UpdateStats>> = if parallel {
                    std::thread::scope(|sc| {
                        let handles: Vec<_> = agents
                            .iter_mut()
                            .zip(&replays)
                            .map(|(agent, replay)| {
                                sc.spawn(move || {
                                    (!replay.is_empty()).then(|| {
                                        let b = replay.sample(t.td3.batch_size, agent.key());
                                        agent.update(&b)
                                    })
                                })
                            })
                            .collect();
                        handles
                            .into_iter()
                            .map(|h| h.join().expect("learner thread"))
                            .collect()
                    })
                } else {
                    agents
                        .iter_mut()
                        .zip(&replays)
                        .map(|(agent, replay)| {
                            (!replay.is_empty()).then(|| {
                                let b = replay.sample(t.td3.batch_size, agent.key());
                                agent.update(&b)
                            })
                        })
                        .collect()
                };
                for (r, st) in stats.into_iter().enumerate() {
                    let Some(st) = st else { continue };
                    if !st.critic_loss.is_finite() || st.actor_loss.is_some_and(|a| !a.is_finite())
                    {
                        let why = if replays[r].is_finite() {
                            "its replay holds only finite transitions, so its networks diverged"
                        } else {
                            "its replay holds non-finite transitions, so the environment produced them"
                        };
                        return Err(InputError::new(format!(
                            "non-finite loss of the {} agent at step {step} ({why}): training stopped (the last checkpoint in {} is kept)",
                            ROLES[r],
                            run_dir.display()
                        )));
                    }
                    interval.losses[r][0] += st.critic_loss as f64;
                    interval.loss_counts[r][0] += 1;
                    if let Some(a) = st.actor_loss {
                        interval.losses[r][1] += a as f64;
                        interval.loss_counts[r][1] += 1;
                    }
                    interval.losses[r][2] += st.q_mean as f64;
                    interval.loss_counts[r][2] += 1;
                }
            }
        }
        // episode statistics
        // Statistics of the policy's own episodes (not the demonstrations').
        for (_, ev, _, rets) in s.ends.iter().filter(|e| e.0 >= t.guide_envs as usize) {
            interval.episodes += 1;
            let collided = ev & (event::OBSTACLE_COLLISION | event::AUV_COLLISION) != 0;
            interval.success += (ev & event::REACHED != 0 && !collided) as u64;
            interval.collision += collided as u64;
            interval.timeout += (ev & event::TIME_LIMIT != 0) as u64;
            for (v, ret) in rets.iter().enumerate() {
                let r = role_of(cfg, v);
                interval.returns[r] += *ret as f64;
                interval.return_counts[r] += 1;
            }
        }
        interval.terms = Some(match interval.terms.take() {
            None => s.terms_sum.clone(),
            Some(acc) => acc + s.terms_sum.clone(),
        });
        interval.steps += 1;
        obs = s.obs.clone();
        prev = Some(s);

        // log
        if step % t.log_every == 0 || step == t.steps {
            let secs = interval_start.elapsed().as_secs_f64().max(1e-9);
            let values = interval_values(&interval, cfg, secs, n);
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
            writeln!(csv, "{step},{}", line.join(",")).map_err(|e| io(e, &csv_path))?;
            for (name, v) in names.iter().zip(&values) {
                if !v.is_nan() {
                    tb.scalar(name, step, *v as f32)
                        .map_err(|e| io(e, &run_dir))?;
                }
            }
            tb.flush().map_err(|e| io(e, &run_dir))?;
            if interval.episodes > 0 {
                last_success = interval.success as f64 / interval.episodes as f64;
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
                    let c = interval.return_counts[r];
                    if c > 0 {
                        format!("{} {:.1}", ROLES[r], interval.returns[r] / c as f64)
                    } else {
                        format!("{} —", ROLES[r])
                    }
                })
                .collect();
            say(&format!(
                "{progress} | {sps:.0} env-steps/s | ETA {}:{:02} | success {:.1}% | return {}",
                (eta / 60.0) as u64,
                (eta % 60.0) as u64,
                100.0 * last_success,
                rets.join(", ")
            ));
            interval = Interval::default();
            interval_start = Instant::now();
        }
        // checkpoint
        let out_of_time = t.minutes > 0.0 && started.elapsed().as_secs_f64() > 60.0 * t.minutes;
        interrupted = crate::interrupt::take();
        if step % t.checkpoint_every == 0 || step == t.steps || out_of_time || interrupted {
            checkpoint(&run_dir, step, &agents)?;
        }
        if out_of_time || interrupted {
            break;
        }
    }
    start_step = step;
    if tty && !opts.quiet {
        eprintln!();
    }

    // ── final evaluation on the CPU reference (Ctrl-C stops it: `interrupted`, non-zero) ──
    if !opts.quiet && t.eval_episodes > 0 {
        eprintln!(
            "train: evaluating the deterministic policy on {} episodes (Ctrl-C stops)",
            t.eval_episodes
        );
    }
    let eval = evaluate(
        cfg,
        &agents,
        &device,
        t.eval_episodes as usize,
        cfg.seed.wrapping_add(1_000_003),
    )?;
    std::fs::write(
        run_dir.join("eval.json"),
        serde_json::to_string_pretty(&eval).expect("json"),
    )
    .map_err(|e| io(e, &run_dir.join("eval.json")))?;
    // Wall time and device for `trainer export` (a resumed run adds to the earlier total).
    let summary_path = run_dir.join("summary.json");
    let earlier = std::fs::read_to_string(&summary_path)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .filter(|_| opts.resume.is_some())
        .and_then(|v| v["wall_s"].as_f64())
        .unwrap_or(0.0);
    let summary = serde_json::json!({
        "steps": start_step,
        "wall_s": earlier + started.elapsed().as_secs_f64(),
        "device": device_name,
        "envs": n,
    });
    std::fs::write(&summary_path, summary.to_string()).map_err(|e| io(e, &summary_path))?;
    Ok(TrainSummary {
        run_dir,
        steps: start_step,
        wall_s: started.elapsed().as_secs_f64(),
        device: device_name,
        interrupted,
        eval,
    })
}

fn interval_values(iv: &Interval, cfg: &Config, secs: f64, n: usize) -> Vec<f64> {
    let rate = |k: u64| {
        if iv.episodes > 0 {
            k as f64 / iv.episodes as f64
        } else {
            f64::NAN
        }
    };
    let mut v = vec![
        iv.steps as f64 * n as f64 / secs,
        iv.episodes as f64,
        rate(iv.success),
        rate(iv.collision),
        rate(iv.timeout),
    ];
    let terms = iv
        .terms
        .clone()
        .map(host);
    let nveh = cfg.num_vehicles();
    for r in 0..3 {
        let mean = |s: f64, c: u64| if c > 0 { s / c as f64 } else { f64::NAN };
        v.push(mean(iv.returns[r], iv.return_counts[r]));
        for k in 0..3 {
            v.push(mean(iv.losses[r][k], iv.loss_counts[r][k]));
        }
        let vs: Vec<usize> = (0..nveh).filter(|x| role_of(cfg, *x) == r).collect();
        for k in 0..NUM_TERMS {
            let val = match (&terms, vs.is_empty()) {
                (Some(t), false) => {
                    vs.iter().map(|x| t[x * NUM_TERMS + k] as f64).sum::<f64>()
                        / (vs.len() as f64 * iv.steps.max(1) as f64 * n as f64)
                }
                _ => f64::NAN,
            };
            v.push(val);
        }
    }
    v
}

fn new_run_dir(cfg: &Config, root: &Path) -> Result<PathBuf, InputError> {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let mut dir = root.join(format!("approach{}__{}__{}", cfg.approach, cfg.seed, now));
    let mut k = 1;
    while dir.exists() {
        dir = root.join(format!(
            "approach{}__{}__{}_{k}",
            cfg.approach, cfg.seed, now
        ));
        k += 1;
    }
    std::fs::create_dir_all(dir.join("checkpoints")).map_err(|e| {
        InputError::new(format!(
            "{}: cannot create the run directory: {e}",
            dir.display()
        ))
    })?;
    Ok(dir)
}

/// Writes `checkpoints/step_<k>` through a temporary name and a rename, then points `latest` at it.
fn checkpoint(run_dir: &Path, step: u64, agents: &[Td3]) -> Result<(), InputError> {
    if !agents.iter().all(Td3::is_finite) {
        return Err(InputError::new(format!(
            "non-finite network parameters at step {step}: training stopped (the last checkpoint in {} is kept)",
            run_dir.display()
        )));
    }
    let ck = run_dir.join("checkpoints");
    let tmp = ck.join(format!(".tmp_step_{step}"));
    let fin = ck.join(format!("step_{step}"));
    let err =
        |e: String| InputError::new(format!("{}: cannot write checkpoint: {e}", tmp.display()));
    let _ = std::fs::remove_dir_all(&tmp);
    for (r, a) in agents.iter().enumerate() {
        a.save(&tmp.join(ROLES[r])).map_err(err)?;
    }
    std::fs::write(tmp.join("step"), step.to_string()).map_err(|e| err(e.to_string()))?;
    let _ = std::fs::remove_dir_all(&fin);
    std::fs::rename(&tmp, &fin).map_err(|e| err(e.to_string()))?;
    let latest_tmp = ck.join(".latest.tmp");
    std::fs::write(&latest_tmp, format!("step_{step}")).map_err(|e| err(e.to_string()))?;
    std::fs::rename(&latest_tmp, ck.join("latest")).map_err(|e| err(e.to_string()))
}

/// Loads the latest checkpoint of `dir` into `agents`; returns its step.
fn resume(dir: &Path, agents: &mut [Td3]) -> Result<u64, InputError> {
    let ck = crate::runlog::rundir::latest_checkpoint(dir)?;
    for (r, a) in agents.iter_mut().enumerate() {
        a.load(&ck.join(ROLES[r]))
            .map_err(|e| InputError::new(format!("--resume: {e}")))?;
        if let Some(file) = a.non_finite_file() {
            return Err(InputError::new(format!(
                "{}: non-finite parameters (the {} agent had diverged when this checkpoint was written); point checkpoints/latest at an earlier step_<k> to resume from it",
                ck.join(ROLES[r]).join(file).display(),
                ROLES[r]
            )));
        }
    }
    let step_file = ck.join("step");
    let s = std::fs::read_to_string(&step_file)
        .map_err(|e| InputError::new(format!("{}: {e}", step_file.display())))?;
    s.trim()
        .parse()
        .map_err(|_| InputError::new(format!("{}: not a step number", step_file.display())))
}

//! Evaluation behind `trainer eval` and the end of `trainer train`: one deterministic episode per
//! row of a batched CPU-reference environment (thousands at once), driven by the learned actors
//! or the classical [`Baseline`], from the config's random episode distribution or from a
//! [`Scenario`]'s fixed start. Each episode leaves an [`EpisodeRecord`]; [`metrics`] pools records
//! into the published numbers with 95 % confidence intervals.
//!
//! Definitions (also in the README):
//! - success: the leader reached the target and nothing collided; collisions split into obstacle
//!   and AUV–AUV; time-outs; a vehicle leaving the arena.
//! - form-up: formation errors count from [`FORM_UP_S`] = 60 s after the start (the paper's
//!   followers start 42 m from the leader and need about that long to reach their slots), on every
//!   decision of every follower while the episode lasts; RMS pooled over those decisions.
//! - time to target and path length (the leader's): over successful episodes.
//! - control effort: mean over vehicles and decisions of `|X_prop|/X_max + |δ_r|/δ_max` (the two
//!   terms of eq. 15), between 3/13 and 2.
//! - rudder rate: mean over vehicles and decisions of `|δ_r(t) − δ_r(t−1)| / Δt` in °/s, Δt the
//!   decision interval and the rudder centred before the first decision — the chatter measure.
//! - intervals: Wilson score intervals for rates; normal intervals for means; a percentile bootstrap
//!   over episodes (1 000 resamples, fixed seed) for the RMS errors.

pub mod baseline;
pub mod scenario;
pub mod seeds;

use burn::tensor::Device;
use rand::{Rng, SeedableRng};
use serde::Serialize;

use crate::config::Config;
use crate::config::{ROLES, role_of};
use crate::error::InputError;
use crate::eval::baseline::Baseline;
use crate::eval::scenario::Scenario;
use crate::gpu::launch::{host, to_device};
use crate::gpu::wgsl_env::WgslEnv;
use crate::learn::policy::Policy;
use crate::learn::roles::act_roles;
use crate::learn::td3::Td3;
use crate::sim::env::{BatchedEnv, EnvParams, RowState, event, own_measurement};
use crate::sim::geometry::{formation_geometry, wrap_pi};
use crate::vec_env::{HostMirror, VecEnv};

/// Seconds after an episode's start from which formation errors count.
pub const FORM_UP_S: f32 = 60.0;

/// Who drives the vehicles.
pub enum Controller<'a> {
    /// Learners being trained (deterministic actors).
    Td3(&'a [Td3], Device),
    /// A loaded policy.
    Policy(&'a Policy, Device),
    /// The classical baseline.
    Baseline,
}

impl Controller<'_> {
    /// `learned` or `baseline`.
    pub fn kind(&self) -> &'static str {
        match self {
            Controller::Baseline => "baseline",
            _ => "learned",
        }
    }
}

/// What one episode measured.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EpisodeRecord {
    /// Event bits of its last step.
    pub events: u32,
    /// Decisions taken.
    pub length: u32,
    /// `(role, return)` per vehicle.
    pub returns: Vec<(usize, f32)>,
    /// The leader's path length, m.
    pub path_m: f64,
    /// Sum over vehicles and decisions of `|X|/X_max + |δ|/δ_max`, and the count.
    pub effort: (f64, u64),
    /// Sum over vehicles and decisions of `|δ_r(t) − δ_r(t−1)|`, degrees, and the count.
    pub rudder_change: (f64, u64),
    /// Sums of squared distance (m²) and angle (deg²) errors after form-up, and the count.
    pub formation: (f64, f64, u64),
}

impl EpisodeRecord {
    /// Leader reached the target with no collision.
    pub fn success(&self) -> bool {
        self.events & event::REACHED != 0 && !self.collided()
    }

    /// Any collision.
    pub fn collided(&self) -> bool {
        self.events & (event::OBSTACLE_COLLISION | event::AUV_COLLISION) != 0
    }
}

/// One recorded episode, for figures: true states, measured poses, inputs and formation errors
/// at every decision (before the step), plus the scene.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Trace {
    /// Scenario name (`random` without one).
    pub scenario: String,
    /// `learned` or `baseline`.
    pub controller: String,
    /// Time of each sample, s.
    pub t: Vec<f32>,
    /// `[x, y, ψ, u, v, r]` per sample per vehicle (true state).
    pub veh: Vec<Vec<[f32; 6]>>,
    /// Navigation error `[e_x, e_y, e_ψ]` per sample per vehicle (m, m, rad).
    pub nav_error: Vec<Vec<[f32; 3]>>,
    /// `[X_prop N, δ_r deg]` applied from each sample on, per vehicle.
    pub inputs: Vec<Vec<[f32; 2]>>,
    /// `[d − d_desired m, wrapped λ − λ_desired deg]` per sample per follower (index v − 1).
    pub formation_error: Vec<Vec<[f32; 2]>>,
    /// Target `[x, y]`.
    pub target: [f32; 2],
    /// Obstacles `[x, y, r]`.
    pub obstacles: Vec<[f32; 3]>,
    /// Arena side, m.
    pub arena: f32,
    /// Event bits at the end.
    pub events: u32,
}

static PROGRESS: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether [`run`] shows its progress on stderr (redrawn in place, a few times a second, and only
/// when stderr is a terminal): `trainer eval` turns it on.
pub fn show_progress(on: bool) {
    PROGRESS.store(on, std::sync::atomic::Ordering::Relaxed);
}

/// A batch to evaluate.
pub struct Request<'a> {
    /// Base configuration (the policy's).
    pub cfg: &'a Config,
    /// Episodes.
    pub episodes: usize,
    /// Seed of the episodes' draws (kept apart from training's).
    pub seed: u64,
    /// Fixed start, or the config's random episodes.
    pub scenario: Option<&'a Scenario>,
    /// Record a [`Trace`] of the first this many episodes.
    pub record: usize,
    /// Step the WGSL environment on this wgpu device (with its largest storage binding, bytes)
    /// instead of the CPU reference.
    pub wgsl: Option<(&'a Device, u64)>,
}

/// Runs the episodes of `req` with `ctl`; returns their records (in row order) and the traces.
pub fn run(
    req: &Request,
    ctl: &mut Controller,
) -> Result<(Vec<EpisodeRecord>, Vec<Trace>), InputError> {
    let n = req.episodes;
    if n == 0 {
        return Ok((Vec::new(), Vec::new()));
    }
    let mut cfg = match req.scenario {
        Some(s) => s.config(req.cfg, "scenario")?,
        None => req.cfg.clone(),
    };
    cfg.seed = req.scenario.and_then(|s| s.seed).unwrap_or(req.seed);
    if matches!(ctl, Controller::Baseline) {
        // The classical controller commands the rudder itself: a turn limit belongs to the
        // learned policy's action interface (MODEL.md, "The leader's turn limit").
        cfg.env.leader_turn_limit = 0.0;
        cfg.env.leader_turn_limit_near = 0.0;
    }
    crate::memory::check(
        &[crate::sim::env::memory_need(
            &cfg,
            n,
            "--episodes (or a scenario's episodes)",
        )],
        crate::memory::available()?,
        "eval",
    )?;
    let mut cpu = BatchedEnv::new(&cfg, n, 0)?;
    if let Some(s) = req.scenario {
        s.apply(&mut cpu);
    }
    let mut env = match req.wgsl {
        None => VecEnv::Cpu(cpu),
        Some((device, max_binding)) => {
            let mut env = WgslEnv::new(&cfg, n, device, max_binding)?;
            // A scenario's start (and its first observation) is posed on the CPU reference.
            let (rows, out) = if req.scenario.is_some() {
                env.write_rows(cpu.rows());
                (cpu.rows().to_vec(), cpu.output().clone())
            } else {
                (env.read_rows(), env.read_output())
            };
            VecEnv::Wgsl(Box::new(env), Some(HostMirror { rows, out }))
        }
    };
    let p = env.params().clone();
    let nveh = p.nveh;
    let h = cfg.env.decision_interval;
    let mut baseline = Baseline::new(n, nveh);
    let mut live = vec![true; n];
    let mut recs: Vec<EpisodeRecord> = vec![EpisodeRecord::default(); n];
    let rec_n = req.record.min(n);
    let name = req
        .scenario
        .map_or("random".to_string(), |s| s.name.clone());
    let mut traces: Vec<Trace> = (0..rec_n)
        .map(|i| Trace {
            scenario: name.clone(),
            controller: ctl.kind().into(),
            target: env.rows()[i].target,
            obstacles: env.rows()[i]
                .obstacles
                .iter()
                .filter(|o| o[2] > 0.0)
                .copied()
                .collect(),
            arena: cfg.env.arena_size,
            ..Trace::default()
        })
        .collect();
    let progress = PROGRESS.load(std::sync::atomic::Ordering::Relaxed)
        && std::io::IsTerminal::is_terminal(&std::io::stderr());
    let mut shown = std::time::Instant::now();
    for k in 0..cfg.env.max_steps {
        if progress && shown.elapsed().as_secs_f64() > 0.2 {
            shown = std::time::Instant::now();
            let ended = live.iter().filter(|l| !**l).count();
            eprint!(
                "\r\x1b[2Keval: {name} | decision {k}/{} | {ended}/{n} episodes ended",
                cfg.env.max_steps
            );
        }
        if crate::interrupt::take() {
            return Err(InputError::interrupted(format!(
                "Ctrl-C during the evaluation ({n} episodes, at decision {k}); nothing was written"
            )));
        }
        let a = actions(ctl, &cfg, &p, &env, &mut baseline);
        // Before the step: traces, path and effort bookkeeping use the pre-step state.
        let before: Vec<[f32; 2]> = env
            .rows()
            .iter()
            .map(|r| [r.veh[0][0], r.veh[0][1]])
            .collect();
        for (i, tr) in traces.iter_mut().enumerate() {
            if live[i] {
                record_sample(tr, &p, &env, i, &a, h);
            }
        }
        // Each vehicle's previous rudder and this decision's inputs as they start.
        let started: Vec<(f32, f32, f32)> = (0..n * nveh)
            .map(|k| {
                let (i, v) = (k / nveh, k % nveh);
                let row = &env.rows()[i];
                let (x, c) = p.command(v, a[k * 2], a[k * 2 + 1], row);
                (row.prev_rudder[v], x, p.rudder_for(v, c, &row.veh[v]))
            })
            .collect();
        env.step_host(&a);
        let out = env.output();
        for i in 0..n {
            if !live[i] {
                continue;
            }
            let ended = out.terminated[i] || out.truncated[i];
            for v in 0..nveh {
                let (prev, x, d0) = started[i * nveh + v];
                // The rudder applied last in the decision; a turn-limited vehicle's rate loop
                // moves it at every integration step, and where the episode ended the reset has
                // cleared it, so the rudder the decision started with stands in (MODEL.md).
                let d = if p.turn_limit[v] > 0.0 && !ended {
                    env.rows()[i].prev_rudder[v]
                } else {
                    d0
                };
                recs[i].effort.0 +=
                    (x.abs() / p.limits.thrust[1] + d.abs() / p.limits.rudder_max) as f64;
                recs[i].effort.1 += 1;
                recs[i].rudder_change.0 += ((d - prev).abs() as f64).to_degrees();
                recs[i].rudder_change.1 += 1;
                if i < rec_n
                    && let Some(last) = traces[i].inputs.last_mut()
                {
                    last[v][1] = d.to_degrees();
                }
            }
        }
        for i in 0..n {
            if !live[i] {
                continue;
            }
            let r = &mut recs[i];
            if out.terminated[i] || out.truncated[i] {
                live[i] = false;
                r.events = out.events[i];
                r.length = out.episode_length[i];
                r.returns = (0..nveh)
                    .map(|v| (role_of(&cfg, v), out.episode_return[i * nveh + v]))
                    .collect();
                // The last step's displacement went with the reset: the path ends one decision
                // short (at most ~1 m).
                if i < rec_n {
                    traces[i].events = out.events[i];
                }
                continue;
            }
            let row = &env.rows()[i];
            let dx = row.veh[0][0] - before[i][0];
            let dy = row.veh[0][1] - before[i][1];
            r.path_m += ((dx * dx + dy * dy) as f64).sqrt();
            if row.t as f32 * h >= FORM_UP_S {
                for [d, a] in formation_errors(&p, row) {
                    r.formation.0 += (d as f64).powi(2);
                    r.formation.1 += (a as f64).powi(2);
                    r.formation.2 += 1;
                }
            }
        }
        if live.iter().all(|l| !l) {
            break;
        }
    }
    if progress {
        eprint!("\r\x1b[2K");
    }
    Ok((recs, traces))
}

fn actions(
    ctl: &mut Controller,
    cfg: &Config,
    p: &EnvParams,
    env: &VecEnv,
    baseline: &mut Baseline,
) -> Vec<f32> {
    let n = env.rows().len();
    let tensor = |dev: &Device| to_device(env.output().obs.clone(), n, p.obs_row, dev);
    match ctl {
        Controller::Td3(agents, dev) => {
            let which = cfg.train.eval_actor;
            host(act_roles(
                &|r, x| agents[r].act_as(which, x),
                cfg,
                p,
                &tensor(dev),
            ))
        }
        Controller::Policy(pol, dev) => {
            host(act_roles(&|r, x| pol.act(r, x), cfg, p, &tensor(dev)))
        }
        Controller::Baseline => baseline.act_rows(p, env.rows(), env.step_count()),
    }
}

fn record_sample(tr: &mut Trace, p: &EnvParams, env: &VecEnv, i: usize, a: &[f32], h: f32) {
    let row = &env.rows()[i];
    let nveh = p.nveh;
    tr.t.push(row.t as f32 * h);
    tr.veh.push(row.veh.clone());
    tr.nav_error.push(
        (0..nveh)
            .map(|v| {
                let m = own_measurement(p, row, v);
                [
                    m[0] - row.veh[v][0],
                    m[1] - row.veh[v][1],
                    wrap_pi(m[2] - row.veh[v][2]),
                ]
            })
            .collect(),
    );
    tr.inputs.push(
        (0..nveh)
            .map(|v| {
                let k = i * nveh + v;
                let (x, c) = p.command(v, a[k * 2], a[k * 2 + 1], row);
                [x, p.rudder_for(v, c, &row.veh[v]).to_degrees()]
            })
            .collect(),
    );
    tr.formation_error.push(formation_errors(p, row).collect());
}

/// `[d − d_desired m, wrapped λ − λ_desired deg]` of every follower (index v − 1), true poses.
fn formation_errors<'a>(
    p: &'a EnvParams,
    row: &'a RowState,
) -> impl Iterator<Item = [f32; 2]> + 'a {
    (1..p.nveh).map(move |v| {
        let l = row.veh[p.parent[v]];
        let (d, lam) = formation_geometry(l[0], l[1], l[2], row.veh[v][0], row.veh[v][1]);
        [
            d - p.desired_dist[v],
            wrap_pi(lam - p.desired_angle[v]).to_degrees(),
        ]
    })
}

/// A metric with its 95 % confidence interval (`[NaN, NaN]` where there is too little to say).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Estimate {
    /// The estimate.
    pub value: f64,
    /// Its 95 % interval `[lo, hi]`.
    pub ci95: [f64; 2],
}

impl From<(f64, [f64; 2])> for Estimate {
    fn from((value, ci95): (f64, [f64; 2])) -> Estimate {
        Estimate { value, ci95 }
    }
}

/// The published metrics of a set of episodes. In JSON (`--json`, `eval.json`) each estimate is
/// two keys, `<name>` and `<name>_ci95`, in this order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EvalMetrics {
    /// Episodes evaluated.
    pub episodes: u64,
    /// Leader reached the target without any collision.
    pub success_rate: Estimate,
    /// Any collision (obstacle or AUV).
    pub collision_rate: Estimate,
    /// Obstacle collisions.
    pub obstacle_collision_rate: Estimate,
    /// AUV–AUV collisions.
    pub auv_collision_rate: Estimate,
    /// Ended by the time limit.
    pub timeout_rate: Estimate,
    /// A vehicle left the arena.
    pub left_arena_rate: Estimate,
    /// RMS of `d_FL − d_desired` over followers and decisions after form-up, m.
    pub formation_dist_rmse_m: Estimate,
    /// RMS of the wrapped formation-angle error after form-up, degrees.
    pub formation_angle_rmse_deg: Estimate,
    /// Mean time for the leader to reach the target, successful episodes, s.
    pub mean_time_to_target_s: Estimate,
    /// Mean path length of the leader, successful episodes, m.
    pub mean_path_length_m: Estimate,
    /// Mean of `|X|/X_max + |δ|/δ_max` over vehicles and decisions.
    pub mean_control_effort: Estimate,
    /// Mean of `|δ_r(t) − δ_r(t−1)| / Δt` over vehicles and decisions, °/s.
    pub mean_rudder_rate_deg_s: Estimate,
    /// Mean return of the leader, left and right roles.
    pub mean_return: [f64; 3],
}

/// The estimates' JSON keys, value then interval, in output order.
pub const ESTIMATE_KEYS: [(&str, &str); 12] = [
    ("success_rate", "success_rate_ci95"),
    ("collision_rate", "collision_rate_ci95"),
    ("obstacle_collision_rate", "obstacle_collision_rate_ci95"),
    ("auv_collision_rate", "auv_collision_rate_ci95"),
    ("timeout_rate", "timeout_rate_ci95"),
    ("left_arena_rate", "left_arena_rate_ci95"),
    ("formation_dist_rmse_m", "formation_dist_rmse_m_ci95"),
    ("formation_angle_rmse_deg", "formation_angle_rmse_deg_ci95"),
    ("mean_time_to_target_s", "mean_time_to_target_s_ci95"),
    ("mean_path_length_m", "mean_path_length_m_ci95"),
    ("mean_control_effort", "mean_control_effort_ci95"),
    ("mean_rudder_rate_deg_s", "mean_rudder_rate_deg_s_ci95"),
];

impl EvalMetrics {
    /// The estimates in [`ESTIMATE_KEYS`] order.
    pub fn estimates(&self) -> [&Estimate; 12] {
        [
            &self.success_rate,
            &self.collision_rate,
            &self.obstacle_collision_rate,
            &self.auv_collision_rate,
            &self.timeout_rate,
            &self.left_arena_rate,
            &self.formation_dist_rmse_m,
            &self.formation_angle_rmse_deg,
            &self.mean_time_to_target_s,
            &self.mean_path_length_m,
            &self.mean_control_effort,
            &self.mean_rudder_rate_deg_s,
        ]
    }
}

impl EvalMetrics {
    /// Reads the metrics back from the JSON they serialise to (a `null` — a NaN written out —
    /// reads as NaN); `Err` names the first key missing or not a number.
    pub fn from_json(v: &serde_json::Value) -> Result<EvalMetrics, String> {
        let num = |x: &serde_json::Value| match x {
            serde_json::Value::Null => Some(f64::NAN),
            x => x.as_f64(),
        };
        let get = |key: &str| v.get(key).and_then(num).ok_or_else(|| key.to_string());
        let pair = |key: &str| -> Result<[f64; 2], String> {
            match v.get(key).and_then(|x| x.as_array()) {
                Some(a) if a.len() == 2 => Ok([num(&a[0]).ok_or(key)?, num(&a[1]).ok_or(key)?]),
                _ => Err(key.to_string()),
            }
        };
        let est = |k: usize| -> Result<Estimate, String> {
            let (name, ci) = ESTIMATE_KEYS[k];
            Ok(Estimate {
                value: get(name)?,
                ci95: pair(ci)?,
            })
        };
        let returns = match v.get("mean_return").and_then(|x| x.as_array()) {
            Some(a) if a.len() == 3 => {
                let r: Option<Vec<f64>> = a.iter().map(num).collect();
                let r = r.ok_or("mean_return")?;
                [r[0], r[1], r[2]]
            }
            _ => return Err("mean_return".into()),
        };
        Ok(EvalMetrics {
            episodes: v
                .get("episodes")
                .and_then(|x| x.as_u64())
                .ok_or("episodes")?,
            success_rate: est(0)?,
            collision_rate: est(1)?,
            obstacle_collision_rate: est(2)?,
            auv_collision_rate: est(3)?,
            timeout_rate: est(4)?,
            left_arena_rate: est(5)?,
            formation_dist_rmse_m: est(6)?,
            formation_angle_rmse_deg: est(7)?,
            mean_time_to_target_s: est(8)?,
            mean_path_length_m: est(9)?,
            mean_control_effort: est(10)?,
            mean_rudder_rate_deg_s: est(11)?,
            mean_return: returns,
        })
    }
}

impl Serialize for EvalMetrics {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("EvalMetrics", 2 + 2 * ESTIMATE_KEYS.len())?;
        st.serialize_field("episodes", &self.episodes)?;
        for ((name, ci_name), e) in ESTIMATE_KEYS.iter().zip(self.estimates()) {
            st.serialize_field(name, &e.value)?;
            st.serialize_field(ci_name, &e.ci95)?;
        }
        st.serialize_field("mean_return", &self.mean_return)?;
        st.end()
    }
}

/// Wilson score interval of `k` successes in `n` trials at 95 %.
pub fn wilson(k: u64, n: u64) -> [f64; 2] {
    if n == 0 {
        return [f64::NAN; 2];
    }
    let (z, nf) = (1.959964f64, n as f64);
    let p = k as f64 / nf;
    let den = 1.0 + z * z / nf;
    let c = (p + z * z / (2.0 * nf)) / den;
    let h = z / den * (p * (1.0 - p) / nf + z * z / (4.0 * nf * nf)).sqrt();
    [(c - h).max(0.0), (c + h).min(1.0)]
}

/// Mean and 95 % normal interval.
fn mean_ci(xs: &[f64]) -> (f64, [f64; 2]) {
    let n = xs.len();
    if n == 0 {
        return (f64::NAN, [f64::NAN; 2]);
    }
    let m = xs.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (m, [f64::NAN; 2]);
    }
    let var = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64;
    let h = 1.959964 * (var / n as f64).sqrt();
    (m, [m - h, m + h])
}

/// Pooled RMS of per-episode `(sum of squares, count)` and its bootstrap interval.
fn rms_ci(parts: &[(f64, u64)]) -> (f64, [f64; 2]) {
    let parts: Vec<(f64, u64)> = parts.iter().copied().filter(|p| p.1 > 0).collect();
    let pooled = |it: &mut dyn Iterator<Item = (f64, u64)>| {
        let (s, c) = it.fold((0.0, 0u64), |a, b| (a.0 + b.0, a.1 + b.1));
        if c > 0 {
            (s / c as f64).sqrt()
        } else {
            f64::NAN
        }
    };
    if parts.is_empty() {
        return (f64::NAN, [f64::NAN; 2]);
    }
    let est = pooled(&mut parts.iter().copied());
    if parts.len() < 2 {
        return (est, [f64::NAN; 2]);
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(0x5_40a1_u64);
    let mut boots: Vec<f64> = (0..1000)
        .map(|_| pooled(&mut (0..parts.len()).map(|_| parts[rng.random_range(0..parts.len())])))
        .collect();
    boots.sort_by(|a, b| a.total_cmp(b));
    (est, [boots[24], boots[974]])
}

/// Pools records into the published metrics (`h`: decision interval, s).
pub fn metrics(recs: &[EpisodeRecord], h: f32) -> EvalMetrics {
    let n = recs.len() as u64;
    let count = |f: &dyn Fn(&EpisodeRecord) -> bool| recs.iter().filter(|r| f(r)).count() as u64;
    let rate = |k: u64| if n > 0 { k as f64 / n as f64 } else { f64::NAN };
    let mut m = EvalMetrics {
        episodes: n,
        ..EvalMetrics::default()
    };
    let k = count(&|r| r.success());
    m.success_rate = (rate(k), wilson(k, n)).into();
    let k = count(&|r| r.collided());
    m.collision_rate = (rate(k), wilson(k, n)).into();
    let k = count(&|r| r.events & event::OBSTACLE_COLLISION != 0);
    m.obstacle_collision_rate = (rate(k), wilson(k, n)).into();
    let k = count(&|r| r.events & event::AUV_COLLISION != 0);
    m.auv_collision_rate = (rate(k), wilson(k, n)).into();
    let k = count(&|r| r.events & event::TIME_LIMIT != 0);
    m.timeout_rate = (rate(k), wilson(k, n)).into();
    let k = count(&|r| r.events & event::LEFT_ARENA != 0);
    m.left_arena_rate = (rate(k), wilson(k, n)).into();
    m.formation_dist_rmse_m = rms_ci(
        &recs
            .iter()
            .map(|r| (r.formation.0, r.formation.2))
            .collect::<Vec<_>>(),
    )
    .into();
    m.formation_angle_rmse_deg = rms_ci(
        &recs
            .iter()
            .map(|r| (r.formation.1, r.formation.2))
            .collect::<Vec<_>>(),
    )
    .into();
    let ok: Vec<&EpisodeRecord> = recs.iter().filter(|r| r.success()).collect();
    m.mean_time_to_target_s = mean_ci(
        &ok.iter()
            .map(|r| (r.length as f32 * h) as f64)
            .collect::<Vec<_>>(),
    )
    .into();
    m.mean_path_length_m = mean_ci(&ok.iter().map(|r| r.path_m).collect::<Vec<_>>()).into();
    m.mean_control_effort = mean_ci(
        &recs
            .iter()
            .filter(|r| r.effort.1 > 0)
            .map(|r| r.effort.0 / r.effort.1 as f64)
            .collect::<Vec<_>>(),
    )
    .into();
    m.mean_rudder_rate_deg_s = mean_ci(
        &recs
            .iter()
            .filter(|r| r.rudder_change.1 > 0)
            .map(|r| r.rudder_change.0 / r.rudder_change.1 as f64 / h as f64)
            .collect::<Vec<_>>(),
    )
    .into();
    let mut ret_n = [0u64; 3];
    for r in recs {
        for &(role, x) in &r.returns {
            m.mean_return[role] += x as f64;
            ret_n[role] += 1;
        }
    }
    for r in 0..ROLES.len() {
        m.mean_return[r] = if ret_n[r] > 0 {
            m.mean_return[r] / ret_n[r] as f64
        } else {
            f64::NAN
        };
    }
    m
}

/// Runs `episodes` deterministic episodes of `cfg`'s random distribution with the learners (the
/// end of `trainer train`).
pub fn evaluate(
    cfg: &Config,
    agents: &[Td3],
    device: &Device,
    episodes: usize,
    seed: u64,
) -> Result<EvalMetrics, InputError> {
    let req = Request {
        cfg,
        episodes,
        seed,
        scenario: None,
        record: 0,
        wgsl: None,
    };
    let (recs, _) = run(&req, &mut Controller::Td3(agents, device.clone()))?;
    Ok(metrics(&recs, cfg.env.decision_interval))
}

impl std::fmt::Display for EvalMetrics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.episodes == 0 {
            return write!(f, "eval over 0 episodes: no rates to report");
        }
        write!(
            f,
            "eval over {} episodes: success {:.1}% | collision {:.1}% (obstacle {:.1}%, AUV {:.1}%) | timeout {:.1}% | left arena {:.1}% | formation RMS {:.2} m, {:.1}° | return leader {:.1}, left {:.1}, right {:.1}",
            self.episodes,
            100.0 * self.success_rate.value,
            100.0 * self.collision_rate.value,
            100.0 * self.obstacle_collision_rate.value,
            100.0 * self.auv_collision_rate.value,
            100.0 * self.timeout_rate.value,
            100.0 * self.left_arena_rate.value,
            self.formation_dist_rmse_m.value,
            self.formation_angle_rmse_deg.value,
            self.mean_return[0],
            self.mean_return[1],
            self.mean_return[2]
        )
    }
}

impl EvalMetrics {
    /// A table for people: each metric with its interval.
    pub fn table(&self) -> String {
        // The unit of each estimate in `ESTIMATE_KEYS` order; rates print as percentages.
        const UNITS: [&str; 12] = ["%", "%", "%", "%", "%", "%", "m", "°", "s", "m", " ", "°/s"];
        let mut out = format!("  {:<26} {}\n", "episodes", self.episodes);
        for (((name, _), e), unit) in ESTIMATE_KEYS.iter().zip(self.estimates()).zip(UNITS) {
            let (x, c) = (e.value, e.ci95);
            let v = if unit == "%" {
                format!(
                    "{:6.2} %   [{:.2}, {:.2}]",
                    100.0 * x,
                    100.0 * c[0],
                    100.0 * c[1]
                )
            } else {
                format!("{x:8.3} {unit} [{:.3}, {:.3}]", c[0], c[1])
            };
            out.push_str(&format!("  {name:<26} {v}\n"));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    /// `train.eval_episodes = 0` (no final evaluation) prints a line without NaN rates.
    #[test]
    fn an_evaluation_of_no_episodes_prints_no_nan_rates() {
        let line = super::metrics(&[], 0.5).to_string();
        assert!(line.starts_with("eval over 0 episodes"), "{line}");
        assert!(!line.contains("NaN"), "{line}");
    }
}

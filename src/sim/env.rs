//! The CPU reference of the batched formation environment: N formations stepped together,
//! optionally on several threads, with same-step auto-reset.
//!
//! This is the oracle for the WGSL kernels and the environment of the CPU training path. One
//! decision (`step`) is: map actions to inputs → `substeps` RK4 steps of every vehicle (with the
//! current), each followed by a history push and the event checks (target, collisions, arena) →
//! disturbance updates → reward terms from the true state → termination/truncation → observations
//! from the measured, delayed states → auto-reset of ended rows, whose last observation is kept in
//! `final_obs`.
//!
//! All randomness comes from [`crate::sim::rng`] keyed by `(seed, env row, step, stream)`, so rows are
//! independent of thread count and of each other. Static data live in [`EnvParams`], per-row state
//! in [`RowState`] (gymnax's `EnvParams` / `EnvState` split).

use std::f32::consts::{FRAC_PI_2, PI};

use rayon::prelude::*;

use crate::config::{Approach, Config, ObsPart};
use crate::error::InputError;
use crate::sim::geometry::{
    MAX_SLOTS, SonarSlot, circumcircle, formation_geometry, relative_bearing, sense, wrap_pi,
};
use crate::sim::reward::{
    NUM_TERMS, avoid_penalty, formation_terms, rudder_change, slot_speed_excess, term, total_reward,
};
use crate::sim::rng::{Key, Stream, normal, uniform_range, uniform01};
use crate::sim::vehicle::{
    ActuatorLimits, Plant, VehicleState, rate_loop_rudder, rk4_step, steady_speeds,
};

/// Bits of `StepOutput::events`: what happened to a row during the step.
pub mod event {
    /// The leader's centre entered the target circle.
    pub const REACHED: u32 = 1;
    /// A shell overlapped an obstacle.
    pub const OBSTACLE_COLLISION: u32 = 2;
    /// Two shells overlapped.
    pub const AUV_COLLISION: u32 = 4;
    /// A vehicle left the arena.
    pub const LEFT_ARENA: u32 = 8;
    /// The episode hit its time limit (truncation).
    pub const TIME_LIMIT: u32 = 16;
    /// A vehicle's state became NaN or infinite; the row is terminated and reset, and callers
    /// must stop with an error naming the row (see `rollout::run`).
    pub const NONFINITE: u32 = 32;
}

/// Sub-ranges of the reset stream's draw indices (`purpose << 16 | local`).
pub(crate) mod reset_index {
    pub const TARGET: u32 = 0;
    pub const START: u32 = 1 << 16;
    pub const OBSTACLE: u32 = 2 << 16;
    pub const CURRENT: u32 = 3 << 16;
    pub const NAV: u32 = 4 << 16;
    /// The episode's obstacle count (`LAYOUT`) and each obstacle's cluster draw (`LAYOUT + 1 + j`).
    pub const LAYOUT: u32 = 5 << 16;
    /// Whether the episode's followers start displaced (`env.displaced_fraction`).
    pub const DISPLACED: u32 = 6 << 16;
}

/// Below this many rows `step` runs inline even with a pool (measured: waking a 2-thread pool
/// costs more than stepping 64 formations; see BENCHMARKS.md).
pub const PARALLEL_MIN_ROWS: usize = 128;

/// Most worker threads a batch may ask for (`trainer rollout --threads`).
pub const MAX_THREADS: usize = 256;

/// Placement attempts per obstacle before it is left out of the episode.
pub const OBSTACLE_TRIES: u32 = 32;

/// Static parameters of a batch: everything that does not change during a run.
#[derive(Clone, Debug)]
pub struct EnvParams {
    /// The resolved configuration.
    pub cfg: Config,
    /// The vehicle model with its inverse mass matrix.
    pub plant: Plant,
    /// Thrust and rudder limits.
    pub limits: ActuatorLimits,
    /// RK4 steps per decision.
    pub substeps: u32,
    /// Depth of the state history in integration steps (1 without delay).
    pub ring_len: usize,
    /// Number of vehicles.
    pub nveh: usize,
    /// The vehicle each vehicle follows (`parent[0] = 0` for the leader).
    pub parent: Vec<usize>,
    /// Desired distance to the parent, m (0 for the leader).
    pub desired_dist: Vec<f32>,
    /// Signed desired formation angle, rad (0 for the leader).
    pub desired_angle: Vec<f32>,
    /// Observation length of each vehicle.
    pub obs_dim: Vec<usize>,
    /// Offset of each vehicle's observation within a row of `obs`.
    pub obs_offset: Vec<usize>,
    /// Sum of `obs_dim`.
    pub obs_row: usize,
    /// One-decision correlation `φ = exp(−h / T)` of the current's Gauss–Markov processes.
    pub cur_phi: f32,
    /// One-decision correlation of the navigation errors.
    pub nav_phi: f32,
    /// `F(max)` of the Rayleigh delay law (its mode as σ), the truncation's share of the mass.
    pub delay_fmax: f32,
    /// Whether new episodes get obstacles (false during the first phase of a curriculum, paper
    /// §5.3: formation keeping first, obstacles later). Set with `set_obstacles_active`.
    pub obstacles_active: bool,
    /// A follower's steady speed range, m/s (`vehicle::steady_speeds`; `reward.slot_speed`).
    pub slot_speeds: [f32; 2],
    /// Each vehicle's turn limit, rad/s (`env.leader_turn_limit` for a vehicle with followers,
    /// 0 for the others and without the key): above 0 its rudder action is a yaw-rate command.
    pub turn_limit: Vec<f32>,
    /// Each vehicle's limit with an obstacle's surface at it, rad/s (`env.leader_turn_limit_near`
    /// for a vehicle with a turn limit, else 0: no opening).
    pub turn_near: Vec<f32>,
    /// Surface distance, m, at which the limit starts to open (`env.leader_turn_near_range`).
    pub turn_near_range: f32,
}

impl EnvParams {
    /// Derives the static parameters from a validated configuration.
    pub fn new(cfg: &Config) -> Result<Self, InputError> {
        cfg.validate()
            .map_err(|(k, m)| InputError::new(format!("config: key `{k}`: {m}")))?;
        let plant = Plant::new(
            cfg.vehicle
                .preset
                .coefficients(cfg.vehicle.x_g, cfg.vehicle.y_g),
        );
        let substeps = (cfg.env.decision_interval / cfg.vehicle.dt).round() as u32;
        let ring_len = if cfg.delay.enabled {
            (cfg.delay.max / cfg.vehicle.dt).ceil() as usize + 1
        } else {
            1
        };
        let nveh = cfg.num_vehicles();
        let mut parent = vec![0];
        let mut desired_dist = vec![0.0];
        let mut desired_angle = vec![0.0];
        for f in &cfg.formation.followers {
            parent.push(f.leader as usize);
            desired_dist.push(f.distance);
            desired_angle.push(f.desired_angle());
        }
        let obs_dim: Vec<usize> = (0..nveh).map(|v| obs_dim(cfg, v)).collect();
        let mut obs_offset = Vec::with_capacity(nveh);
        let mut acc = 0;
        for d in &obs_dim {
            obs_offset.push(acc);
            acc += d;
        }
        let turn_limit: Vec<f32> = (0..nveh)
            .map(|v| {
                if (1..nveh).any(|w| parent[w] == v) {
                    cfg.env.leader_turn_limit.to_radians()
                } else {
                    0.0
                }
            })
            .collect();
        // Only a turn-limited vehicle's limit opens near obstacles.
        let turn_near = turn_limit
            .iter()
            .map(|&l| {
                if l > 0.0 {
                    cfg.env.leader_turn_limit_near.to_radians()
                } else {
                    0.0
                }
            })
            .collect();
        Ok(EnvParams {
            cfg: cfg.clone(),
            plant,
            limits: ActuatorLimits::default(),
            substeps,
            ring_len,
            nveh,
            desired_dist,
            desired_angle,
            obs_dim,
            obs_offset,
            obs_row: acc,
            cur_phi: (-cfg.env.decision_interval / cfg.current.time_constant).exp(),
            nav_phi: (-cfg.env.decision_interval / cfg.nav_error.time_constant).exp(),
            delay_fmax: {
                let (max, sigma) = (cfg.delay.max, cfg.delay.mode);
                1.0 - (-(max * max) / (2.0 * sigma * sigma)).exp()
            },
            obstacles_active: true,
            slot_speeds: steady_speeds(&plant, &ActuatorLimits::default(), cfg.vehicle.dt),
            turn_limit,
            turn_near,
            turn_near_range: cfg.env.leader_turn_near_range,
            parent,
        })
    }

    /// Vehicle `v`'s command for one decision from its normalised action in row `row` as the
    /// decision starts: `(X_prop N, c)`, where `c` is the rudder, rad, or for a turn-limited
    /// vehicle the yaw rate its rate loop holds, rad/s (`−a_δ · limit`, so that a positive action
    /// turns clockwise either way; the limit from [`EnvParams::limit_at`]). Twin: `command`.
    #[inline]
    pub fn command(&self, v: usize, a_thrust: f32, a_rudder: f32, row: &RowState) -> (f32, f32) {
        let (x, d) = self.limits.action_to_inputs(a_thrust, a_rudder);
        let limit = self.limit_at(v, row);
        if limit > 0.0 {
            (x, -limit * a_rudder.clamp(-1.0, 1.0))
        } else {
            (x, d)
        }
    }

    /// Vehicle `v`'s turn limit in `row`, rad/s: `env.leader_turn_limit`, opened towards
    /// `env.leader_turn_limit_near` as the nearest active obstacle's surface comes within
    /// `env.leader_turn_near_range` of the vehicle's true position, linearly in that distance
    /// (the whole opening at the surface). 0 for a vehicle without a limit. Twin: `limit_at`.
    #[inline]
    pub fn limit_at(&self, v: usize, row: &RowState) -> f32 {
        let (limit, near) = (self.turn_limit[v], self.turn_near[v]);
        if near <= limit {
            return limit;
        }
        let (x, y) = (row.veh[v][0], row.veh[v][1]);
        let gap = row
            .obstacles
            .iter()
            .filter(|o| o[2] > 0.0)
            .map(|o| ((o[0] - x) * (o[0] - x) + (o[1] - y) * (o[1] - y)).sqrt() - o[2])
            .fold(f32::INFINITY, f32::min);
        let w = (1.0 - gap / self.turn_near_range).clamp(0.0, 1.0);
        limit + (near - limit) * w
    }

    /// The rudder, rad, that vehicle `v`'s command `c` (from [`EnvParams::command`]) asks for in
    /// state `s`: `c` itself, or the rate loop's rudder for a turn-limited vehicle. Twin:
    /// `rudder_for`.
    #[inline]
    pub fn rudder_for(&self, v: usize, c: f32, s: &VehicleState) -> f32 {
        if self.turn_limit[v] > 0.0 {
            rate_loop_rudder(c, s[5], self.limits.rudder_max)
        } else {
            c
        }
    }

    fn slots(&self) -> usize {
        self.cfg.env.obstacle_slots as usize
    }
}

/// The environment's need for `n` rows, under the name of the key (or flag) that sets `n`.
pub fn memory_need(cfg: &Config, n: usize, key: &'static str) -> crate::memory::Need {
    crate::memory::Need {
        key,
        what: "environments",
        bytes: env_bytes(cfg, n),
    }
}

/// Bytes of `n` environment rows on the CPU reference: the rows' state (the delay history
/// included), the step outputs, and the copies the loops around it hold; doubled for allocator
/// slack.
fn env_bytes(cfg: &Config, n: usize) -> f64 {
    let nveh = cfg.num_vehicles() as f64;
    let obs_row: usize = (0..cfg.num_vehicles())
        .map(|v| crate::sim::env::obs_dim(cfg, v))
        .sum();
    let ring = if cfg.delay.enabled {
        (cfg.delay.max / cfg.vehicle.dt).ceil() as f64 + 1.0
    } else {
        1.0
    };
    let row = nveh * (24.0 + 12.0 + 4.0 + 4.0 + 8.0)
        + ring * nveh * 24.0
        + cfg.obstacles.count.max(crate::config::MAX_OBSTACLES as u32) as f64 * 12.0
        + 256.0;
    let output = obs_row as f64 * 8.0 + nveh * (8.0 + NUM_TERMS as f64 * 4.0) + 16.0;
    // Observations, actions and noise as the loops hold them (tensors, traces, records).
    let around = obs_row as f64 * 16.0 + nveh * 2.0 * 4.0 * 4.0 + 256.0;
    2.0 * n as f64 * (row + output + around)
}

/// Observation length of vehicle `v` (0 = leader) under `cfg`.
pub fn obs_dim(cfg: &Config, v: usize) -> usize {
    let k = cfg.env.obstacle_slots as usize;
    let bearings = if cfg.has_part(ObsPart::ObstacleBearings) {
        2 * k
    } else {
        0
    };
    let fence = 3 * usize::from(cfg.has_part(ObsPart::Geofence));
    let near = 3 * usize::from(cfg.has_part(ObsPart::Neighbours));
    let relayed = 3 * usize::from(
        v > 0 && cfg.approach == Approach::LeaderSenses && cfg.has_part(ObsPart::RelayedObstacle),
    );
    let parent_rate = usize::from(v > 0 && cfg.has_part(ObsPart::ParentRate));
    let followers = if v == 0 && cfg.has_part(ObsPart::Followers) {
        2 * cfg
            .formation
            .followers
            .iter()
            .filter(|f| f.leader == 0)
            .count()
    } else {
        0
    };
    let own_rudder = usize::from(cfg.has_part(ObsPart::OwnRudder));
    fence
        + near
        + relayed
        + parent_rate
        + followers
        + own_rudder
        + if v == 0 {
            let circle =
                cfg.approach == Approach::LeaderSenses && cfg.has_part(ObsPart::Circumcircle);
            4 + k + bearings + if circle { 3 } else { 0 }
        } else {
            let senses = cfg.approach == Approach::AllSense;
            6 + if senses { k + bearings } else { 0 }
                + if cfg.has_part(ObsPart::OwnRates) {
                    2
                } else {
                    0
                }
                + usize::from(cfg.has_part(ObsPart::HeadingDifference))
        }
}

/// Dynamic state of one formation (one row of the batch).
#[derive(Clone, Debug, PartialEq)]
pub struct RowState {
    /// True state of each vehicle.
    pub veh: Vec<VehicleState>,
    /// Navigation error `[e_x, e_y, e_ψ]` of each vehicle (zero when disabled).
    pub nav: Vec<[f32; 3]>,
    /// Measured states, `ring[slot · nveh + v]`; `head` is the newest slot.
    pub ring: Vec<VehicleState>,
    /// Newest slot of `ring`.
    pub head: usize,
    /// Target centre.
    pub target: [f32; 2],
    /// Obstacles `[x, y, radius]`; radius 0 = absent this episode.
    pub obstacles: Vec<[f32; 3]>,
    /// Current speed, m/s, direction, rad, and 1 where this episode has a current (0: still
    /// water all episode, `current.fraction`).
    pub current: [f32; 3],
    /// Decisions taken in this episode.
    pub t: u32,
    /// Undiscounted return of each vehicle so far in this episode.
    pub ep_return: Vec<f32>,
    /// Each vehicle's rudder command at its previous decision, rad (0 at an episode's start: the
    /// rudder starts centred); the rudder-change term's reference.
    pub prev_rudder: Vec<f32>,
}

/// What one batched step returns; row-major, `n` rows.
#[derive(Clone, Debug, Default)]
pub struct StepOutput {
    /// Observations for the next decision (after auto-reset), `n × obs_row`.
    pub obs: Vec<f32>,
    /// Observations of the state this step reached, before any reset, `n × obs_row`
    /// (equal to `obs` for rows that did not end).
    pub final_obs: Vec<f32>,
    /// Reward of each vehicle, `n × nveh`.
    pub reward: Vec<f32>,
    /// Unweighted reward terms, `n × nveh × NUM_TERMS`.
    pub terms: Vec<f32>,
    /// Episode ended by target, collision (if configured) or leaving the arena.
    pub terminated: Vec<bool>,
    /// Episode ended by the time limit only.
    pub truncated: Vec<bool>,
    /// [`event`] bits of this step.
    pub events: Vec<u32>,
    /// Return of the episode that ended this step, `n × nveh` (0 where none ended).
    pub episode_return: Vec<f32>,
    /// Length in decisions of the episode that ended this step (0 where none ended).
    pub episode_length: Vec<u32>,
}

impl StepOutput {
    fn new(n: usize, p: &EnvParams) -> Self {
        StepOutput {
            obs: vec![0.0; n * p.obs_row],
            final_obs: vec![0.0; n * p.obs_row],
            reward: vec![0.0; n * p.nveh],
            terms: vec![0.0; n * p.nveh * NUM_TERMS],
            terminated: vec![false; n],
            truncated: vec![false; n],
            events: vec![0; n],
            episode_return: vec![0.0; n * p.nveh],
            episode_length: vec![0; n],
        }
    }

    /// Observation of vehicle `v` in row `i`.
    pub fn obs_of<'a>(&'a self, p: &EnvParams, i: usize, v: usize) -> &'a [f32] {
        let o = i * p.obs_row + p.obs_offset[v];
        &self.obs[o..o + p.obs_dim[v]]
    }
}

/// N formations stepped together.
pub struct BatchedEnv {
    params: EnvParams,
    rows: Vec<RowState>,
    out: StepOutput,
    step: u32,
    /// Worker pool; `None` runs every row on the calling thread.
    pool: Option<rayon::ThreadPool>,
}

impl BatchedEnv {
    /// `n` formations under `cfg`, on `threads` worker threads (0 = one per core, 1 = the calling
    /// thread only), reset with step key 0.
    pub fn new(cfg: &Config, n: usize, threads: usize) -> Result<Self, InputError> {
        let params = EnvParams::new(cfg)?;
        if threads > MAX_THREADS {
            return Err(InputError::new(format!(
                "threads: must be in [0, {MAX_THREADS}] (0 = one per core; got {threads})"
            )));
        }
        crate::memory::check(
            &[memory_need(cfg, n, "envs")],
            crate::memory::available()?,
            "config",
        )?;
        let pool = match threads {
            1 => None,
            _ => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| InputError::new(format!("cannot start {threads} threads: {e}")))?,
            ),
        };
        let rows = vec![empty_row(&params); n];
        let out = StepOutput::new(n, &params);
        let mut env = BatchedEnv {
            params,
            rows,
            out,
            step: 0,
            pool,
        };
        env.reset_all();
        Ok(env)
    }

    /// Resets every row with step key 0 and writes its observation.
    pub fn reset_all(&mut self) {
        self.step = 0;
        self.reobserve(|p, key, row| reset_row(p, key, row));
    }

    /// Applies `f` to every row (with its step key), writes each row's observation, and makes
    /// `final_obs` equal to it (no episode ended).
    fn reobserve(&mut self, f: impl Fn(&EnvParams, Key, &mut RowState) + Sync + Send) {
        let (p, k) = (&self.params, self.step);
        for_each_row(
            &self.pool,
            &mut self.rows,
            &mut self.out.obs,
            p.obs_row,
            |i, row, obs| {
                let key = Key::new(p.cfg.seed, i as u32, k);
                f(p, key, row);
                observe(p, key, row, obs);
            },
        );
        self.out.final_obs.copy_from_slice(&self.out.obs);
    }

    /// One decision for every row. `actions` is `n × nveh × 2` in `[-1, 1]` (clamped): thrust, rudder.
    pub fn step(&mut self, actions: &[f32]) -> &StepOutput {
        let p = &self.params;
        let (n, nveh) = (self.rows.len(), p.nveh);
        assert_eq!(actions.len(), n * nveh * 2, "actions must be n × nveh × 2");
        self.step += 1;
        let k = self.step;
        let o = &mut self.out;
        let Some(pool) = self.pool.as_ref().filter(|_| n >= PARALLEL_MIN_ROWS) else {
            // One thread, or too few rows to pay for waking the pool: run inline.
            let (r, t) = (p.obs_row, NUM_TERMS);
            for (i, row) in self.rows.iter_mut().enumerate() {
                let out = RowOut {
                    obs: &mut o.obs[i * r..(i + 1) * r],
                    final_obs: &mut o.final_obs[i * r..(i + 1) * r],
                    reward: &mut o.reward[i * nveh..(i + 1) * nveh],
                    terms: &mut o.terms[i * nveh * t..(i + 1) * nveh * t],
                    episode_return: &mut o.episode_return[i * nveh..(i + 1) * nveh],
                };
                let act = &actions[i * nveh * 2..(i + 1) * nveh * 2];
                (
                    o.terminated[i],
                    o.truncated[i],
                    o.events[i],
                    o.episode_length[i],
                ) = step_row(p, Key::new(p.cfg.seed, i as u32, k), row, act, out);
            }
            return &self.out;
        };
        let rows = (
            &mut self.rows[..],
            actions.par_chunks(nveh * 2),
            o.obs.par_chunks_mut(p.obs_row),
            o.final_obs.par_chunks_mut(p.obs_row),
            o.reward.par_chunks_mut(nveh),
            o.terms.par_chunks_mut(nveh * NUM_TERMS),
            o.episode_return.par_chunks_mut(nveh),
            &mut o.terminated[..],
            &mut o.truncated[..],
            &mut o.events[..],
            &mut o.episode_length[..],
        );
        pool.install(|| {
            rows.into_par_iter().enumerate().with_min_len(16).for_each(
                |(
                    i,
                    (row, act, obs, final_obs, reward, terms, episode_return, term, trunc, ev, len),
                )| {
                    let out = RowOut {
                        obs,
                        final_obs,
                        reward,
                        terms,
                        episode_return,
                    };
                    (*term, *trunc, *ev, *len) =
                        step_row(p, Key::new(p.cfg.seed, i as u32, k), row, act, out);
                },
            )
        });
        &self.out
    }

    /// The output of the last step (or of the reset).
    pub fn output(&self) -> &StepOutput {
        &self.out
    }

    /// Static parameters.
    pub fn params(&self) -> &EnvParams {
        &self.params
    }

    /// Per-row dynamic state (for evaluation and plots).
    pub fn rows(&self) -> &[RowState] {
        &self.rows
    }

    /// Mutable per-row state, for named scenarios and tests that pose a situation by hand. Call
    /// [`BatchedEnv::refresh_obs`] afterwards if the next decision must see the change.
    pub fn rows_mut(&mut self) -> &mut [RowState] {
        &mut self.rows
    }

    /// Recomputes every row's observation from its state (after `rows_mut` edits); the history
    /// is refilled with the current measured states, as at a reset.
    pub fn refresh_obs(&mut self) {
        self.reobserve(|p, _, row| fill_history(p, row));
    }

    /// Turns obstacles on or off for episodes that start from now on (a curriculum's phases).
    pub fn set_obstacles_active(&mut self, on: bool) {
        self.params.obstacles_active = on;
    }

    /// Sets `reward.formation_share` from the next decision on (`train.formation_share_ramp`).
    pub fn set_formation_share(&mut self, share: f32) {
        self.params.cfg.reward.formation_share = share;
    }

    /// Sets `reward.slot_speed` from the next decision on (`train.slot_speed_ramp`).
    pub fn set_slot_speed(&mut self, gain: f32) {
        self.params.cfg.reward.slot_speed = gain;
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether the batch has no rows.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Steps taken since the last `reset_all`.
    pub fn step_count(&self) -> u32 {
        self.step
    }
}

/// Runs `f(row index, row, its observation slice)` over all rows, on the pool or inline.
fn for_each_row(
    pool: &Option<rayon::ThreadPool>,
    rows: &mut [RowState],
    obs: &mut [f32],
    obs_row: usize,
    f: impl Fn(usize, &mut RowState, &mut [f32]) + Sync + Send,
) {
    match pool {
        None => rows
            .iter_mut()
            .zip(obs.chunks_mut(obs_row))
            .enumerate()
            .for_each(|(i, (r, o))| f(i, r, o)),
        Some(pool) => pool.install(|| {
            rows.par_iter_mut()
                .zip(obs.par_chunks_mut(obs_row))
                .enumerate()
                .for_each(|(i, (r, o))| f(i, r, o))
        }),
    }
}

struct RowOut<'a> {
    obs: &'a mut [f32],
    final_obs: &'a mut [f32],
    reward: &'a mut [f32],
    terms: &'a mut [f32],
    episode_return: &'a mut [f32],
}

fn empty_row(p: &EnvParams) -> RowState {
    RowState {
        veh: vec![[0.0; 6]; p.nveh],
        nav: vec![[0.0; 3]; p.nveh],
        ring: vec![[0.0; 6]; p.ring_len * p.nveh],
        head: 0,
        target: [0.0; 2],
        obstacles: vec![[0.0; 3]; p.cfg.obstacles.count as usize],
        current: [0.0; 3],
        t: 0,
        ep_return: vec![0.0; p.nveh],
        prev_rudder: vec![0.0; p.nveh],
    }
}

/// Starts a new episode in `row`: target, start poses, obstacles, disturbance states, history.
/// Twin: `reset_row`.
pub fn reset_row(p: &EnvParams, key: Key, row: &mut RowState) {
    let cfg = &p.cfg;
    let size = cfg.env.arena_size;
    let s = Stream::Reset;
    // Target: a uniform point on the arena boundary.
    let perim = 4.0 * size * uniform01(key, s, reset_index::TARGET);
    let side = (perim / size).floor().min(3.0);
    let along = perim - side * size;
    row.target = match side as u32 {
        0 => [along, 0.0],
        1 => [size, along],
        2 => [size - along, size],
        _ => [0.0, size - along],
    };
    // Start poses, at rest.
    let heading;
    if cfg.env.randomize_start {
        let lo = 0.4 * size;
        let hi = 0.6 * size;
        let lx = uniform_range(key, s, reset_index::START, lo, hi);
        let ly = uniform_range(key, s, reset_index::START + 1, lo, hi);
        heading = uniform_range(key, s, reset_index::START + 2, -PI, PI);
        row.veh[0] = [lx, ly, heading, 0.0, 0.0, 0.0];
        // A fraction of the episodes start the followers farther from their slots; drawn whatever
        // the fraction, like the current's draw.
        let displaced = uniform01(key, s, reset_index::DISPLACED) < cfg.env.displaced_fraction;
        let j = if displaced {
            cfg.env.displaced_jitter
        } else {
            cfg.env.start_jitter
        };
        for v in 1..p.nveh {
            let par = row.veh[p.parent[v]];
            let bearing = heading + p.desired_angle[v];
            let jx = uniform_range(key, s, reset_index::START + 2 * v as u32 + 1, -j, j);
            let jy = uniform_range(key, s, reset_index::START + 2 * v as u32 + 2, -j, j);
            let x = par[0] + p.desired_dist[v] * bearing.cos() + jx;
            let y = par[1] + p.desired_dist[v] * bearing.sin() + jy;
            row.veh[v] = [x, y, heading, 0.0, 0.0, 0.0];
        }
    } else {
        heading = wrap_pi(cfg.formation.start_heading_deg.to_radians());
        let f = &cfg.formation;
        row.veh[0] = [f.leader_start[0], f.leader_start[1], heading, 0.0, 0.0, 0.0];
        for (v, fc) in f.followers.iter().enumerate() {
            row.veh[v + 1] = [fc.start[0], fc.start[1], heading, 0.0, 0.0, 0.0];
        }
    }
    place_obstacles(p, key, row);
    // Disturbance states.
    let c = &cfg.current;
    // Drawn whatever the fraction, so a fraction of 1 keeps the draws of every other episode.
    let has_current = c.enabled && uniform01(key, s, reset_index::CURRENT + 2) < c.fraction;
    row.current = if has_current {
        let dir = [
            c.direction_range_deg[0].to_radians(),
            c.direction_range_deg[1].to_radians(),
        ];
        [
            uniform_range(
                key,
                s,
                reset_index::CURRENT,
                c.speed_range[0],
                c.speed_range[1],
            ),
            uniform_range(key, s, reset_index::CURRENT + 1, dir[0], dir[1]),
            1.0,
        ]
    } else {
        [0.0; 3]
    };
    let ne = &cfg.nav_error;
    for v in 0..p.nveh {
        row.nav[v] = if ne.enabled {
            let i = reset_index::NAV + 3 * v as u32;
            [
                ne.sigma_xy * normal(key, s, i),
                ne.sigma_xy * normal(key, s, i + 1),
                ne.sigma_psi_deg.to_radians() * normal(key, s, i + 2),
            ]
        } else {
            [0.0; 3]
        };
    }
    fill_history(p, row);
    row.t = 0;
    row.ep_return.fill(0.0);
    row.prev_rudder.fill(0.0);
}

/// Draws this episode's obstacles by rejection: `on_path` of them near the line from the leader's
/// start to the target, the rest anywhere, or (with chance `cluster_fraction`) beside the obstacle
/// before them with a gap in `cluster_gap`; none within `clearance` of a start pose or the target.
/// The episode has a count drawn from `[count_min, count]`; the obstacles past it, and one that
/// finds no place in [`OBSTACLE_TRIES`] attempts, are absent (radius 0). Twin: `place_obstacles`.
fn place_obstacles(p: &EnvParams, key: Key, row: &mut RowState) {
    let o = &p.cfg.obstacles;
    let size = p.cfg.env.arena_size;
    let s = Stream::Reset;
    let (lx, ly) = (row.veh[0][0], row.veh[0][1]);
    let (tx, ty) = (row.target[0], row.target[1]);
    let len = ((tx - lx) * (tx - lx) + (ty - ly) * (ty - ly))
        .sqrt()
        .max(1e-3);
    let (ex, ey) = ((tx - lx) / len, (ty - ly) / len);
    let lo = o.min_count();
    // Uniform over lo..=count (clamped: u · span may round up to span in f32).
    let count = if lo < o.count {
        let span = (o.count - lo + 1) as f32;
        lo + ((uniform01(key, s, reset_index::LAYOUT) * span) as u32).min(o.count - lo)
    } else {
        o.count
    };
    for j in 0..o.count {
        let mut placed = [0.0f32; 3];
        // No tries while obstacles are off, or past this episode's count: those stay absent.
        let tries = if p.obstacles_active && j < count {
            OBSTACLE_TRIES
        } else {
            0
        };
        // Beside the previous obstacle, if it was placed.
        let prev = if j > 0 {
            row.obstacles[j as usize - 1]
        } else {
            [0.0; 3]
        };
        let cluster = j >= o.on_path
            && prev[2] > 0.0
            && uniform01(key, s, reset_index::LAYOUT + 1 + j) < o.cluster_fraction;
        for t in 0..tries {
            let i = reset_index::OBSTACLE + (j * OBSTACLE_TRIES + t) * 4;
            let r = uniform_range(key, s, i, o.radius_min, o.radius_max);
            let (x, y) = if cluster {
                let a = uniform_range(key, s, i + 1, -PI, PI);
                let d =
                    prev[2] + r + uniform_range(key, s, i + 2, o.cluster_gap[0], o.cluster_gap[1]);
                (prev[0] + d * a.cos(), prev[1] + d * a.sin())
            } else if j < o.on_path {
                let along = uniform_range(key, s, i + 1, 0.25, 0.85) * len;
                let lat = uniform_range(key, s, i + 2, -o.path_lateral, o.path_lateral);
                (lx + ex * along - ey * lat, ly + ey * along + ex * lat)
            } else {
                (
                    uniform_range(key, s, i + 1, r, size - r),
                    uniform_range(key, s, i + 2, r, size - r),
                )
            };
            let clear = |px: f32, py: f32, margin: f32| {
                let d = ((x - px) * (x - px) + (y - py) * (y - py)).sqrt();
                d >= r + margin + o.clearance
            };
            // Clustered ones stay inside the arena as the uniform ones do.
            let inside = x >= r && x <= size - r && y >= r && y <= size - r;
            let mut ok = (!cluster || inside) && clear(tx, ty, p.cfg.env.target_radius);
            for v in 0..p.nveh {
                ok &= clear(row.veh[v][0], row.veh[v][1], p.cfg.env.shell_radius);
            }
            if ok {
                placed = [x, y, r];
                break;
            }
        }
        row.obstacles[j as usize] = placed;
    }
}

/// Fills the history as if every vehicle had always been where it is now. Twin: `fill_history`.
fn fill_history(p: &EnvParams, row: &mut RowState) {
    row.head = 0;
    for slot in 0..p.ring_len {
        for v in 0..p.nveh {
            row.ring[slot * p.nveh + v] = measured(&row.veh[v], &row.nav[v]);
        }
    }
}

/// True state plus navigation error on x, y, ψ. Twin: `measured`.
#[inline]
fn measured(s: &VehicleState, e: &[f32; 3]) -> VehicleState {
    [s[0] + e[0], s[1] + e[1], s[2] + e[2], s[3], s[4], s[5]]
}

/// One decision of one row. Returns `(terminated, truncated, events, episode_length)`.
/// Twin: `step_row` (the body of the step kernel).
fn step_row(
    p: &EnvParams,
    key: Key,
    row: &mut RowState,
    act: &[f32],
    out: RowOut,
) -> (bool, bool, u32, u32) {
    let cfg = &p.cfg;
    let nveh = p.nveh;
    let dt = cfg.vehicle.dt;
    // Thrust and rudder commands; `inputs` holds the rudder applied last (the rate loop's, for a
    // turn-limited vehicle, changes at every integration step).
    let mut commands = [(0.0f32, 0.0f32); crate::config::MAX_VEHICLES];
    let mut inputs = [(0.0f32, 0.0f32); crate::config::MAX_VEHICLES];
    for v in 0..nveh {
        commands[v] = p.command(v, act[2 * v], act[2 * v + 1], row);
        inputs[v] = commands[v];
    }
    let (vc, bc) = (row.current[0], row.current[1]);
    let ends_on_collision = cfg.env.collision_ends_episode;
    let mut events = 0u32;
    let mut failed = 0u32; // bit v: vehicle v collided or left the arena
    for _ in 0..p.substeps {
        for v in 0..nveh {
            inputs[v].1 = p.rudder_for(v, commands[v].1, &row.veh[v]);
            row.veh[v] = rk4_step(&p.plant, &row.veh[v], inputs[v].0, inputs[v].1, vc, bc, dt);
        }
        row.head = (row.head + 1) % p.ring_len;
        for v in 0..nveh {
            row.ring[row.head * nveh + v] = measured(&row.veh[v], &row.nav[v]);
        }
        let (ev, fail) = check_events(p, row);
        events |= ev;
        failed |= fail;
        if is_terminal(events, ends_on_collision) {
            break;
        }
    }
    for v in 0..nveh {
        row.veh[v][2] = wrap_pi(row.veh[v][2]);
    }
    row.t += 1;
    update_disturbances(p, key, row);

    // Rewards from the true state.
    let weights = cfg.reward.weights();
    for v in 0..nveh {
        let mut terms = [0.0f32; NUM_TERMS];
        reward_terms(p, row, v, inputs[v], events, failed, &mut terms);
        let r = total_reward(&terms, &weights);
        out.reward[v] = r;
        out.terms[v * NUM_TERMS..(v + 1) * NUM_TERMS].copy_from_slice(&terms);
        row.ep_return[v] += r;
    }
    for v in 0..nveh {
        row.prev_rudder[v] = inputs[v].1;
    }

    let terminated = is_terminal(events, ends_on_collision);
    let truncated = !terminated && row.t >= cfg.env.max_steps;
    if truncated {
        events |= event::TIME_LIMIT;
    }
    observe(p, key, row, out.final_obs);
    if terminated || truncated {
        out.episode_return.copy_from_slice(&row.ep_return);
        let len = row.t;
        reset_row(p, key, row);
        observe(p, key, row, out.obs);
        (terminated, truncated, events, len)
    } else {
        out.episode_return.fill(0.0);
        out.obs.copy_from_slice(out.final_obs);
        (false, false, events, 0)
    }
}

/// Whether the event bits end the episode as a termination. Twin: `is_terminal`.
#[inline]
fn is_terminal(events: u32, ends_on_collision: bool) -> bool {
    let always = event::REACHED | event::LEFT_ARENA | event::NONFINITE;
    let collision = event::OBSTACLE_COLLISION | event::AUV_COLLISION;
    events & always != 0 || (ends_on_collision && events & collision != 0)
}

/// Target, collision and arena checks on the true state; returns event bits and the failed
/// vehicles as a bit mask. Twin: `check_events`.
fn check_events(p: &EnvParams, row: &RowState) -> (u32, u32) {
    let e = &p.cfg.env;
    let mut ev = 0;
    let mut failed = 0;
    let l = &row.veh[0];
    let (dx, dy) = (row.target[0] - l[0], row.target[1] - l[1]);
    if dx * dx + dy * dy <= e.target_radius * e.target_radius {
        ev |= event::REACHED;
    }
    for v in 0..p.nveh {
        let s = &row.veh[v];
        if !s.iter().all(|x| x.is_finite()) {
            ev |= event::NONFINITE;
            failed |= 1 << v;
        }
        for o in &row.obstacles {
            if o[2] > 0.0 {
                let (ox, oy) = (o[0] - s[0], o[1] - s[1]);
                let reach = o[2] + e.shell_radius;
                if ox * ox + oy * oy < reach * reach {
                    ev |= event::OBSTACLE_COLLISION;
                    failed |= 1 << v;
                }
            }
        }
        for w in v + 1..p.nveh {
            let q = &row.veh[w];
            let (ax, ay) = (q[0] - s[0], q[1] - s[1]);
            let reach = 2.0 * e.shell_radius;
            if ax * ax + ay * ay < reach * reach {
                ev |= event::AUV_COLLISION;
                failed |= (1 << v) | (1 << w);
            }
        }
        if s[0] < 0.0 || s[0] > e.arena_size || s[1] < 0.0 || s[1] > e.arena_size {
            ev |= event::LEFT_ARENA;
            failed |= 1 << v;
        }
    }
    (ev, failed)
}

/// First-order Gauss–Markov step `x' = m + φ(x − m) + σ√(1−φ²)·z`. Twin: `gauss_markov_step`.
#[inline]
pub fn gauss_markov_step(x: f32, mean: f32, phi: f32, sigma: f32, z: f32) -> f32 {
    mean + phi * (x - mean) + sigma * (1.0 - phi * phi).sqrt() * z
}

/// Advances the current (bounded Gauss–Markov speed and direction) and the navigation errors by one
/// decision interval. Twin: `update_disturbances`.
fn update_disturbances(p: &EnvParams, key: Key, row: &mut RowState) {
    let cfg = &p.cfg;
    let c = &cfg.current;
    if row.current[2] != 0.0 {
        let phi = p.cur_phi;
        let (s0, s1) = (c.speed_range[0], c.speed_range[1]);
        let (d0, d1) = (
            c.direction_range_deg[0].to_radians(),
            c.direction_range_deg[1].to_radians(),
        );
        let zs = normal(key, Stream::Current, 0);
        let zd = normal(key, Stream::Current, 1);
        row.current[0] = gauss_markov_step(row.current[0], 0.5 * (s0 + s1), phi, c.speed_sigma, zs)
            .clamp(s0, s1);
        row.current[1] = gauss_markov_step(
            row.current[1],
            0.5 * (d0 + d1),
            phi,
            c.direction_sigma_deg.to_radians(),
            zd,
        )
        .clamp(d0, d1);
    }
    let ne = &cfg.nav_error;
    if ne.enabled {
        let phi = p.nav_phi;
        let sig = [ne.sigma_xy, ne.sigma_xy, ne.sigma_psi_deg.to_radians()];
        for v in 0..p.nveh {
            for a in 0..3 {
                let z = normal(key, Stream::NavError, 3 * v as u32 + a as u32);
                row.nav[v][a] = gauss_markov_step(row.nav[v][a], 0.0, phi, sig[a], z);
            }
        }
    }
}

/// Unweighted reward terms of vehicle `v` after the step. Twin: `reward_terms`.
fn reward_terms(
    p: &EnvParams,
    row: &RowState,
    v: usize,
    input: (f32, f32),
    events: u32,
    failed: u32,
    terms: &mut [f32; NUM_TERMS],
) {
    let cfg = &p.cfg;
    let e = &cfg.env;
    // The obstacle term's margin: the leader's own (`reward.d_safe_leader`), else `d_safe`.
    let d_safe = if v == 0 {
        cfg.reward.leader_margin()
    } else {
        cfg.reward.d_safe
    };
    let d_safe_auv = cfg.reward.auv_margin();
    let s = &row.veh[v];
    if v == 0 {
        let los = (row.target[1] - s[1]).atan2(row.target[0] - s[0]);
        terms[term::TARGET] = -wrap_pi(los - s[2]).abs();
        let vd = e.desired_speed;
        terms[term::SPEED] = -(((s[3] * s[3] + s[4] * s[4]).sqrt() - vd) / vd).abs();
        if events & event::REACHED != 0 {
            terms[term::GOAL] = 1.0;
        }
    } else {
        let par = &row.veh[p.parent[v]];
        let (td, ta) = formation_terms(
            par[0],
            par[1],
            par[2],
            s[0],
            s[1],
            p.desired_dist[v],
            p.desired_angle[v],
        );
        // In clear water the follower's own formation terms weigh more (`reward.clear_water_gain`)
        // and its bearing near the slot earns a bonus (`reward.angle_bonus`).
        let (gain, bonus) = if clear_water(&row.obstacles, s[0], s[1], e.detection_range) {
            let r = &cfg.reward;
            (
                1.0 + r.clear_water_gain,
                angle_bonus(ta, r.angle_bonus, r.angle_bonus_width_deg.to_radians()),
            )
        } else {
            (1.0, 0.0)
        };
        terms[term::DISTANCE] = gain * td;
        terms[term::ANGLE] = gain * ta + bonus;
    }
    // A share of the direct followers' formation terms (`reward.formation_share`, MODEL.md).
    let share = cfg.reward.formation_share;
    if share > 0.0 {
        let (mut sd, mut sa, mut n) = (0.0f32, 0.0f32, 0u32);
        for w in 1..p.nveh {
            if p.parent[w] == v {
                let q = &row.veh[w];
                let (td, ta) = formation_terms(
                    s[0],
                    s[1],
                    s[2],
                    q[0],
                    q[1],
                    p.desired_dist[w],
                    p.desired_angle[w],
                );
                sd += td;
                sa += ta;
                n += 1;
            }
        }
        if n > 0 {
            terms[term::DISTANCE] += share * (sd / n as f32);
            terms[term::ANGLE] += share * (sa / n as f32);
        }
    }
    // What this vehicle's motion asks of its direct followers' speed (`reward.slot_speed`).
    let slot_gain = cfg.reward.slot_speed;
    if slot_gain > 0.0 {
        let (mut ex, mut n) = (0.0f32, 0u32);
        for w in 1..p.nveh {
            if p.parent[w] == v {
                let [lo, hi] = p.slot_speeds;
                ex += slot_speed_excess(
                    s,
                    p.desired_dist[w],
                    p.desired_angle[w],
                    row.current[0],
                    row.current[1],
                    lo,
                    hi,
                );
                n += 1;
            }
        }
        if n > 0 {
            terms[term::SPEED] -= slot_gain * ex / (n as f32 * e.desired_speed);
        }
    }
    // Obstacles in this vehicle's sonar range (eq. 12), or around the circumcircle (eq. 13).
    let mut oa = 0.0;
    if cfg.approach == Approach::AllSense {
        for o in &row.obstacles {
            if o[2] > 0.0 {
                let d = ((o[0] - s[0]) * (o[0] - s[0]) + (o[1] - s[1]) * (o[1] - s[1])).sqrt();
                if d - o[2] <= e.detection_range {
                    oa += avoid_penalty(d, e.shell_radius + d_safe + o[2]);
                }
            }
        }
    } else if v == 0 {
        let c = circumcircle(
            (s[0], s[1]),
            (row.veh[1][0], row.veh[1][1]),
            (row.veh[2][0], row.veh[2][1]),
        );
        for o in &row.obstacles {
            if o[2] > 0.0 {
                let d_lo = ((o[0] - s[0]) * (o[0] - s[0]) + (o[1] - s[1]) * (o[1] - s[1])).sqrt();
                if d_lo - o[2] <= e.detection_range {
                    let d_co = ((o[0] - c.x) * (o[0] - c.x) + (o[1] - c.y) * (o[1] - c.y)).sqrt();
                    oa += avoid_penalty(d_co, c.r + d_safe + o[2]);
                }
            }
        }
    }
    terms[term::OBSTACLE] = oa;
    let mut ca = 0.0;
    for w in 0..p.nveh {
        if w != v {
            let q = &row.veh[w];
            let d = ((q[0] - s[0]) * (q[0] - s[0]) + (q[1] - s[1]) * (q[1] - s[1])).sqrt();
            ca += avoid_penalty(d, 2.0 * (e.shell_radius + d_safe_auv));
        }
    }
    terms[term::COLLISION_AVOID] = ca;
    terms[term::THRUST] = -input.0.abs() / p.limits.thrust[1];
    terms[term::RUDDER] = -input.1.abs() / p.limits.rudder_max;
    terms[term::RUDDER_CHANGE] = rudder_change(input.1, row.prev_rudder[v], p.limits.rudder_max);
    if failed & (1 << v) != 0 {
        terms[term::FAILURE] = -1.0;
    } else if failed != 0 && (1..p.nveh).any(|w| p.parent[w] == v) {
        // Another vehicle's failure, to a vehicle with followers (`reward.failure_share`, MODEL.md).
        terms[term::FAILURE] = -cfg.reward.failure_share;
    }
}

/// Whether no active obstacle's surface is within `r_det` of `(x, y)` (the same test as eq. 12's
/// sum). Twin: `clear_water`.
pub fn clear_water(obstacles: &[[f32; 3]], x: f32, y: f32, r_det: f32) -> bool {
    obstacles.iter().all(|o| {
        o[2] <= 0.0 || ((o[0] - x) * (o[0] - x) + (o[1] - y) * (o[1] - y)).sqrt() - o[2] > r_det
    })
}

/// The clear-water bearing bonus: `b · max(0, 1 − |e| / w)` for the angle term `ta = −|e|` (rad),
/// 0 with `b = 0`. Twin: `angle_bonus`.
pub fn angle_bonus(ta: f32, b: f32, w: f32) -> f32 {
    if b > 0.0 {
        b * (1.0 + ta / w).max(0.0)
    } else {
        0.0
    }
}

/// Truncated Rayleigh draw of a message delay, in integration steps (0 without delay).
/// Twin: `delay_substeps`.
fn delay_substeps(p: &EnvParams, key: Key, link: u32) -> usize {
    let d = &p.cfg.delay;
    if !d.enabled {
        return 0;
    }
    let (sigma, f_max) = (d.mode, p.delay_fmax);
    let u = uniform01(key, Stream::Delay, link);
    let tau = sigma * (-2.0 * (1.0 - u * f_max).ln()).sqrt();
    // floor(x + 0.5), not round(): WGSL's round() breaks ties to even, Rust's away from zero.
    ((tau / p.cfg.vehicle.dt + 0.5).floor() as usize).min(p.ring_len - 1)
}

/// What follower `v` knows of its parent at this decision: the parent's measured state as the
/// delayed message delivers it — the same draw [`observe`] uses, so a hand-written controller
/// (`baseline`) sees what the learned one sees. `key` is `Key::new(seed, row, step)`.
pub fn parent_message(p: &EnvParams, key: Key, row: &RowState, v: usize) -> VehicleState {
    let lag = delay_substeps(p, key, v as u32);
    row.ring[((row.head + p.ring_len - lag) % p.ring_len) * p.nveh + p.parent[v]]
}

/// Vehicle `v`'s own measured state (navigation error on x, y, ψ included).
pub fn own_measurement(p: &EnvParams, row: &RowState, v: usize) -> VehicleState {
    row.ring[row.head * p.nveh + v]
}

/// Observations of every vehicle (eqs 8–9, or the extended variant) from measured, delayed states,
/// written into one row of `obs`. Twin: `observe`.
pub fn observe(p: &EnvParams, key: Key, row: &RowState, obs: &mut [f32]) {
    let cfg = &p.cfg;
    let nveh = p.nveh;
    let k = p.slots();
    let parts = cfg.obs_parts();
    let has = |part: ObsPart| parts & part.bit() != 0;
    let vd = cfg.env.desired_speed;
    let r_det = cfg.env.detection_range;
    let ago =
        |v: usize, lag: usize| row.ring[((row.head + p.ring_len - lag) % p.ring_len) * nveh + v];
    let mut slots = [SonarSlot::EMPTY; MAX_SLOTS];
    for v in 0..nveh {
        let o = &mut obs[p.obs_offset[v]..p.obs_offset[v] + p.obs_dim[v]];
        let me = own_measurement(p, row, v);
        let truth = &row.veh[v];
        let senses = v == 0 || cfg.approach == Approach::AllSense;
        if senses {
            // The sonar measures relative positions: true pose, no navigation error.
            sense(
                truth[0],
                truth[1],
                truth[2],
                &row.obstacles,
                r_det,
                &mut slots[..k],
            );
        }
        let mut i = 0;
        let mut push = |x: f32| {
            o[i] = x;
            i += 1;
        };
        // The parent's yaw rate from its message (the `parent_rate` part, last).
        let mut parent_r = 0.0;
        if v == 0 {
            push(relative_bearing(
                me[0],
                me[1],
                me[2],
                row.target[0],
                row.target[1],
            ));
            push(me[3]);
            push(me[4]);
            push(me[5]);
            for sl in &slots[..k] {
                push(sl.scaled);
            }
            if has(ObsPart::ObstacleBearings) {
                for sl in &slots[..k] {
                    push(if sl.filled { sl.bearing.sin() } else { 0.0 });
                    push(if sl.filled { sl.bearing.cos() } else { 0.0 });
                }
            }
            if cfg.approach == Approach::LeaderSenses && has(ObsPart::Circumcircle) {
                let f1 = ago(1, delay_substeps(p, key, (nveh + 1) as u32));
                let f2 = ago(2, delay_substeps(p, key, (nveh + 2) as u32));
                let c = circumcircle((me[0], me[1]), (f1[0], f1[1]), (f2[0], f2[1]));
                let (dx, dy) = (c.x - me[0], c.y - me[1]);
                let (sp, cp) = me[2].sin_cos();
                push((cp * dx + sp * dy) / r_det);
                push((-sp * dx + cp * dy) / r_det);
                push(c.r / r_det);
            }
        } else {
            let lead = parent_message(p, key, row, v);
            parent_r = lead[5];
            let (d, lam) = formation_geometry(lead[0], lead[1], lead[2], me[0], me[1]);
            push((d - p.desired_dist[v]) / p.desired_dist[v]);
            push(wrap_pi(lam - p.desired_angle[v]));
            push(wrap_pi(lead[2]));
            push(wrap_pi(me[2]));
            push(((lead[3] * lead[3] + lead[4] * lead[4]).sqrt() - vd) / vd);
            push(((me[3] * me[3] + me[4] * me[4]).sqrt() - vd) / vd);
            if senses {
                for sl in &slots[..k] {
                    push(sl.scaled);
                }
            }
            if has(ObsPart::OwnRates) {
                push(me[4]);
                push(me[5]);
            }
            if has(ObsPart::HeadingDifference) {
                push(wrap_pi(lead[2] - me[2]));
            }
            if senses && has(ObsPart::ObstacleBearings) {
                for sl in &slots[..k] {
                    push(if sl.filled { sl.bearing.sin() } else { 0.0 });
                    push(if sl.filled { sl.bearing.cos() } else { 0.0 });
                }
            }
        }
        if has(ObsPart::Geofence) {
            let g = geofence(
                cfg.env.arena_size,
                cfg.env.geofence_range,
                me[0],
                me[1],
                me[2],
            );
            for x in g {
                push(x);
            }
        }
        if has(ObsPart::Neighbours) {
            for x in nearest_vehicle(&row.veh, v, cfg.env.neighbour_range) {
                push(x);
            }
        }
        if !senses && has(ObsPart::RelayedObstacle) {
            for x in relayed_obstacle(&row.obstacles, &row.veh[0], truth, r_det) {
                push(x);
            }
        }
        if v > 0 && has(ObsPart::ParentRate) {
            push(parent_r);
        }
        if v == 0 && has(ObsPart::Followers) {
            // Each direct follower's eq. 9 errors, from its delayed message to the leader.
            for u in 1..nveh {
                if p.parent[u] == 0 {
                    let f = ago(u, delay_substeps(p, key, (nveh + u) as u32));
                    let (d, lam) = formation_geometry(me[0], me[1], me[2], f[0], f[1]);
                    push((d - p.desired_dist[u]) / p.desired_dist[u]);
                    push(wrap_pi(lam - p.desired_angle[u]));
                }
            }
        }
        if has(ObsPart::OwnRudder) {
            // The rudder of the previous decision's last integration step, the rudder-change
            // term's reference (0 after a reset).
            push(row.prev_rudder[v] / p.limits.rudder_max);
        }
        debug_assert_eq!(i, p.obs_dim[v]);
    }
}

/// The nearest edge of a square arena of side `size` seen from `(x, y)` heading `psi`:
/// `[clamp(d, 0, range) / range, sin β, cos β]`, `d` the distance to that edge and `β` the
/// bearing of its nearest point relative to the heading (positive to the left). Ties go to the
/// first of west, east, south, north. Twin: `geofence`.
pub fn geofence(size: f32, range: f32, x: f32, y: f32, psi: f32) -> [f32; 3] {
    let mut d = x;
    let mut dir = PI;
    for (e, a) in [(size - x, 0.0), (y, -FRAC_PI_2), (size - y, FRAC_PI_2)] {
        if e < d {
            d = e;
            dir = a;
        }
    }
    let b = wrap_pi(dir - psi);
    [d.clamp(0.0, range) / range, b.sin(), b.cos()]
}

/// The nearest other vehicle seen from vehicle `v` (true states: acoustic ranging measures the
/// relative position): `[(d − range)/range, sin β, cos β]` with `d` the centre distance and `β`
/// its bearing relative to `v`'s heading, or zeros when no other vehicle is closer than `range`.
/// Ties go to the lower index. Twin: `nearest_vehicle`.
pub fn nearest_vehicle(veh: &[VehicleState], v: usize, range: f32) -> [f32; 3] {
    let me = veh[v];
    let mut best = range;
    let mut angle = None;
    for (u, q) in veh.iter().enumerate() {
        if u != v {
            let (dx, dy) = (q[0] - me[0], q[1] - me[1]);
            let d = (dx * dx + dy * dy).sqrt();
            if d < best {
                best = d;
                angle = Some(dy.atan2(dx));
            }
        }
    }
    match angle {
        Some(a) => {
            let b = wrap_pi(a - me[2]);
            [(best - range) / range, b.sin(), b.cos()]
        }
        None => [0.0; 3],
    }
}

/// The obstacle the leader relays to a follower: among the obstacles whose surface lies within
/// `r_det` of the leader's true position, the one whose surface is nearest to the follower at
/// `me`, as a sonar slot of the follower — `[(d_s − r_det)/r_det, sin β, cos β]` with `d_s` the
/// surface distance (0 inside) and `β` the centre's bearing from the follower's heading — or zeros
/// when none of them lies within `r_det` of the follower. True relative geometry, as for the
/// sonar; ties go to the lower index. Twin: `relayed_obstacle`.
pub fn relayed_obstacle(
    obstacles: &[[f32; 3]],
    leader: &VehicleState,
    me: &VehicleState,
    r_det: f32,
) -> [f32; 3] {
    let mut best = f32::INFINITY;
    let mut out = [0.0; 3];
    for o in obstacles {
        if o[2] <= 0.0 {
            continue;
        }
        let (lx, ly) = (o[0] - leader[0], o[1] - leader[1]);
        if ((lx * lx + ly * ly).sqrt() - o[2]).max(0.0) > r_det {
            continue;
        }
        let (dx, dy) = (o[0] - me[0], o[1] - me[1]);
        let surface = ((dx * dx + dy * dy).sqrt() - o[2]).max(0.0);
        if surface <= r_det && surface < best {
            best = surface;
            let b = relative_bearing(me[0], me[1], me[2], o[0], o[1]);
            out = [(surface - r_det) / r_det, b.sin(), b.cos()];
        }
    }
    out
}

/// Uniform random actions in `[-1, 1]` for every row and vehicle at `step` (the random policy of
/// `trainer rollout` and the benchmarks). Twin: none needed (host-side policy).
pub fn random_actions(seed: u64, step: u32, n: usize, nveh: usize, out: &mut [f32]) {
    for i in 0..n {
        let key = Key::new(seed, i as u32, step);
        for j in 0..nveh * 2 {
            out[i * nveh * 2 + j] = 2.0 * uniform01(key, Stream::RandomPolicy, j as u32) - 1.0;
        }
    }
}

#[cfg(test)]
mod memory_tests {
    //! The environment's memory estimate grows with the rows and with the delay history.
    use super::*;

    #[test]
    fn long_delay_histories_grow_the_environment_estimate() {
        let mut cfg = Config::default();
        let plain = memory_need(&cfg, 4096, "envs").bytes;
        assert!(memory_need(&cfg, 8192, "envs").bytes > 1.9 * plain);
        cfg.delay.enabled = true;
        cfg.delay.max = 10.0;
        cfg.vehicle.dt = 1e-3;
        assert!(memory_need(&cfg, 4096, "envs").bytes > 100.0 * plain);
    }
}

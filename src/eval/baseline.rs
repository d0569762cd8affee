//! The classical controller a marine engineer would write, evaluated on the same episodes as the
//! learned policies (`trainer eval --baseline`):
//!
//! - **Leader**: line-of-sight guidance to the target, bent by an artificial potential field around
//!   the obstacles its sonar sees (a repulsive push away from each obstacle plus a tangential push
//!   around it on the side of the target, so a head-on obstacle has no saddle point); PD heading
//!   control on the rudder (gains scheduled down by (1.5/u)² above 1.5 m/s) and PI speed control
//!   on the thrust around the drag trim.
//! - **Followers**: geometric slot tracking — steer to a point a fixed look-ahead ahead of the slot
//!   (parent pose + desired distance and angle, from the delayed message), speed = parent speed +
//!   gain × along-track error; the same potential field when the follower senses obstacles
//!   (approach 1). Every vehicle also treats the others as small obstacles and keeps off the
//!   arena's walls (the leader ignores the wall points near its target).
//!
//! Information: what the learned controllers get — own measured pose (navigation error included),
//! the parent's delayed message, and sonar (true relative positions of obstacles within range).
//! In approach 2 only the leader senses, and it inflates obstacles by the formation's half-width.
//! Gains are in [`Gains`]; the defaults were picked by a small sweep on 1 000 random episodes of
//! the default config (docs/RESULTS.md).

use crate::config::Approach;
use crate::sim::env::{BatchedEnv, EnvParams, RowState, own_measurement, parent_message};
use crate::sim::geometry::wrap_pi;
use crate::sim::rng::Key;

/// Controller gains and ranges.
#[derive(Clone, Debug)]
pub struct Gains {
    /// Rudder per rad of heading error (normalised units).
    pub k_psi: f32,
    /// Rudder per rad/s of yaw rate.
    pub k_r: f32,
    /// Thrust per m/s of speed error, N.
    pub k_speed: f32,
    /// Integral thrust per m of accumulated speed error, N.
    pub ki_speed: f32,
    /// Follower look-ahead ahead of the slot, m.
    pub lookahead: f32,
    /// Follower speed command per m of along-track error, 1/s.
    pub k_along: f32,
    /// Strength of an obstacle's push at its influence edge growing to the surface.
    pub k_obstacle: f32,
    /// Surface distance at which obstacles start to push, m.
    pub influence: f32,
    /// Distance at which other vehicles start to push, m.
    pub vehicle_influence: f32,
    /// Clearance the field keeps beyond an obstacle's surface and the vehicle's shell, m: the
    /// paper's `d_safe` of 5 m, which the gains were tuned with. The controller's own setting,
    /// not `reward.d_safe`, so that a recipe that reshapes the reward leaves the baseline as it
    /// was tuned.
    pub margin: f32,
}

impl Default for Gains {
    fn default() -> Self {
        Gains {
            k_psi: 1.5,
            k_r: 3.0,
            k_speed: 6.0,
            ki_speed: 0.5,
            lookahead: 25.0,
            k_along: 0.08,
            k_obstacle: 5.0,
            influence: 30.0,
            vehicle_influence: 20.0,
            margin: 5.0,
        }
    }
}

/// The baseline for a batch: gains plus each vehicle's speed integrator.
pub struct Baseline {
    /// Gains in use.
    pub gains: Gains,
    integral: Vec<f32>,
}

/// Drag trim: the thrust that holds speed `v` on a straight course (3.64 N holds 1.5 m/s).
fn trim(v: f32) -> f32 {
    3.64 * (v / 1.5).powi(2)
}

impl Baseline {
    /// A baseline for `n` rows of `nveh` vehicles with the default gains.
    pub fn new(n: usize, nveh: usize) -> Self {
        Baseline {
            gains: Gains::default(),
            integral: vec![0.0; n * nveh],
        }
    }

    /// Clears row `i`'s integrators (a new episode).
    pub fn reset_row(&mut self, i: usize, nveh: usize) {
        self.integral[i * nveh..(i + 1) * nveh].fill(0.0);
    }

    /// Normalised actions `n × nveh × 2` for the env's current state.
    pub fn act(&mut self, env: &BatchedEnv) -> Vec<f32> {
        self.act_rows(env.params(), env.rows(), env.step_count())
    }

    /// [`Baseline::act`] on rows from any environment (the WGSL one's, read back), `step` being
    /// the environment's step counter (it keys the delay draws).
    pub fn act_rows(&mut self, p: &EnvParams, rows: &[RowState], step: u32) -> Vec<f32> {
        let nveh = p.nveh;
        let mut out = vec![0.0; rows.len() * nveh * 2];
        for (i, row) in rows.iter().enumerate() {
            let key = Key::new(p.cfg.seed, i as u32, step);
            for v in 0..nveh {
                let (thrust, rudder) = self.vehicle(p, key, row, i, v);
                out[(i * nveh + v) * 2] = thrust;
                out[(i * nveh + v) * 2 + 1] = rudder;
            }
        }
        out
    }

    fn vehicle(
        &mut self,
        p: &EnvParams,
        key: Key,
        row: &RowState,
        i: usize,
        v: usize,
    ) -> (f32, f32) {
        let g = &self.gains;
        let cfg = &p.cfg;
        let me = own_measurement(p, row, v);
        let truth = row.veh[v];
        let speed = (me[3] * me[3] + me[4] * me[4]).sqrt();
        let vd = cfg.env.desired_speed;
        let (mut dir, v_cmd) = if v == 0 {
            let d = [row.target[0] - me[0], row.target[1] - me[1]];
            (unit(d), vd)
        } else {
            let lead = parent_message(p, key, row, v);
            let b = lead[2] + p.desired_angle[v];
            let slot = [
                lead[0] + p.desired_dist[v] * b.cos(),
                lead[1] + p.desired_dist[v] * b.sin(),
            ];
            let (c, s) = (lead[2].cos(), lead[2].sin());
            let along = (slot[0] - me[0]) * c + (slot[1] - me[1]) * s;
            let aim = [slot[0] + g.lookahead * c, slot[1] + g.lookahead * s];
            let lead_speed = (lead[3] * lead[3] + lead[4] * lead[4]).sqrt();
            (
                unit([aim[0] - me[0], aim[1] - me[1]]),
                (lead_speed + g.k_along * along).clamp(0.8 * vd, 1.8 * vd),
            )
        };
        // Potential field around sensed obstacles (sonar: true relative positions within range).
        let senses = v == 0 || cfg.approach == Approach::AllSense;
        let goal = dir;
        if senses {
            let margin = cfg.env.shell_radius
                + g.margin
                + if v == 0 && cfg.approach == Approach::LeaderSenses {
                    formation_half_width(p)
                } else {
                    0.0
                };
            for o in &row.obstacles {
                if o[2] > 0.0 {
                    let dist = ((truth[0] - o[0]).powi(2) + (truth[1] - o[1]).powi(2)).sqrt();
                    if dist - o[2] <= cfg.env.detection_range {
                        push(&mut dir, goal, truth, *o, margin, g.influence, g.k_obstacle);
                    }
                }
            }
        }
        // The other vehicles, as small obstacles (acoustic ranging): followers crossing to a slot
        // on the far side of their leader go round it instead of through it.
        for u in 0..p.nveh {
            if u != v {
                let q = row.veh[u];
                let body = [q[0], q[1], cfg.env.shell_radius];
                let k = if v == 0 { 0.5 } else { 1.5 } * g.k_obstacle;
                push(
                    &mut dir,
                    goal,
                    truth,
                    body,
                    1.0 + cfg.env.shell_radius,
                    g.vehicle_influence,
                    k,
                );
            }
        }
        // Keep off the arena's walls; the target lies on one, so the leader ignores the wall
        // points near the target.
        let size = cfg.env.arena_size;
        let (x, y) = (truth[0], truth[1]);
        for wall in [[x, 0.0], [x, size], [0.0, y], [size, y]] {
            let near_target =
                (wall[0] - row.target[0]).powi(2) + (wall[1] - row.target[1]).powi(2) < 1600.0;
            if v > 0 || !near_target {
                let w = [wall[0], wall[1], 0.0];
                push(&mut dir, goal, truth, w, 1.0, 10.0, g.k_obstacle);
            }
        }
        let psi_d = dir[1].atan2(dir[0]);
        let err = wrap_pi(psi_d - me[2]);
        // Gain scheduling: rudder authority grows with u², so the gains (tuned at 1.5 m/s) shrink.
        let sched = (1.5 / me[3].max(0.5)).powi(2).clamp(0.25, 1.0);
        let rudder = (sched * (-(g.k_psi * err) + g.k_r * me[5])).clamp(-1.0, 1.0);
        // PI speed control around the drag trim.
        let h = cfg.env.decision_interval;
        let e = v_cmd - speed;
        let idx = i * p.nveh + v;
        self.integral[idx] = (self.integral[idx] + e * h).clamp(-20.0, 20.0);
        let x = trim(v_cmd) + g.k_speed * e + g.ki_speed * self.integral[idx];
        (p.limits.thrust_to_action(x), rudder)
    }
}

/// Adds the push of the disc `o = [x, y, r]` on a vehicle at `at` heading for `goal`: away from
/// it and round it on the goal's side, growing from 0 at `reach` m beyond `margin` of its surface;
/// nothing once it is behind.
fn push(
    dir: &mut [f32; 2],
    goal: [f32; 2],
    at: [f32; 6],
    o: [f32; 3],
    margin: f32,
    reach: f32,
    k: f32,
) {
    let rel = [at[0] - o[0], at[1] - o[1]];
    let dist = (rel[0] * rel[0] + rel[1] * rel[1]).sqrt().max(1e-3);
    let gap = (dist - o[2] - margin).max(0.5);
    if gap >= reach {
        return;
    }
    let away = [rel[0] / dist, rel[1] / dist];
    if away[0] * goal[0] + away[1] * goal[1] > 0.3 {
        return;
    }
    let w = k * ((reach - gap) / reach).powi(2) * (reach / gap).min(6.0);
    let mut tan = [-away[1], away[0]];
    if tan[0] * goal[0] + tan[1] * goal[1] < 0.0 {
        tan = [-tan[0], -tan[1]];
    }
    dir[0] += w * (0.5 * away[0] + tan[0]);
    dir[1] += w * (0.5 * away[1] + tan[1]);
}

/// The largest lateral offset of a follower from the leader's track, m.
fn formation_half_width(p: &EnvParams) -> f32 {
    (1..p.nveh)
        .map(|v| (p.desired_dist[v] * p.desired_angle[v].sin()).abs())
        .fold(0.0, f32::max)
}

fn unit(d: [f32; 2]) -> [f32; 2] {
    let n = (d[0] * d[0] + d[1] * d[1]).sqrt().max(1e-6);
    [d[0] / n, d[1] / n]
}

//! Deterministic evaluation of trained agents on the CPU reference: one episode in each of
//! `episodes` rows (seeded apart from training), actions without noise, and the metrics of the
//! paper's claims — success, collisions, time-outs, returns, and formation errors after form-up.
//!
//! Form-up: a follower's errors count from 60 s after the episode's start ([`FORM_UP_S`]); the
//! paper's followers start 42 m from the leader and need about that long to reach their slots at
//! the speeds allowed.

use burn::tensor::{Device, Tensor, TensorData};
use serde::Serialize;

use crate::config::Config;
use crate::env::{BatchedEnv, event};
use crate::error::InputError;
use crate::geometry::{formation_geometry, wrap_pi};
use crate::td3::Td3;
use crate::train::{ROLES, act_all, role_of};

/// Seconds after an episode's start from which formation errors count.
pub const FORM_UP_S: f32 = 60.0;

/// What an evaluation measured.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct EvalMetrics {
    /// Episodes evaluated.
    pub episodes: u64,
    /// Leader reached the target without any collision.
    pub success_rate: f64,
    /// Any collision (obstacle or AUV).
    pub collision_rate: f64,
    /// Obstacle collisions.
    pub obstacle_collision_rate: f64,
    /// AUV–AUV collisions.
    pub auv_collision_rate: f64,
    /// Ended by the time limit.
    pub timeout_rate: f64,
    /// A vehicle left the arena.
    pub left_arena_rate: f64,
    /// RMS of `d_FL − d_desired` over followers and decisions after form-up, m.
    pub formation_dist_rmse_m: f64,
    /// RMS of the wrapped formation-angle error after form-up, degrees.
    pub formation_angle_rmse_deg: f64,
    /// Mean episode return per role (leader, left, right).
    pub mean_return: [f64; 3],
}

/// Runs one deterministic episode per row and measures it.
pub fn evaluate(
    cfg: &Config,
    agents: &[Td3],
    device: &Device,
    episodes: usize,
    seed: u64,
) -> Result<EvalMetrics, InputError> {
    let mut m = EvalMetrics::default();
    if episodes == 0 {
        return Ok(m);
    }
    let mut ecfg = cfg.clone();
    ecfg.seed = seed;
    let mut env = BatchedEnv::new(&ecfg, episodes, 0)?;
    let p = env.params().clone();
    let nveh = p.nveh;
    let h = cfg.env.decision_interval;
    let mut live = vec![true; episodes];
    let (mut se_d, mut se_a, mut count) = (0.0f64, 0.0f64, 0u64);
    let mut ret_n = [0u64; 3];
    for _ in 0..cfg.env.max_steps {
        let obs = Tensor::<2>::from_data(
            TensorData::new(env.output().obs.clone(), [episodes, p.obs_row]),
            device,
        );
        let a = act_all(agents, cfg, &p, &obs)
            .into_data()
            .as_slice::<f32>()
            .expect("f32")
            .to_vec();
        let out = env.step(&a).clone();
        for i in 0..episodes {
            if !live[i] {
                continue;
            }
            if out.terminated[i] || out.truncated[i] {
                live[i] = false;
                let ev = out.events[i];
                m.episodes += 1;
                let obstacle = ev & event::OBSTACLE_COLLISION != 0;
                let auv = ev & event::AUV_COLLISION != 0;
                m.success_rate += (ev & event::REACHED != 0 && !obstacle && !auv) as u8 as f64;
                m.collision_rate += (obstacle || auv) as u8 as f64;
                m.obstacle_collision_rate += obstacle as u8 as f64;
                m.auv_collision_rate += auv as u8 as f64;
                m.timeout_rate += (ev & event::TIME_LIMIT != 0) as u8 as f64;
                m.left_arena_rate += (ev & event::LEFT_ARENA != 0) as u8 as f64;
                for v in 0..nveh {
                    let r = role_of(cfg, v);
                    m.mean_return[r] += out.episode_return[i * nveh + v] as f64;
                    ret_n[r] += 1;
                }
            } else if env.rows()[i].t as f32 * h >= FORM_UP_S {
                let row = &env.rows()[i];
                for v in 1..nveh {
                    let l = row.veh[p.parent[v]];
                    let (d, lam) =
                        formation_geometry(l[0], l[1], l[2], row.veh[v][0], row.veh[v][1]);
                    se_d += ((d - p.desired_dist[v]) as f64).powi(2);
                    se_a += (wrap_pi(lam - p.desired_angle[v]).to_degrees() as f64).powi(2);
                    count += 1;
                }
            }
        }
        if live.iter().all(|l| !l) {
            break;
        }
    }
    let e = m.episodes.max(1) as f64;
    for x in [
        &mut m.success_rate,
        &mut m.collision_rate,
        &mut m.obstacle_collision_rate,
        &mut m.auv_collision_rate,
        &mut m.timeout_rate,
        &mut m.left_arena_rate,
    ] {
        *x /= e;
    }
    for r in 0..ROLES.len() {
        m.mean_return[r] /= ret_n[r].max(1) as f64;
    }
    m.formation_dist_rmse_m = if count > 0 {
        (se_d / count as f64).sqrt()
    } else {
        f64::NAN
    };
    m.formation_angle_rmse_deg = if count > 0 {
        (se_a / count as f64).sqrt()
    } else {
        f64::NAN
    };
    Ok(m)
}

impl std::fmt::Display for EvalMetrics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "eval over {} episodes: success {:.1}% | collision {:.1}% (obstacle {:.1}%, AUV {:.1}%) | timeout {:.1}% | left arena {:.1}% | formation RMS {:.2} m, {:.1}° | return leader {:.1}, left {:.1}, right {:.1}",
            self.episodes,
            100.0 * self.success_rate,
            100.0 * self.collision_rate,
            100.0 * self.obstacle_collision_rate,
            100.0 * self.auv_collision_rate,
            100.0 * self.timeout_rate,
            100.0 * self.left_arena_rate,
            self.formation_dist_rmse_m,
            self.formation_angle_rmse_deg,
            self.mean_return[0],
            self.mean_return[1],
            self.mean_return[2]
        )
    }
}

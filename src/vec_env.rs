//! One vectorised-environment interface over the CPU reference ([`BatchedEnv`]) and its WGSL twin
//! ([`WgslEnv`]), used by training and evaluation alike (gymnax's single `Environment`): the
//! training loop steps it with action tensors on the learner's device and gets a typed
//! [`Transition`]; the evaluation steps it with host actions and reads rows and outputs back.

use burn::tensor::{Device, Tensor};

use crate::error::InputError;
use crate::gpu::launch::{host, to_device};
use crate::gpu::wgsl_env::WgslEnv;
use crate::sim::env::{BatchedEnv, EnvParams, RowState, StepOutput, event};
use crate::sim::reward::NUM_TERMS;

/// A batch of formations on the CPU reference or on a wgpu device.
pub enum VecEnv {
    /// The CPU reference (multi-threaded).
    Cpu(BatchedEnv),
    /// The WGSL environment, with a host copy of its rows and outputs when the caller reads them
    /// after every step (evaluation: metrics and the baseline need the states).
    Wgsl(Box<WgslEnv>, Option<HostMirror>),
}

/// A WGSL environment's rows and outputs as of its last step, on the host.
pub struct HostMirror {
    /// Every row's state.
    pub rows: Vec<RowState>,
    /// The outputs.
    pub out: StepOutput,
}

/// An episode that ended in a step.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeEnd {
    /// Its row.
    pub row: usize,
    /// `sim::env::event` bits of the last step.
    pub events: u32,
    /// Length in decisions.
    pub length: u32,
    /// Undiscounted return of each vehicle.
    pub returns: Vec<f32>,
}

/// One step's transitions as tensors on the learner's device, plus what logging and exploration
/// need on the host.
pub struct Transition {
    /// Observations for the next decision (after auto-reset), `n × obs_row`.
    pub obs: Tensor<2>,
    /// Observations of the state reached, before any reset (the transitions' next state).
    pub final_obs: Tensor<2>,
    /// Reward of each vehicle, `n × nveh`.
    pub reward: Tensor<2>,
    /// `1` where the episode terminated (not truncated), `n × 1`.
    pub terminated: Tensor<2>,
    /// Unweighted reward terms summed over the rows, `nveh × NUM_TERMS`.
    pub terms_sum: Tensor<1>,
    /// Whether each row's episode ended (terminated or truncated).
    pub ended: Vec<bool>,
    /// The episodes that ended.
    pub ends: Vec<EpisodeEnd>,
    /// The WGSL environment's `done` flags on the device (its exploration noise restarts from
    /// them without a host copy); `None` on the CPU.
    pub device_done: Option<Tensor<1>>,
}

impl VecEnv {
    /// Static parameters.
    pub fn params(&self) -> &EnvParams {
        match self {
            VecEnv::Cpu(e) => e.params(),
            VecEnv::Wgsl(e, _) => e.params(),
        }
    }

    /// Rows.
    pub fn len(&self) -> usize {
        match self {
            VecEnv::Cpu(e) => e.len(),
            VecEnv::Wgsl(e, _) => e.len(),
        }
    }

    /// Whether it has no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether new episodes get obstacles (the curriculum of §5.3).
    pub fn set_obstacles_active(&mut self, on: bool) {
        match self {
            VecEnv::Cpu(e) => e.set_obstacles_active(on),
            VecEnv::Wgsl(e, _) => e.set_obstacles_active(on),
        }
    }

    /// Sets `reward.formation_share` from the next decision on (`train.formation_share_ramp`).
    pub fn set_formation_share(&mut self, share: f32) {
        match self {
            VecEnv::Cpu(e) => e.set_formation_share(share),
            VecEnv::Wgsl(e, _) => e.set_formation_share(share),
        }
    }

    /// The `reward.formation_share` in force.
    pub fn formation_share(&self) -> f32 {
        self.params().cfg.reward.formation_share
    }

    /// Sets `reward.slot_speed` from the next decision on (`train.slot_speed_ramp`).
    pub fn set_slot_speed(&mut self, gain: f32) {
        match self {
            VecEnv::Cpu(e) => e.set_slot_speed(gain),
            VecEnv::Wgsl(e, _) => e.set_slot_speed(gain),
        }
    }

    /// The `reward.slot_speed` in force.
    pub fn slot_speed(&self) -> f32 {
        self.params().cfg.reward.slot_speed
    }

    /// Starts a new episode in every row.
    pub fn reset_all(&mut self) {
        match self {
            VecEnv::Cpu(e) => e.reset_all(),
            VecEnv::Wgsl(e, _) => e.reset_all(),
        }
    }

    /// Decisions taken so far.
    pub fn step_count(&self) -> u32 {
        match self {
            VecEnv::Cpu(e) => e.step_count(),
            VecEnv::Wgsl(e, _) => e.step_count(),
        }
    }

    /// Every row's state (the WGSL environment's host copy; panics without one, a bug).
    pub fn rows(&self) -> &[RowState] {
        match self {
            VecEnv::Cpu(e) => e.rows(),
            VecEnv::Wgsl(_, m) => &m.as_ref().expect("a host mirror").rows,
        }
    }

    /// The last outputs on the host (the WGSL environment's host copy).
    pub fn output(&self) -> &StepOutput {
        match self {
            VecEnv::Cpu(e) => e.output(),
            VecEnv::Wgsl(_, m) => &m.as_ref().expect("a host mirror").out,
        }
    }

    /// The current observations as a tensor on `device`, `n × obs_row`.
    pub fn obs(&self, device: &Device) -> Tensor<2> {
        let p = self.params();
        match self {
            VecEnv::Cpu(e) => to_device(e.output().obs.clone(), e.len(), p.obs_row, device),
            VecEnv::Wgsl(e, _) => e.output().obs.clone().reshape([e.len(), p.obs_row]),
        }
    }

    /// One decision from host actions (`n × nveh × 2`); rows and outputs are then on the host.
    pub fn step_host(&mut self, actions: &[f32]) {
        match self {
            VecEnv::Cpu(e) => {
                e.step(actions);
            }
            VecEnv::Wgsl(e, mirror) => {
                e.step_host(actions);
                *mirror = Some(HostMirror {
                    rows: e.read_rows(),
                    out: e.read_output(),
                });
            }
        }
    }

    /// One decision from actions on the learner's `device` (`n × nveh·2`). A non-finite value in
    /// what the learners would store, or a vehicle state that became non-finite, is an error
    /// naming the environment and vehicle.
    pub fn step(&mut self, actions: Tensor<2>, device: &Device) -> Result<Transition, InputError> {
        let p = self.params().clone();
        let nveh = p.nveh;
        let n = self.len();
        let (obs, final_obs, reward, terms, flags, ret, device_done) = match self {
            VecEnv::Cpu(e) => {
                let o = e.step(&host(actions));
                check_finite(&p, o)?;
                (
                    to_device(o.obs.clone(), n, p.obs_row, device),
                    to_device(o.final_obs.clone(), n, p.obs_row, device),
                    to_device(o.reward.clone(), n, nveh, device),
                    to_device(o.terms.clone(), n, nveh * NUM_TERMS, device),
                    (
                        o.terminated.clone(),
                        o.truncated.clone(),
                        o.events.clone(),
                        o.episode_length.clone(),
                    ),
                    o.episode_return.clone(),
                    None,
                )
            }
            VecEnv::Wgsl(e, _) => {
                let o = e.step(actions.reshape([n * nveh * 2])).clone();
                // One read-back per step (the flags); the returns only when an episode ended.
                let f = e.read_flags();
                let any_ended = f.terminated.iter().zip(&f.truncated).any(|(a, b)| *a || *b);
                let ret = if any_ended {
                    host(o.episode_return.clone())
                } else {
                    vec![0.0; n * nveh]
                };
                (
                    o.obs.reshape([n, p.obs_row]),
                    o.final_obs.reshape([n, p.obs_row]),
                    o.reward.reshape([n, nveh]),
                    o.terms.reshape([n, nveh * NUM_TERMS]),
                    (f.terminated, f.truncated, f.events, f.episode_length),
                    ret,
                    Some(o.done),
                )
            }
        };
        let (terminated, truncated, events, length) = flags;
        let mut ends = Vec::new();
        let mut ended = vec![false; n];
        for i in 0..n {
            if events[i] & event::NONFINITE != 0 {
                return Err(InputError::new(format!(
                    "non-finite vehicle state in environment {i}: training stopped (the last checkpoint is kept)"
                )));
            }
            if terminated[i] || truncated[i] {
                ended[i] = true;
                ends.push(EpisodeEnd {
                    row: i,
                    events: events[i],
                    length: length[i],
                    returns: ret[i * nveh..(i + 1) * nveh].to_vec(),
                });
            }
        }
        let term: Vec<f32> = terminated.iter().map(|t| *t as u8 as f32).collect();
        Ok(Transition {
            obs,
            final_obs,
            reward,
            terminated: to_device(term, n, 1, device),
            terms_sum: terms.sum_dim(0).reshape([nveh * NUM_TERMS]),
            ended,
            ends,
            device_done,
        })
    }
}

/// A NaN or infinity in what the learners would store (observations, rewards) names where it
/// came from: the vehicle, the environment, the column and the row's reward terms.
fn check_finite(p: &EnvParams, o: &StepOutput) -> Result<(), InputError> {
    let nveh = p.nveh;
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
    Ok(())
}

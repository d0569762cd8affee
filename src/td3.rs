//! TD3 (Fujimoto et al. 2018; paper §2.2.1, §4, Algorithm 1): one deterministic actor, twin critics,
//! target copies of all three, Adam, delayed policy updates and clipped target-policy smoothing.
//! One [`Td3`] per vehicle role; it lives on any burn device (`Device::flex()` on the CPU path, the
//! wgpu device on the GPU path) and trains on an autodiff view of it.
//!
//! Networks: two hidden ReLU layers (400, 300 in the paper); the actor ends in `tanh` (actions are
//! normalised to `[-1, 1]`, mapped to thrust and rudder by the environment). The TD target
//! `y = r + γ (1 − terminated) min(Q1', Q2')(s', clip(μ'(s') + clip(ε, ±c), ±1))` bootstraps through
//! truncation: a time limit is not a terminal state.

use std::collections::HashMap;

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::nn::{Linear, LinearConfig};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};

use crate::rng::{Key, Stream, normal};

/// Hyper-parameters of one learner (Table 3 defaults).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Td3Config {
    /// Hidden layer widths (default: [400, 300])
    pub hidden: [usize; 2],
    /// Actor learning rate (default: 1e-3)
    pub actor_lr: f64,
    /// Critic learning rate (default: 1e-4)
    pub critic_lr: f64,
    /// Discount γ (default: 0.99)
    pub gamma: f32,
    /// Polyak factor τ of the target update (default: 0.005)
    pub tau: f32,
    /// Critic updates per actor and target update (default: 2)
    pub policy_delay: u32,
    /// Standard deviation of the target-policy smoothing noise (default: 0.2)
    pub target_noise: f32,
    /// Clip of the target-policy smoothing noise (default: 0.5)
    pub noise_clip: f32,
    /// Mini-batch size (default: 256)
    pub batch_size: usize,
    /// Weight of a behaviour-cloning term on demonstration rows in the actor loss, TD3+BC style
    /// (the Q term is then normalised by its mean magnitude); 0 = plain TD3 (default: 0.0)
    pub bc_weight: f32,
}

impl Default for Td3Config {
    fn default() -> Self {
        Td3Config {
            hidden: [400, 300],
            actor_lr: 1e-3,
            critic_lr: 1e-4,
            gamma: 0.99,
            tau: 0.005,
            policy_delay: 2,
            target_noise: 0.2,
            noise_clip: 0.5,
            batch_size: 256,
            bc_weight: 0.0,
        }
    }
}

/// Input → hidden → hidden → output, ReLU between.
#[derive(Module, Debug)]
pub struct Mlp {
    l1: Linear,
    l2: Linear,
    l3: Linear,
}

impl Mlp {
    /// A freshly initialised network.
    pub fn new(input: usize, output: usize, hidden: [usize; 2], device: &Device) -> Self {
        Mlp {
            l1: LinearConfig::new(input, hidden[0]).init(device),
            l2: LinearConfig::new(hidden[0], hidden[1]).init(device),
            l3: LinearConfig::new(hidden[1], output).init(device),
        }
    }

    /// Whether every parameter is finite.
    pub fn is_finite(&self) -> bool {
        let mut f = Finite(true);
        self.visit(&mut f);
        f.0
    }

    /// Forward pass without an output activation.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        self.l3
            .forward(relu(self.l2.forward(relu(self.l1.forward(x)))))
    }
}

/// The twin critics, one module so one optimiser steps both.
#[derive(Module, Debug)]
pub struct Twin {
    q1: Mlp,
    q2: Mlp,
}

impl Twin {
    fn forward(&self, obs: Tensor<2>, act: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let x = Tensor::cat(vec![obs, act], 1);
        (self.q1.forward(x.clone()), self.q2.forward(x))
    }
}

/// A sampled mini-batch, on the learner's (non-autodiff) device.
#[derive(Clone, Debug)]
pub struct Batch {
    /// `B × obs_dim`.
    pub obs: Tensor<2>,
    /// `B × act_dim`, in `[-1, 1]`.
    pub act: Tensor<2>,
    /// `B × 1`.
    pub reward: Tensor<2>,
    /// `B × obs_dim`: the observation the step reached (the env's `final_obs`).
    pub next_obs: Tensor<2>,
    /// `B × 1`: 1 where the step terminated the episode (not where it was truncated).
    pub terminated: Tensor<2>,
    /// `B × 1`: 1 where the action was a demonstration's (`train.guide_envs`); `None` = none.
    pub demo: Option<Tensor<2>>,
}

/// Losses of one update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    /// Mean of the two critics' squared TD errors.
    pub critic_loss: f32,
    /// `−mean Q1(s, μ(s))`, when the actor was updated this time.
    pub actor_loss: Option<f32>,
    /// Mean Q1 on the batch.
    pub q_mean: f32,
}

/// One TD3 learner.
pub struct Td3 {
    /// Hyper-parameters.
    pub cfg: Td3Config,
    actor: Mlp,
    critic: Twin,
    actor_target: Mlp,
    critic_target: Twin,
    actor_opt: ModuleOptimizer,
    critic_opt: ModuleOptimizer,
    /// Critic updates done.
    pub updates: u64,
    device: Device,
    seed: (u64, u32),
}

impl Td3 {
    /// A learner for `obs_dim` → `act_dim` on `device` (the non-autodiff device; the learner trains
    /// on its autodiff view).
    pub fn new(obs_dim: usize, act_dim: usize, cfg: Td3Config, device: &Device) -> Self {
        let ad = device.clone().autodiff();
        let actor = Mlp::new(obs_dim, act_dim, cfg.hidden, &ad);
        let critic = Twin {
            q1: Mlp::new(obs_dim + act_dim, 1, cfg.hidden, &ad),
            q2: Mlp::new(obs_dim + act_dim, 1, cfg.hidden, &ad),
        };
        Td3 {
            actor_target: actor.valid(),
            critic_target: critic.valid(),
            actor,
            critic,
            actor_opt: AdamConfig::new().init(),
            critic_opt: AdamConfig::new().init(),
            updates: 0,
            cfg,
            device: device.clone(),
            seed: (0, 0),
        }
    }

    /// Keys this learner's random draws: `(seed, agent)` set apart, the update counter advancing.
    pub fn seeded(mut self, seed: u64, agent: u32) -> Self {
        self.seed = (seed, agent);
        self
    }

    /// The generator key of the current update (index space: `[0, 2³⁰)` smoothing noise,
    /// `[2³⁰, 2³¹)` replay indices).
    pub fn key(&self) -> Key {
        Key::new(self.seed.0, self.seed.1, self.updates as u32)
    }

    /// Deterministic actions `μ(s) ∈ [-1, 1]` for a batch of observations (no autodiff).
    pub fn act(&self, obs: Tensor<2>) -> Tensor<2> {
        self.actor.valid().forward(obs).tanh()
    }

    /// One critic update, and every `policy_delay`-th time an actor update and a target update.
    pub fn update(&mut self, b: &Batch) -> UpdateStats {
        let cfg = &self.cfg;
        let n = b.obs.dims()[0];
        let act_dim = b.act.dims()[1];
        // ── TD target (no gradients) ──
        let key = self.key();
        let z: Vec<f32> = (0..(n * act_dim) as u32)
            .map(|i| cfg.target_noise * normal(key, Stream::Learner, i))
            .collect();
        let eps = Tensor::<2>::from_data(TensorData::new(z, [n, act_dim]), &self.device)
            .clamp(-cfg.noise_clip, cfg.noise_clip);
        let next_act =
            (self.actor_target.forward(b.next_obs.clone()).tanh() + eps).clamp(-1.0, 1.0);
        let (t1, t2) = self.critic_target.forward(b.next_obs.clone(), next_act);
        let not_done = b.terminated.clone().neg().add_scalar(1.0);
        let y = b.reward.clone() + not_done * t1.min_pair(t2).mul_scalar(cfg.gamma);

        // ── critic ──
        let (obs, act, y) = (
            b.obs.clone().autodiff(),
            b.act.clone().autodiff(),
            y.autodiff(),
        );
        let (q1, q2) = self.critic.forward(obs.clone(), act);
        let l1 = (q1.clone() - y.clone()).powi_scalar(2).mean();
        let l2 = (q2 - y).powi_scalar(2).mean();
        let loss = (l1 + l2).mul_scalar(0.5);
        let stats_q = q1.inner().mean().into_scalar::<f32>();
        let critic_loss = loss.clone().inner().into_scalar::<f32>();
        let grads = GradientsParams::from_grads(loss.backward(), &self.critic);
        self.critic = self
            .critic_opt
            .step(cfg.critic_lr, self.critic.clone(), grads);
        self.updates += 1;

        // ── delayed actor and targets ──
        let mut actor_loss = None;
        if self.updates % cfg.policy_delay as u64 == 0 {
            let pi = self.actor.forward(obs.clone()).tanh();
            let x = Tensor::cat(vec![obs, pi.clone()], 1);
            let q = self.critic.q1.forward(x);
            let loss = match &b.demo {
                Some(demo) if cfg.bc_weight > 0.0 => {
                    // TD3+BC (Fujimoto & Gu 2021): −Q / max(mean|Q|, 1) + w · mean(demo · ‖π(s) − a‖²).
                    let scale = q.clone().inner().abs().mean().into_scalar::<f32>().max(1.0);
                    let diff = (pi - b.act.clone().autodiff()).powi_scalar(2).sum_dim(1);
                    let bc = (diff * demo.clone().autodiff()).mean();
                    q.mean().neg().div_scalar(scale) + bc.mul_scalar(cfg.bc_weight)
                }
                _ => q.mean().neg(),
            };
            actor_loss = Some(loss.clone().inner().into_scalar::<f32>());
            let grads = GradientsParams::from_grads(loss.backward(), &self.actor);
            self.actor = self.actor_opt.step(cfg.actor_lr, self.actor.clone(), grads);
            let tau = cfg.tau;
            self.actor_target = soft_update(self.actor_target.clone(), &self.actor, tau);
            self.critic_target = soft_update(self.critic_target.clone(), &self.critic, tau);
        }
        UpdateStats {
            critic_loss,
            actor_loss,
            q_mean: stats_q,
        }
    }

    /// The online actor (for saving and evaluation).
    pub fn actor(&self) -> &Mlp {
        &self.actor
    }

    /// Writes networks, targets and optimiser states into `dir` (burnpack files).
    pub fn save(&self, dir: &std::path::Path) -> Result<(), String> {
        std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
        let e = |e: burn::store::RecordError| e.to_string();
        self.actor
            .clone()
            .save_file(dir.join("actor.bpk"))
            .map_err(e)?;
        self.critic
            .clone()
            .save_file(dir.join("critic.bpk"))
            .map_err(e)?;
        self.actor_target
            .clone()
            .save_file(dir.join("actor_target.bpk"))
            .map_err(e)?;
        self.critic_target
            .clone()
            .save_file(dir.join("critic_target.bpk"))
            .map_err(e)?;
        self.actor_opt
            .to_record()
            .save(dir.join("actor_opt.bpk"))
            .map_err(e)?;
        self.critic_opt
            .to_record()
            .save(dir.join("critic_opt.bpk"))
            .map_err(e)?;
        std::fs::write(dir.join("updates"), self.updates.to_string()).map_err(|e| e.to_string())
    }

    /// Loads what [`Td3::save`] wrote (the learner must have been built with the same shapes).
    pub fn load(&mut self, dir: &std::path::Path) -> Result<(), String> {
        let e = |what: &str, err: burn::store::RecordError| {
            format!("{}: {err}", dir.join(what).display())
        };
        self.actor = self
            .actor
            .clone()
            .try_load_file(dir.join("actor.bpk"))
            .map_err(|x| e("actor.bpk", x))?;
        self.critic = self
            .critic
            .clone()
            .try_load_file(dir.join("critic.bpk"))
            .map_err(|x| e("critic.bpk", x))?;
        self.actor_target = self
            .actor_target
            .clone()
            .try_load_file(dir.join("actor_target.bpk"))
            .map_err(|x| e("actor_target.bpk", x))?;
        self.critic_target = self
            .critic_target
            .clone()
            .try_load_file(dir.join("critic_target.bpk"))
            .map_err(|x| e("critic_target.bpk", x))?;
        let rec = burn::optim::OptimizerRecord::load(dir.join("actor_opt.bpk"))
            .map_err(|x| e("actor_opt.bpk", x))?;
        self.actor_opt = self.actor_opt.clone().load_record(rec);
        let rec = burn::optim::OptimizerRecord::load(dir.join("critic_opt.bpk"))
            .map_err(|x| e("critic_opt.bpk", x))?;
        self.critic_opt = self.critic_opt.clone().load_record(rec);
        let u = std::fs::read_to_string(dir.join("updates"))
            .map_err(|x| format!("{}: {x}", dir.join("updates").display()))?;
        self.updates = u
            .trim()
            .parse()
            .map_err(|_| format!("{}: not a number", dir.join("updates").display()))?;
        Ok(())
    }

    /// Whether every parameter of the actor and critics is finite.
    pub fn is_finite(&self) -> bool {
        let mut f = Finite(true);
        self.actor.visit(&mut f);
        self.critic.visit(&mut f);
        f.0
    }
}

struct Finite(bool);

impl ModuleVisitor for Finite {
    fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
        if self.0 {
            self.0 = p.val().is_finite().all().into_scalar::<bool>();
        }
    }
}

struct Collect(HashMap<ParamId, Tensor<1>>);

impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
        self.0.insert(p.id, p.val().inner().reshape([-1]));
    }
}

struct Polyak {
    online: HashMap<ParamId, Tensor<1>>,
    tau: f32,
}

impl ModuleMapper for Polyak {
    fn map_float<const D: usize>(&mut self, p: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let src = self
            .online
            .remove(&p.id)
            .expect("target was cloned from online");
        let tau = self.tau;
        p.map(|t| {
            let shape = t.shape();
            t.mul_scalar(1.0 - tau) + src.reshape(shape).mul_scalar(tau)
        })
    }
}

/// `target ← (1 − τ) target + τ online`, keeping the target's parameter ids.
pub fn soft_update<M: Module>(target: M, online: &M, tau: f32) -> M {
    let mut c = Collect(HashMap::new());
    online.visit(&mut c);
    target.map(&mut Polyak { online: c.0, tau })
}

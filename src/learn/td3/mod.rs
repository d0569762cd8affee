//! TD3 (Fujimoto et al. 2018; paper §2.2.1, §4, Algorithm 1): one deterministic actor, twin critics,
//! target copies of all three, Adam, delayed policy updates and clipped target-policy smoothing.
//! One [`Td3`] per vehicle role. Two engines compute the same update: on a wgpu device (the GPU
//! path) burn modules trained on the device's autodiff view; on the CPU device (`Device::flex()`)
//! the hand-written update of [`crate::learn::td3::cpu`], about twice as fast as burn `flex` there and held
//! to the burn engine by `tests/learner.rs`. Both read and write the same network files.
//!
//! Networks: two hidden ReLU layers (400, 300 in the paper); the actor ends in `tanh` (actions are
//! normalised to `[-1, 1]`, mapped to thrust and rudder by the environment). The TD target
//! `y = R + D · min(Q1', Q2')(s', clip(μ'(s') + clip(ε, ±c), ±1))` takes the return `R` and the
//! discount `D` from the batch: for the one-step return `R = r` and `D = γ (1 − terminated)`, for
//! `train.td3.n_step` = k the collector's k-step sums ([`crate::learn::nstep`]). It bootstraps
//! through truncation: a time limit is not a terminal state.

pub mod batch;
pub mod cpu;
pub mod dist;

pub use batch::{Batch, UpdateStats};

use crate::config::Td3Config;
use crate::gpu::launch::host;
use std::collections::HashMap;

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::nn::{Linear, LinearConfig};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::activation::{log_softmax, relu, softmax};
use burn::tensor::{Device, Tensor, TensorData};

use crate::learn::obs_norm::ObsNorm;
use crate::sim::rng::{Key, Stream, normal};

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

    /// The parameters in visiting order (`l1.weight` `[in, out]`, `l1.bias`, `l2.…`, `l3.…`),
    /// on the host.
    pub fn params(&self) -> Vec<Vec<f32>> {
        params_of(self)
    }

    /// This network with the observation standardisation `norm` folded into its first layer
    /// ([`ObsNorm::fold`]): of the raw observation it computes what `self` computes of the
    /// standardised one.
    pub fn with_input_standardised(self, norm: &ObsNorm) -> Mlp {
        let mut p = self.params();
        let (w, rest) = p.split_at_mut(1);
        norm.fold(&mut w[0], &mut rest[0]);
        let refs: Vec<&[f32]> = p.iter().map(|v| v.as_slice()).collect();
        with_params(self, &refs)
    }

    /// Forward pass without an output activation.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        self.forward_norm(x, false)
    }

    /// Forward pass, the hidden pre-activations layer-normalised first when `norm` (the critics
    /// with `train.td3.critic_layer_norm`; [`cpu`] documents the normalisation).
    pub fn forward_norm(&self, x: Tensor<2>, norm: bool) -> Tensor<2> {
        let ln = |z: Tensor<2>| if norm { layer_norm(z) } else { z };
        let h1 = relu(ln(self.l1.forward(x)));
        self.l3.forward(relu(ln(self.l2.forward(h1))))
    }
}

/// Each row to zero mean and unit (biased) variance, ε = 1e-5, no gain or bias.
fn layer_norm(z: Tensor<2>) -> Tensor<2> {
    let centred = z.clone() - z.mean_dim(1);
    let var = centred.clone().powi_scalar(2).mean_dim(1);
    centred / var.add_scalar(1e-5).sqrt()
}

/// The twin critics, one module so one optimiser steps both.
#[derive(Module, Debug)]
pub struct Twin {
    q1: Mlp,
    q2: Mlp,
}

impl Twin {
    fn forward(&self, obs: Tensor<2>, act: Tensor<2>, norm: bool) -> (Tensor<2>, Tensor<2>) {
        let x = Tensor::cat(vec![obs, act], 1);
        (
            self.q1.forward_norm(x.clone(), norm),
            self.q2.forward_norm(x, norm),
        )
    }
}

/// The burn networks and optimisers of the autodiff engine.
struct BurnParts {
    actor: Mlp,
    critic: Twin,
    actor_target: Mlp,
    critic_target: Twin,
    actor_opt: ModuleOptimizer,
    critic_opt: ModuleOptimizer,
}

/// Which implementation of the update a learner runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LearnerEngine {
    /// burn's autodiff, on the learner's device (any device; the GPU path).
    Burn,
    /// The hand-written update of [`cpu`] on the host (about twice burn `flex`'s speed there).
    Cpu,
}

impl LearnerEngine {
    /// The engine a learner on `device` runs by default: `Cpu` on the CPU device
    /// (`Device::flex()`), `Burn` elsewhere.
    pub fn for_device(device: &Device) -> LearnerEngine {
        if *device == Device::flex() {
            LearnerEngine::Cpu
        } else {
            LearnerEngine::Burn
        }
    }
}

/// What a learner's engine does: [`Td3`] delegates to one, burn's autodiff ([`BurnParts`]) or
/// the hand-written CPU update ([`CpuParts`]). Both write and read the same checkpoint files.
trait Engine: Send {
    /// Which engine it is.
    fn kind(&self) -> LearnerEngine;
    /// Deterministic actions for a batch of observations, on `device`.
    fn act(&self, obs: Tensor<2>, act_dim: usize, device: &Device) -> Tensor<2>;
    /// The same for the target (Polyak-averaged) actor.
    fn act_target(&self, obs: Tensor<2>, act_dim: usize, device: &Device) -> Tensor<2>;
    /// The online actor's parameters in visiting order, on the host.
    fn actor_params(&self) -> Vec<Vec<f32>>;
    /// The twin critics' parameters (q1's six, then q2's), on the host.
    fn critic_params(&self) -> Vec<Vec<f32>>;
    /// Online and target networks set to these parameters.
    fn set_params(&mut self, a: Vec<Vec<f32>>, c: Vec<Vec<f32>>, dims: (usize, usize));
    /// One update.
    fn update(
        &mut self,
        cfg: &Td3Config,
        b: &Batch,
        updates: u64,
        key: Key,
        device: &Device,
    ) -> UpdateStats;
    /// Networks, targets and optimiser states into `dir`.
    fn save(&self, dir: &std::path::Path) -> Result<(), String>;
    /// What `save` wrote (by either engine).
    fn load(&mut self, dir: &std::path::Path, dims: (usize, usize)) -> Result<(), String>;
    /// Whether the actor's and the critics' parameters are finite.
    fn finite(&self) -> (bool, bool);
}

/// The hand-written CPU update ([`crate::learn::td3::cpu`]); `templates` are burn modules of the
/// same shapes on the CPU device, for reading and writing checkpoint files.
struct CpuParts {
    learner: Box<cpu::Learner>,
    templates: Box<(Mlp, Twin)>,
    /// Outputs per critic: 1, or the atoms of a distributional critic.
    width: usize,
}

/// One TD3 learner.
pub struct Td3 {
    /// Hyper-parameters.
    pub cfg: Td3Config,
    engine: Box<dyn Engine>,
    /// Critic updates done.
    pub updates: u64,
    device: Device,
    seed: (u64, u32),
    dims: (usize, usize),
    /// The observation standardisation applied ahead of both engines (`train.td3.obs_norm`;
    /// [`crate::learn::obs_norm`]); `None` until it is measured, and without the key.
    norm: Option<ObsNorm>,
}

/// The float parameters of `m` in visiting order, on the host.
fn params_of<M: Module>(m: &M) -> Vec<Vec<f32>> {
    struct Get(Vec<Vec<f32>>);
    impl ModuleVisitor for Get {
        fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
            let v = p.val().into_data().convert::<f32>().try_into_vec::<f32>();
            self.0.push(v.expect("f32 parameters"));
        }
    }
    let mut g = Get(Vec::new());
    m.visit(&mut g);
    g.0
}

/// The buffers of several parameter lists, in order, as slices.
fn slices<'a>(parts: &[&'a [Vec<f32>]]) -> Vec<&'a [f32]> {
    parts
        .iter()
        .flat_map(|p| p.iter().map(|v| v.as_slice()))
        .collect()
}

/// `m` with its float parameters replaced, in visiting order, by `params` (same shapes).
fn with_params<M: Module>(m: M, params: &[&[f32]]) -> M {
    struct Set<'a>(std::slice::Iter<'a, &'a [f32]>);
    impl ModuleMapper for Set<'_> {
        fn map_float<const D: usize>(&mut self, p: Param<Tensor<D>>) -> Param<Tensor<D>> {
            let v = self.0.next().expect("one buffer per parameter");
            p.map(|t| {
                // Keep a trained module's parameters on the autodiff graph (the new tensor does
                // not inherit it on every backend: on wgpu it did not).
                let (shape, device, grad) = (t.shape(), t.device(), t.is_require_grad());
                Tensor::from_data(TensorData::new(v.to_vec(), shape), &device)
                    .set_require_grad(grad)
            })
        }
    }
    m.map(&mut Set(params.iter()))
}

impl Td3 {
    /// A learner for `obs_dim` → `act_dim` on `device` (the non-autodiff device), with the engine
    /// [`LearnerEngine::for_device`] picks: the hand-written update on the CPU device, burn's
    /// autodiff on any other. Both engines start from the same draws of the device generator, so
    /// a seed gives the same initial networks either way.
    pub fn new(obs_dim: usize, act_dim: usize, cfg: Td3Config, device: &Device) -> Self {
        Self::with_engine(
            obs_dim,
            act_dim,
            cfg,
            device,
            LearnerEngine::for_device(device),
        )
    }

    /// A learner with the engine named: `Burn` runs on any device, the CPU included (the oracle of
    /// the CPU update's equivalence test, and the baseline of its benchmark); `Cpu` computes on
    /// the host and is meant for the CPU device.
    pub fn with_engine(
        obs_dim: usize,
        act_dim: usize,
        cfg: Td3Config,
        device: &Device,
        engine: LearnerEngine,
    ) -> Self {
        let ad = device.clone().autodiff();
        let actor = Mlp::new(obs_dim, act_dim, cfg.hidden, &ad);
        // One output per critic, or one logit per atom of a distributional critic.
        let support = dist::Support::of(&cfg);
        let width = support.map_or(1, |s| s.atoms);
        let critic = Twin {
            q1: Mlp::new(obs_dim + act_dim, width, cfg.hidden, &ad),
            q2: Mlp::new(obs_dim + act_dim, width, cfg.hidden, &ad),
        };
        let engine: Box<dyn Engine> = if engine == LearnerEngine::Burn {
            Box::new(BurnParts {
                actor_target: actor.valid(),
                critic_target: critic.valid(),
                actor,
                critic,
                actor_opt: AdamConfig::new().init(),
                critic_opt: AdamConfig::new().init(),
            })
        } else {
            let net = |m: &Mlp, i: usize, o: usize| {
                cpu::Net::from_params(params_of(m), i, o).expect("an Mlp has six parameters")
            };
            let learner = cpu::Learner::new(
                net(&actor, obs_dim, act_dim),
                net(&critic.q1, obs_dim + act_dim, width),
                net(&critic.q2, obs_dim + act_dim, width),
                cfg.critic_layer_norm,
                support,
            );
            Box::new(CpuParts {
                learner: Box::new(learner),
                templates: Box::new((actor.valid(), critic.valid())),
                width,
            })
        };
        Td3 {
            engine,
            updates: 0,
            cfg,
            device: device.clone(),
            seed: (0, 0),
            dims: (obs_dim, act_dim),
            norm: None,
        }
    }

    /// The engine this learner runs.
    pub fn engine(&self) -> LearnerEngine {
        self.engine.kind()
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
        let obs = self.standardised(obs);
        self.engine.act(obs, self.dims.1, &self.device)
    }

    /// `obs` through the observation standardisation, if one is set.
    fn standardised(&self, obs: Tensor<2>) -> Tensor<2> {
        match &self.norm {
            Some(n) => n.apply(obs),
            None => obs,
        }
    }

    /// The observation standardisation the networks see their input through, if any.
    pub fn obs_norm(&self) -> Option<&ObsNorm> {
        self.norm.as_ref()
    }

    /// Sets the observation standardisation (of this learner's observation width): from here on
    /// `act` and `update` standardise their observations before either engine sees them.
    pub fn set_obs_norm(&mut self, norm: ObsNorm) {
        assert_eq!(
            norm.dim(),
            self.dims.0,
            "statistics of the observation width"
        );
        self.norm = Some(norm);
    }

    /// Deterministic actions of `which` actor (the online one, or the target one that evaluation
    /// uses by default, `train.eval_actor`).
    pub fn act_as(&self, which: crate::config::EvalActor, obs: Tensor<2>) -> Tensor<2> {
        match which {
            crate::config::EvalActor::Online => self.act(obs),
            crate::config::EvalActor::Target => {
                let obs = self.standardised(obs);
                self.engine.act_target(obs, self.dims.1, &self.device)
            }
        }
    }

    /// The online actor's parameters in visiting order (`l1.weight`, `l1.bias`, …), on the host.
    pub fn actor_params(&self) -> Vec<Vec<f32>> {
        self.engine.actor_params()
    }

    /// The twin critics' parameters in visiting order (q1's six, then q2's), on the host.
    pub fn critic_params(&self) -> Vec<Vec<f32>> {
        self.engine.critic_params()
    }

    /// Sets the online and target networks to `other`'s online networks (same shapes; the
    /// optimiser state is untouched): two engines started from one set of weights, whatever else
    /// drew from the device generator meanwhile.
    pub fn start_from(&mut self, other: &Td3) {
        let (a, c) = (other.actor_params(), other.critic_params());
        self.engine.set_params(a, c, self.dims);
    }

    /// One critic update, and every `policy_delay`-th time an actor update and a target update.
    pub fn update(&mut self, b: &Batch) -> UpdateStats {
        let key = self.key();
        let standardised;
        let b = match &self.norm {
            Some(n) => {
                standardised = Batch {
                    obs: n.apply(b.obs.clone()),
                    next_obs: n.apply(b.next_obs.clone()),
                    ..b.clone()
                };
                &standardised
            }
            None => b,
        };
        let stats = self
            .engine
            .update(&self.cfg, b, self.updates, key, &self.device);
        self.updates += 1;
        stats
    }

    /// Writes networks, targets and optimiser states into `dir` (burnpack files: `actor.bpk`,
    /// `critic.bpk`, their `_target` twins, `actor_opt.bpk` / `critic_opt.bpk` in burn's optimiser
    /// record format, `updates`, and `obs_norm.json` where the observation is standardised). Both
    /// engines write and read the same files.
    pub fn save(&self, dir: &std::path::Path) -> Result<(), String> {
        std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
        self.engine.save(dir)?;
        if let Some(n) = &self.norm {
            n.write(dir)?;
        }
        std::fs::write(dir.join("updates"), self.updates.to_string()).map_err(|e| e.to_string())
    }

    /// Loads what [`Td3::save`] wrote, by either engine (the learner must have been built with the
    /// same shapes).
    pub fn load(&mut self, dir: &std::path::Path) -> Result<(), String> {
        self.engine.load(dir, self.dims)?;
        self.norm = ObsNorm::read(dir, self.dims.0)?;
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
        self.non_finite_file().is_none()
    }

    /// The checkpoint file (`actor.bpk`, `critic.bpk`) of the first network with a non-finite
    /// parameter, if any.
    pub fn non_finite_file(&self) -> Option<&'static str> {
        let (actor, critic) = self.engine.finite();
        if !actor {
            Some("actor.bpk")
        } else if !critic {
            Some("critic.bpk")
        } else {
            None
        }
    }
}

/// An [`Mlp`]'s parameter names in visiting order.
pub const MLP_PARAMS: [&str; 6] = [
    "l1.weight",
    "l1.bias",
    "l2.weight",
    "l2.bias",
    "l3.weight",
    "l3.bias",
];

/// Module paths of an [`Mlp`]'s parameters in visiting order, under `prefix` (`""`, `"q1."`).
fn param_paths(prefix: &str, n: usize) -> Vec<String> {
    MLP_PARAMS
        .iter()
        .take(n)
        .map(|p| format!("{prefix}{p}"))
        .collect()
}

/// Writes Adam states as burn 0.22's optimiser record (`<param id>.momentum.moment_1` /
/// `moment_2` tensors, `<id>.momentum.time` and `<id>.__rank` scalars, the module path as the id's
/// metadata), keyed by the parameter ids of `template` (the module whose files are written
/// beside it), so either engine resumes from either engine's checkpoint.
fn save_adam<M: Module>(
    path: &std::path::Path,
    template: &M,
    adams: &[(&cpu::Adam, &Vec<String>)],
) -> Result<(), String> {
    use burn::store::burn_pack::{Bytes, DType, Scalar, Tensor as PackTensor, Writer};
    struct Ids(Vec<(u64, Vec<usize>)>);
    impl ModuleVisitor for Ids {
        fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
            self.0.push((p.id.val(), p.val().dims().to_vec()));
        }
    }
    let mut ids = Ids(Vec::new());
    template.visit(&mut ids);
    let mut tensors = Vec::new();
    let mut meta = Vec::new();
    let mut k = 0;
    for (adam, paths) in adams {
        for (j, path) in paths.iter().enumerate() {
            let (id, shape) = ids.0[k].clone();
            k += 1;
            for (leaf, data) in [("moment_1", &adam.m[j]), ("moment_2", &adam.v[j])] {
                tensors.push(PackTensor::new(
                    format!("{id}.momentum.{leaf}"),
                    DType::F32,
                    shape.clone(),
                    Some(id),
                    Bytes::from_elems(data.clone()),
                ));
            }
            meta.push((id, path.clone(), shape.len(), adam.t));
        }
    }
    let mut w = Writer::new(tensors);
    for (id, path, rank, t) in meta {
        w = w
            .with_scalar(&format!("{id}.__rank"), Scalar::UInt(rank as u64))
            .with_scalar(&format!("{id}.momentum.time"), Scalar::UInt(t as u64))
            .with_metadata(&id.to_string(), &path);
    }
    w.write_to_file(path)
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// Reads one network's Adam state from a burn 0.22 optimiser record (as [`save_adam`] and burn's
/// `ModuleOptimizer::to_record` write it), finding each parameter by its module path.
fn load_adam(
    path: &std::path::Path,
    paths: &[String],
    net: &cpu::Net,
) -> Result<cpu::Adam, String> {
    use burn::store::burn_pack::Reader;
    let bad = |what: String| format!("{}: {what}", path.display());
    let r = Reader::from_file(path).map_err(|e| bad(e.to_string()))?;
    let by_path: HashMap<&str, &str> = r
        .metadata()
        .iter()
        .map(|(id, p)| (p.as_str(), id.as_str()))
        .collect();
    let (mut m, mut v, mut t) = (Vec::new(), Vec::new(), None);
    for (j, p) in paths.iter().enumerate() {
        let id = by_path
            .get(p.as_str())
            .ok_or_else(|| bad(format!("no Adam state for parameter `{p}`")))?;
        for (leaf, out) in [("moment_1", &mut m), ("moment_2", &mut v)] {
            let bytes = r
                .tensor_data(&format!("{id}.momentum.{leaf}"))
                .map_err(|e| bad(format!("`{p}` {leaf}: {e}")))?;
            let xs: Vec<f32> = bytes
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            if xs.len() != net.p[j].len() {
                return Err(bad(format!(
                    "`{p}` {leaf} has {} values, the network {}",
                    xs.len(),
                    net.p[j].len()
                )));
            }
            out.push(xs);
        }
        let steps = r
            .scalars()
            .get(&format!("{id}.momentum.time"))
            .and_then(|s| u32::try_from(*s).ok())
            .ok_or_else(|| bad(format!("`{p}`: no step count")))?;
        t = Some(steps);
    }
    Ok(cpu::Adam {
        m,
        v,
        t: t.unwrap_or(0),
    })
}

impl BurnParts {
    fn train_step(
        &mut self,
        cfg: &Td3Config,
        b: &Batch,
        updates: u64,
        key: Key,
        device: &Device,
    ) -> UpdateStats {
        let n = b.obs.dims()[0];
        let act_dim = b.act.dims()[1];
        // ── TD target (no gradients) ──
        let z: Vec<f32> = (0..(n * act_dim) as u32)
            .map(|i| cfg.target_noise * normal(key, Stream::Learner, i))
            .collect();
        let eps = Tensor::<2>::from_data(TensorData::new(z, [n, act_dim]), device)
            .clamp(-cfg.noise_clip, cfg.noise_clip);
        let next_act =
            (self.actor_target.forward(b.next_obs.clone()).tanh() + eps).clamp(-1.0, 1.0);
        let norm = cfg.critic_layer_norm;
        let support = dist::Support::of(cfg);
        let (t1, t2) = self
            .critic_target
            .forward(b.next_obs.clone(), next_act, norm);
        let y = match &support {
            // Scalar critics: R + D · min(Q1', Q2').
            None => b.reward.clone() + b.discount.clone() * t1.min_pair(t2),
            // Distributional: the lower-valued target distribution, projected ([`dist`]).
            Some(s) => {
                let z = s.row(device);
                let (p1, p2) = (softmax(t1, 1), softmax(t2, 1));
                let v1 = (p1.clone() * z.clone()).sum_dim(1);
                let v2 = (p2.clone() * z).sum_dim(1);
                let pick = v1.lower(v2).float();
                let p = p1 * pick.clone() + p2 * pick.neg().add_scalar(1.0);
                s.project(p, b.reward.clone(), b.discount.clone())
            }
        };

        // ── critic ──
        let (obs, act, y) = (
            b.obs.clone().autodiff(),
            b.act.clone().autodiff(),
            y.autodiff(),
        );
        let (q1, q2) = self.critic.forward(obs.clone(), act, norm);
        let (loss, q1) = match &support {
            None => {
                let l1 = (q1.clone() - y.clone()).powi_scalar(2).mean();
                let l2 = (q2 - y).powi_scalar(2).mean();
                ((l1 + l2).mul_scalar(0.5), q1)
            }
            Some(s) => {
                // ½ (cross-entropy of q1 + of q2) against the projected target, per row.
                let ce = |q: Tensor<2>| (log_softmax(q, 1) * y.clone()).sum_dim(1).mean().neg();
                let loss = (ce(q1.clone()) + ce(q2)).mul_scalar(0.5);
                (loss, (softmax(q1, 1) * s.row(device).autodiff()).sum_dim(1))
            }
        };
        let stats_q = q1.inner().mean().into_scalar::<f32>();
        let critic_loss = loss.clone().inner().into_scalar::<f32>();
        let grads = GradientsParams::from_grads(loss.backward(), &self.critic);
        self.critic = self
            .critic_opt
            .step(cfg.critic_lr, self.critic.clone(), grads);

        // ── delayed actor and targets ──
        let mut actor_loss = None;
        if (updates + 1).is_multiple_of(cfg.policy_delay as u64) {
            let pi = self.actor.forward(obs.clone()).tanh();
            let x = Tensor::cat(vec![obs, pi.clone()], 1);
            let q = self.critic.q1.forward_norm(x, norm);
            let q = match &support {
                None => q,
                Some(s) => (softmax(q, 1) * s.row(device).autodiff()).sum_dim(1),
            };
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

/// `m` with the parameters of `dir/file` (a burnpack file of the same module); errors name the file.
fn load_module<M: Module>(m: M, dir: &std::path::Path, file: &str) -> Result<M, String> {
    m.try_load_file(dir.join(file))
        .map_err(|e| format!("{}: {e}", dir.join(file).display()))
}

impl Engine for BurnParts {
    fn kind(&self) -> LearnerEngine {
        LearnerEngine::Burn
    }

    fn act(&self, obs: Tensor<2>, _act_dim: usize, _device: &Device) -> Tensor<2> {
        self.actor.valid().forward(obs).tanh()
    }

    fn act_target(&self, obs: Tensor<2>, _act_dim: usize, _device: &Device) -> Tensor<2> {
        self.actor_target.valid().forward(obs).tanh()
    }

    fn actor_params(&self) -> Vec<Vec<f32>> {
        params_of(&self.actor)
    }

    fn critic_params(&self) -> Vec<Vec<f32>> {
        params_of(&self.critic)
    }

    fn set_params(&mut self, a: Vec<Vec<f32>>, c: Vec<Vec<f32>>, _dims: (usize, usize)) {
        let (a, c) = (slices(&[&a]), slices(&[&c]));
        self.actor = with_params(self.actor.clone(), &a);
        self.critic = with_params(self.critic.clone(), &c);
        self.actor_target = with_params(self.actor_target.clone(), &a);
        self.critic_target = with_params(self.critic_target.clone(), &c);
    }

    fn update(
        &mut self,
        cfg: &Td3Config,
        b: &Batch,
        updates: u64,
        key: Key,
        device: &Device,
    ) -> UpdateStats {
        self.train_step(cfg, b, updates, key, device)
    }

    fn save(&self, dir: &std::path::Path) -> Result<(), String> {
        let ok = |r: Result<(), burn::store::RecordError>| r.map_err(|e| e.to_string());
        ok(self.actor.clone().save_file(dir.join("actor.bpk")))?;
        ok(self.critic.clone().save_file(dir.join("critic.bpk")))?;
        ok(self
            .actor_target
            .clone()
            .save_file(dir.join("actor_target.bpk")))?;
        ok(self
            .critic_target
            .clone()
            .save_file(dir.join("critic_target.bpk")))?;
        ok(self.actor_opt.to_record().save(dir.join("actor_opt.bpk")))?;
        ok(self.critic_opt.to_record().save(dir.join("critic_opt.bpk")))?;
        Ok(())
    }

    fn load(&mut self, dir: &std::path::Path, _dims: (usize, usize)) -> Result<(), String> {
        let e = |what: &str, err: burn::store::RecordError| {
            format!("{}: {err}", dir.join(what).display())
        };
        let p = self;
        p.actor = load_module(p.actor.clone(), dir, "actor.bpk")?;
        p.critic = load_module(p.critic.clone(), dir, "critic.bpk")?;
        p.actor_target = load_module(p.actor_target.clone(), dir, "actor_target.bpk")?;
        p.critic_target = load_module(p.critic_target.clone(), dir, "critic_target.bpk")?;
        let rec = burn::optim::OptimizerRecord::load(dir.join("actor_opt.bpk"))
            .map_err(|x| e("actor_opt.bpk", x))?;
        p.actor_opt = p.actor_opt.clone().load_record(rec);
        let rec = burn::optim::OptimizerRecord::load(dir.join("critic_opt.bpk"))
            .map_err(|x| e("critic_opt.bpk", x))?;
        p.critic_opt = p.critic_opt.clone().load_record(rec);
        Ok(())
    }

    fn finite(&self) -> (bool, bool) {
        let mut a = Finite(true);
        self.actor.visit(&mut a);
        let mut c = Finite(true);
        self.critic.visit(&mut c);
        (a.0, c.0)
    }
}

impl Engine for CpuParts {
    fn kind(&self) -> LearnerEngine {
        LearnerEngine::Cpu
    }

    fn act(&self, obs: Tensor<2>, act_dim: usize, device: &Device) -> Tensor<2> {
        let rows = obs.dims()[0];
        let x = host(obs);
        let a = self.learner.act(&x, rows);
        crate::gpu::launch::to_device(a, rows, act_dim, device)
    }

    fn act_target(&self, obs: Tensor<2>, act_dim: usize, device: &Device) -> Tensor<2> {
        let rows = obs.dims()[0];
        let x = host(obs);
        let a = self.learner.act_target(&x, rows);
        crate::gpu::launch::to_device(a, rows, act_dim, device)
    }

    fn actor_params(&self) -> Vec<Vec<f32>> {
        self.learner.actor().p.clone()
    }

    fn critic_params(&self) -> Vec<Vec<f32>> {
        let n = self.learner.nets();
        n[1].p.iter().chain(&n[2].p).cloned().collect()
    }

    fn set_params(&mut self, a: Vec<Vec<f32>>, c: Vec<Vec<f32>>, (o, i): (usize, usize)) {
        let mut c = c;
        let q2 = c.split_off(6);
        let net = |p, i, o| cpu::Net::from_params(p, i, o).expect("same shapes");
        let w = self.width;
        let (actor, q1, q2) = (net(a, o, i), net(c, o + i, w), net(q2, o + i, w));
        self.learner
            .set_nets([actor.clone(), q1.clone(), q2.clone(), actor, q1, q2]);
    }

    fn update(
        &mut self,
        cfg: &Td3Config,
        b: &Batch,
        updates: u64,
        key: Key,
        _device: &Device,
    ) -> UpdateStats {
        let (obs, act, reward) = (
            host(b.obs.clone()),
            host(b.act.clone()),
            host(b.reward.clone()),
        );
        let (next_obs, discount) = (host(b.next_obs.clone()), host(b.discount.clone()));
        let demo = b.demo.clone().map(host);
        let hb = cpu::HostBatch {
            obs: &obs,
            act: &act,
            reward: &reward,
            next_obs: &next_obs,
            discount: &discount,
            demo: demo.as_deref(),
        };
        self.learner.update(&hb, cfg, updates, key)
    }

    fn save(&self, dir: &std::path::Path) -> Result<(), String> {
        let e = |e: burn::store::RecordError| e.to_string();
        let (learner, templates) = (&self.learner, &self.templates);
        let (a, c) = (&templates.0, &templates.1);
        let [na, q1, q2, nat, q1t, q2t] = learner.nets();
        let [aa, a1, a2] = learner.adams();
        let save = |m: Result<(), burn::store::RecordError>| m.map_err(e);
        save(with_params(a.clone(), &slices(&[&na.p])).save_file(dir.join("actor.bpk")))?;
        save(with_params(c.clone(), &slices(&[&q1.p, &q2.p])).save_file(dir.join("critic.bpk")))?;
        save(with_params(a.clone(), &slices(&[&nat.p])).save_file(dir.join("actor_target.bpk")))?;
        save(
            with_params(c.clone(), &slices(&[&q1t.p, &q2t.p]))
                .save_file(dir.join("critic_target.bpk")),
        )?;
        let (pa, pq1, pq2) = (
            param_paths("", 6),
            param_paths("q1.", 6),
            param_paths("q2.", 6),
        );
        save_adam(&dir.join("actor_opt.bpk"), a, &[(aa, &pa)])?;
        save_adam(&dir.join("critic_opt.bpk"), c, &[(a1, &pq1), (a2, &pq2)])?;
        Ok(())
    }

    fn load(&mut self, dir: &std::path::Path, dims: (usize, usize)) -> Result<(), String> {
        let e = |what: &str, err: burn::store::RecordError| {
            format!("{}: {err}", dir.join(what).display())
        };
        let (learner, templates, w) = (&mut self.learner, &self.templates, self.width);
        let (a, c) = (&templates.0, &templates.1);
        let (o, i) = dims;
        let load_a = |f: &str| -> Result<cpu::Net, String> {
            let m = a.clone().try_load_file(dir.join(f)).map_err(|x| e(f, x))?;
            cpu::Net::from_params(params_of(&m), o, i)
                .ok_or_else(|| format!("{}: not an actor of this shape", dir.join(f).display()))
        };
        let load_c = |f: &str| -> Result<(cpu::Net, cpu::Net), String> {
            let m = c.clone().try_load_file(dir.join(f)).map_err(|x| e(f, x))?;
            let mut p = params_of(&m);
            let q2 = p.split_off(6);
            let bad = || format!("{}: not twin critics of this shape", dir.join(f).display());
            Ok((
                cpu::Net::from_params(p, o + i, w).ok_or_else(bad)?,
                cpu::Net::from_params(q2, o + i, w).ok_or_else(bad)?,
            ))
        };
        let actor = load_a("actor.bpk")?;
        let (q1, q2) = load_c("critic.bpk")?;
        let actor_t = load_a("actor_target.bpk")?;
        let (q1t, q2t) = load_c("critic_target.bpk")?;
        let am = load_adam(&dir.join("actor_opt.bpk"), &param_paths("", 6), &actor)?;
        let c1 = load_adam(&dir.join("critic_opt.bpk"), &param_paths("q1.", 6), &q1)?;
        let c2 = load_adam(&dir.join("critic_opt.bpk"), &param_paths("q2.", 6), &q2)?;
        learner.set_nets([actor, q1, q2, actor_t, q1t, q2t]);
        learner.set_adams([am, c1, c2]);
        Ok(())
    }

    fn finite(&self) -> (bool, bool) {
        let n = self.learner.nets();
        (n[0].is_finite(), n[1].is_finite() && n[2].is_finite())
    }
}

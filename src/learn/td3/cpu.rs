//! The CPU path's TD3 update, written out by hand: the same algorithm as the burn learner in
//! [`crate::learn::td3`] (same networks, losses, Adam, target smoothing and Polyak averaging), on plain
//! `f32` buffers with the `gemm` crate's matrix products.
//!
//! Why it exists: on burn `flex` one update at batch 256 cost 9–13 ms, about 75 % of it in matrix
//! products that each allocated and zero-filled their output, plus a K = 1 outer product (the
//! critics' last layer backwards) that took ~120 µs alone. Here every buffer is allocated once and
//! reused, biases are added by starting the product from them, the outer products are loops, the
//! critics' weight gradients are not computed in the actor step, and the twin critics run on two
//! threads. `tests/learner.rs::hand_written_cpu_update_matches_burns_autodiff` holds it to the burn
//! learner (the oracle) update by update; `trainer bench --learner` measures both (BENCHMARKS.md).
//!
//! Layout: a network's parameters are six row-major buffers in burn's visiting order —
//! `l1.weight [in, h1]`, `l1.bias [h1]`, `l2.weight [h1, h2]`, `l2.bias`, `l3.weight [h2, out]`,
//! `l3.bias` — so they move to and from the burn modules (for acting, evaluation and checkpoints)
//! by position.
//!
//! With `train.td3.critic_layer_norm` the critics normalise each hidden layer's pre-activation
//! per row (zero mean, unit variance, ε = 1e-5, no learned gain or bias) before the ReLU
//! ([`Net::norm`]); the layout is unchanged, so such a critic's files are an ordinary network's.

use crate::config::Td3Config;
use crate::learn::td3::batch::UpdateStats;
use crate::learn::td3::dist::{self, Support};
use crate::sim::rng::{Key, Stream, normal};

/// One fully connected ReLU network's parameters (see the module docs for the layout).
#[derive(Clone, Debug, PartialEq)]
pub struct Net {
    /// `[l1.w, l1.b, l2.w, l2.b, l3.w, l3.b]`.
    pub p: Vec<Vec<f32>>,
    /// `[in, h1, h2, out]`.
    pub dims: [usize; 4],
    /// Whether the hidden layers are layer-normalised before their ReLU (the critics with
    /// `train.td3.critic_layer_norm`).
    pub norm: bool,
}

impl Net {
    /// A network from its six parameter buffers; `None` when their lengths do not chain.
    pub fn from_params(p: Vec<Vec<f32>>, input: usize, output: usize) -> Option<Net> {
        if p.len() != 6 {
            return None;
        }
        let h1 = p[1].len();
        let h2 = p[3].len();
        let dims = [input, h1, h2, output];
        let ok = (0..3)
            .all(|l| p[2 * l].len() == dims[l] * dims[l + 1] && p[2 * l + 1].len() == dims[l + 1]);
        ok.then_some(Net {
            p,
            dims,
            norm: false,
        })
    }

    /// Zeros shaped like `self` (gradients, Adam moments).
    fn zeros_like(&self) -> Vec<Vec<f32>> {
        self.p.iter().map(|t| vec![0.0; t.len()]).collect()
    }

    /// Whether every parameter is finite.
    pub fn is_finite(&self) -> bool {
        self.p.iter().flatten().all(|x| x.is_finite())
    }
}

/// `c[m×n] (+)= op(a)[m×k] · op(b)[k×n]`, row-major; `op` transposes when `ta` / `tb` (then `a` is
/// stored `k×m`, `b` `n×k`); `acc` adds to `c` instead of overwriting it.
#[allow(clippy::too_many_arguments)]
fn matmul(
    c: &mut [f32],
    a: &[f32],
    b: &[f32],
    (m, k, n): (usize, usize, usize),
    ta: bool,
    tb: bool,
    acc: bool,
) {
    assert!(c.len() >= m * n && a.len() >= m * k && b.len() >= k * n);
    let (a_cs, a_rs) = if ta { (m as isize, 1) } else { (1, k as isize) };
    let (b_cs, b_rs) = if tb { (k as isize, 1) } else { (1, n as isize) };
    // SAFETY: the asserts above bound every index gemm computes from these shapes and strides.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            acc,
            a.as_ptr(),
            a_cs,
            a_rs,
            b.as_ptr(),
            b_cs,
            b_rs,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// What one forward pass keeps for its backward pass (reused between updates).
#[derive(Default)]
struct Cache {
    h1: Vec<f32>,
    h2: Vec<f32>,
    out: Vec<f32>,
    // With layer normalisation: the normalised pre-activations and each row's 1 / σ.
    n1: Vec<f32>,
    n2: Vec<f32>,
    inv1: Vec<f32>,
    inv2: Vec<f32>,
    // Backward scratch.
    d2: Vec<f32>,
    d1: Vec<f32>,
    w3t: Vec<f32>,
}

fn resize(v: &mut Vec<f32>, n: usize) {
    v.resize(n, 0.0);
}

/// `bias` added to each row of `c` (`rows × bias.len()`).
fn add_rows(c: &mut [f32], bias: &[f32], rows: usize) {
    for row in c[..rows * bias.len()].chunks_exact_mut(bias.len()) {
        for (v, b) in row.iter_mut().zip(bias) {
            *v += b;
        }
    }
}

/// `ReLU(z + b)` on each row of `c` in one pass, after a product that overwrote `c` (no bias
/// copied into each row before an accumulating product, no separate ReLU pass). `z + b` rounds
/// as an accumulating product's final `b + z` does.
fn add_rows_relu(c: &mut [f32], bias: &[f32], rows: usize) {
    for row in c[..rows * bias.len()].chunks_exact_mut(bias.len()) {
        for (v, b) in row.iter_mut().zip(bias) {
            *v = (*v + b).max(0.0);
        }
    }
}

fn relu_inplace(x: &mut [f32]) {
    for v in x {
        *v = v.max(0.0);
    }
}

/// `d ← d ⊙ [h > 0]` (ReLU's derivative), branch-free so that it vectorises.
fn relu_mask(d: &mut [f32], h: &[f32]) {
    for (d, h) in d.iter_mut().zip(h) {
        *d = if *h > 0.0 { *d } else { 0.0 };
    }
}

/// Layer normalisation's epsilon (burn's `LayerNorm` default).
const LN_EPS: f32 = 1e-5;

/// Each row of `z` (`rows × n`) normalised in place to zero mean and unit (biased) variance;
/// the normalised rows are also copied to `xhat`, each row's `1 / √(var + ε)` to `inv`.
fn layer_norm(z: &mut [f32], rows: usize, xhat: &mut Vec<f32>, inv: &mut Vec<f32>) {
    let n = z.len() / rows;
    resize(inv, rows);
    for r in 0..rows {
        let row = &mut z[r * n..(r + 1) * n];
        let mean = row.iter().sum::<f32>() / n as f32;
        let var = row.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / n as f32;
        let k = 1.0 / (var + LN_EPS).sqrt();
        row.iter_mut().for_each(|v| *v = (*v - mean) * k);
        inv[r] = k;
    }
    xhat.clear();
    xhat.extend_from_slice(z);
}

/// The backward pass of [`layer_norm`]: `d` (`dL/dx̂`, `rows × n`) becomes `dL/dz` in place,
/// `(1/σ) · (d − mean(d) − x̂ · mean(d ⊙ x̂))` per row.
fn layer_norm_backward(d: &mut [f32], xhat: &[f32], inv: &[f32], rows: usize) {
    let n = d.len() / rows;
    for r in 0..rows {
        let (dr, xr) = (&mut d[r * n..(r + 1) * n], &xhat[r * n..(r + 1) * n]);
        let md = dr.iter().sum::<f32>() / n as f32;
        let mdx = dr.iter().zip(xr).map(|(d, x)| d * x).sum::<f32>() / n as f32;
        for (d, x) in dr.iter_mut().zip(xr) {
            *d = inv[r] * (*d - md - x * mdx);
        }
    }
}

/// `x (rows × in) → out (rows × out)`, keeping the hidden activations in `c`.
fn forward(net: &Net, x: &[f32], rows: usize, c: &mut Cache) {
    let [i, h1, h2, o] = net.dims;
    let p = &net.p;
    resize(&mut c.h1, rows * h1);
    resize(&mut c.h2, rows * h2);
    resize(&mut c.out, rows * o);
    matmul(&mut c.h1, x, &p[0], (rows, i, h1), false, false, false);
    if net.norm {
        add_rows(&mut c.h1, &p[1], rows);
        layer_norm(&mut c.h1, rows, &mut c.n1, &mut c.inv1);
        relu_inplace(&mut c.h1);
    } else {
        add_rows_relu(&mut c.h1, &p[1], rows);
    }
    matmul(&mut c.h2, &c.h1, &p[2], (rows, h1, h2), false, false, false);
    if net.norm {
        add_rows(&mut c.h2, &p[3], rows);
        layer_norm(&mut c.h2, rows, &mut c.n2, &mut c.inv2);
        relu_inplace(&mut c.h2);
    } else {
        add_rows_relu(&mut c.h2, &p[3], rows);
    }
    matmul(&mut c.out, &c.h2, &p[4], (rows, h2, o), false, false, false);
    add_rows(&mut c.out, &p[5], rows);
}

/// Column sums of `d` (`rows × n`) into `g`.
fn col_sums(g: &mut [f32], d: &[f32], rows: usize) {
    let n = g.len();
    g.fill(0.0);
    for r in 0..rows {
        for (gj, dj) in g.iter_mut().zip(&d[r * n..(r + 1) * n]) {
            *gj += dj;
        }
    }
}

/// Backward pass of the last [`forward`] of `net` on `x`, from `dout` (`rows × out`). Writes the
/// parameter gradients into `grads` when given, and the input gradient's columns `from..` into
/// `dx` (`rows × (in − from)`) when given.
fn backward(
    net: &Net,
    x: &[f32],
    rows: usize,
    c: &mut Cache,
    dout: &[f32],
    mut grads: Option<&mut [Vec<f32>]>,
    dx: Option<(&mut [f32], usize)>,
) {
    let [i, h1, h2, o] = net.dims;
    let p = &net.p;
    if let Some(g) = grads.as_deref_mut() {
        matmul(&mut g[4], &c.h2, dout, (h2, rows, o), true, false, false);
        col_sums(&mut g[5], dout, rows);
    }
    // d2 = dout · W3ᵀ ⊙ [h2 > 0]: an outer product for out ≤ 2, as a loop over W3ᵀ's rows; a
    // matrix product for the many outputs of a distributional critic.
    resize(&mut c.d2, rows * h2);
    if o > 2 {
        matmul(&mut c.d2, dout, &p[4], (rows, o, h2), false, true, false);
        relu_mask(&mut c.d2, &c.h2);
    } else {
        resize(&mut c.w3t, o * h2);
        for j in 0..h2 {
            for k in 0..o {
                c.w3t[k * h2 + j] = p[4][j * o + k];
            }
        }
        for r in 0..rows {
            let d2 = &mut c.d2[r * h2..(r + 1) * h2];
            d2.fill(0.0);
            for k in 0..o {
                let g = dout[r * o + k];
                for (d, w) in d2.iter_mut().zip(&c.w3t[k * h2..(k + 1) * h2]) {
                    *d += g * w;
                }
            }
            relu_mask(d2, &c.h2[r * h2..(r + 1) * h2]);
        }
    }
    if net.norm {
        layer_norm_backward(&mut c.d2, &c.n2, &c.inv2, rows);
    }
    if let Some(g) = grads.as_deref_mut() {
        matmul(&mut g[2], &c.h1, &c.d2, (h1, rows, h2), true, false, false);
        col_sums(&mut g[3], &c.d2, rows);
    }
    resize(&mut c.d1, rows * h1);
    matmul(&mut c.d1, &c.d2, &p[2], (rows, h2, h1), false, true, false);
    relu_mask(&mut c.d1, &c.h1);
    if net.norm {
        layer_norm_backward(&mut c.d1, &c.n1, &c.inv1, rows);
    }
    if let Some(g) = grads {
        matmul(&mut g[0], x, &c.d1, (i, rows, h1), true, false, false);
        col_sums(&mut g[1], &c.d1, rows);
    }
    if let Some((dx, from)) = dx {
        // dx[:, from..] = d1 · W1[from.., :]ᵀ.
        let w = &p[0][from * h1..];
        matmul(dx, &c.d1, w, (rows, h1, i - from), false, true, false);
    }
}

/// Adam as burn 0.22's (β 0.9 / 0.999, ε 1e-5 scaled by the bias correction, no weight decay).
#[derive(Clone, Debug, PartialEq)]
pub struct Adam {
    /// First moments, shaped like the parameters.
    pub m: Vec<Vec<f32>>,
    /// Second moments.
    pub v: Vec<Vec<f32>>,
    /// Steps taken.
    pub t: u32,
}

const BETA1: f32 = 0.9;
const BETA2: f32 = 0.999;
const EPS: f32 = 1e-5;

impl Adam {
    fn new(net: &Net) -> Adam {
        Adam {
            m: net.zeros_like(),
            v: net.zeros_like(),
            t: 0,
        }
    }

    fn step(&mut self, net: &mut Net, grads: &[Vec<f32>], lr: f32) {
        self.t += 1;
        let t = self.t as i32;
        let bc2 = (1.0 - BETA2.powi(t)).sqrt();
        let factor = bc2 / (1.0 - BETA1.powi(t));
        let eps = EPS * bc2;
        for (((p, g), m), v) in net
            .p
            .iter_mut()
            .zip(grads)
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            for (((p, g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
                *m = BETA1 * *m + (1.0 - BETA1) * g;
                *v = BETA2 * *v + (1.0 - BETA2) * g * g;
                *p -= lr * (*m * factor / (v.sqrt() + eps));
            }
        }
    }
}

/// `tanh(net(x))` for `rows` observations.
fn act_of(net: &Net, x: &[f32], rows: usize) -> Vec<f32> {
    let mut c = Cache::default();
    forward(net, x, rows, &mut c);
    c.out.iter_mut().for_each(|v| *v = v.tanh());
    c.out
}

/// `target ← (1 − τ) target + τ online`.
fn polyak(target: &mut Net, online: &Net, tau: f32) {
    for (t, o) in target.p.iter_mut().zip(&online.p) {
        for (t, o) in t.iter_mut().zip(o) {
            *t = *t * (1.0 - tau) + o * tau;
        }
    }
}

/// One critic with its optimiser and scratch.
struct Critic {
    net: Net,
    adam: Adam,
    grads: Vec<Vec<f32>>,
    cache: Cache,
    dq: Vec<f32>,
    /// A distributional critic's softmax of the last forward.
    probs: Vec<f32>,
}

impl Critic {
    fn new(net: Net) -> Critic {
        Critic {
            adam: Adam::new(&net),
            grads: net.zeros_like(),
            net,
            cache: Cache::default(),
            dq: Vec::new(),
            probs: Vec::new(),
        }
    }

    /// Forward on `x`, the gradient of `½·mean((q − y)²)` (of `½·mean cross-entropy` against the
    /// target distributions `y`, `rows × A`, for a distributional critic with atom values `z`), an
    /// Adam step; returns (`Σ(q − y)²` or `Σ cross-entropy`, `Σ Q`) before the step.
    fn train(
        &mut self,
        x: &[f32],
        y: &[f32],
        rows: usize,
        lr: f32,
        z: Option<&[f32]>,
    ) -> (f64, f64) {
        forward(&self.net, x, rows, &mut self.cache);
        let (mut se, mut sq) = (0.0f64, 0.0f64);
        if let Some(z) = z {
            let a = z.len();
            resize(&mut self.dq, rows * a);
            self.probs.clear();
            self.probs.extend_from_slice(&self.cache.out);
            dist::softmax_rows(&mut self.probs, a);
            for r in 0..rows {
                let (q, p, m) = (
                    &self.cache.out[r * a..(r + 1) * a],
                    &self.probs[r * a..(r + 1) * a],
                    &y[r * a..(r + 1) * a],
                );
                // log Σ exp(q) = max − log softmax(q)_argmax (the softmax is ≥ 1/A there, so its
                // logarithm is finite): one logarithm per row instead of a second pass of exp.
                let (top_i, top) =
                    q.iter()
                        .copied()
                        .enumerate()
                        .fold((0, f32::NEG_INFINITY), |best, (i, v)| {
                            if v > best.1 { (i, v) } else { best }
                        });
                let lse = top - p[top_i].ln();
                // −Σ m (q − lse) = lse·Σ m − Σ m q.
                let ce = lse * dist::sum(m) - dist::dot(m, q);
                se += ce as f64;
                sq += dist::expected(p, z) as f64;
                // d/dq of ½·mean cross-entropy = ½ (softmax − m) / rows (Σ m = 1).
                for i in 0..a {
                    self.dq[r * a + i] = 0.5 * (p[i] - m[i]) / rows as f32;
                }
            }
        } else {
            resize(&mut self.dq, rows);
            for r in 0..rows {
                let e = self.cache.out[r] - y[r];
                se += (e as f64) * (e as f64);
                sq += self.cache.out[r] as f64;
                // d/dq of ½·(mean e₁² + mean e₂²) = e / rows.
                self.dq[r] = e / rows as f32;
            }
        }
        backward(
            &self.net,
            x,
            rows,
            &mut self.cache,
            &self.dq,
            Some(&mut self.grads),
            None,
        );
        self.adam.step(&mut self.net, &self.grads, lr);
        (se, sq)
    }
}

/// The learner's state: online and target networks, optimisers, scratch.
pub struct Learner {
    actor: Net,
    actor_target: Net,
    critics: [Critic; 2],
    critic_targets: [Net; 2],
    actor_adam: Adam,
    actor_grads: Vec<Vec<f32>>,
    parts: [ActorPart; 2],
    half_cache: [Cache; 2],
    target_cache: [Cache; 2],
    // Per-update buffers.
    x: Vec<f32>,
    y: Vec<f32>,
    pi: Vec<f32>,
    /// Whether the critics (and their targets) are layer-normalised.
    critic_norm: bool,
    /// A distributional critic's support and its atom values ([`dist`]); `None` for scalar critics.
    support: Option<(Support, Vec<f32>)>,
    /// The target critics' softmax, per critic.
    target_probs: [Vec<f32>; 2],
}

/// Row ranges of the two halves of a batch.
fn halves(rows: usize) -> [(usize, usize); 2] {
    let h = rows / 2;
    [(0, h), (h, rows)]
}

/// One half-batch's share of the actor step, with its own scratch and gradient buffers.
#[derive(Default)]
struct ActorPart {
    actor: Cache,
    q: Cache,
    x: Vec<f32>,
    pi: Vec<f32>,
    dpi: Vec<f32>,
    dpi_q: Vec<f32>,
    dq: Vec<f32>,
    grads: Vec<Vec<f32>>,
    /// A distributional critic's softmax and expected values per row.
    probs: Vec<f32>,
    values: Vec<f32>,
}

impl ActorPart {
    /// `π(s)` and `Q1(s, π(s))` on rows `r0..r1` (the expected value over the atom values `z`
    /// of a distributional critic); returns (`Σ Q`, `Σ |Q|`, `Σ demo·‖π − a‖²`).
    fn forward(
        &mut self,
        actor: &Net,
        q1: &Net,
        b: &HostBatch,
        (r0, r1): (usize, usize),
        bc_weight: f32,
        z: Option<&[f32]>,
    ) -> (f64, f64, f64) {
        let rows = r1 - r0;
        let o = actor.dims[0];
        let a = actor.dims[3];
        let obs = &b.obs[r0 * o..r1 * o];
        forward(actor, obs, rows, &mut self.actor);
        self.pi.clear();
        self.pi.extend(self.actor.out.iter().map(|v| v.tanh()));
        concat(&mut self.x, obs, &self.pi, rows);
        forward(q1, &self.x, rows, &mut self.q);
        if let Some(z) = z {
            self.probs.clear();
            self.probs.extend_from_slice(&self.q.out);
            dist::softmax_rows(&mut self.probs, z.len());
            self.values.clear();
            let values = self
                .probs
                .chunks_exact(z.len())
                .map(|p| dist::expected(p, z));
            self.values.extend(values);
        } else {
            self.values.clear();
            self.values.extend_from_slice(&self.q.out);
        }
        let sq = self.values.iter().map(|v| *v as f64).sum();
        let sa = self.values.iter().map(|v| v.abs() as f64).sum();
        let mut bc = 0.0f64;
        if let (Some(demo), true) = (b.demo, bc_weight > 0.0) {
            for r in 0..rows {
                for k in 0..a {
                    let d = self.pi[r * a + k] - b.act[(r0 + r) * a + k];
                    bc += (demo[r0 + r] * d * d) as f64;
                }
            }
        }
        (sq, sa, bc)
    }

    /// The actor's parameter gradients on rows `r0..r1` into `self.grads`, given `dL/dQ` per row
    /// (`dq`) and the behaviour-cloning weight (`bc_w`, 0 = none) over a batch of `total` rows;
    /// `z` as in [`ActorPart::forward`].
    #[allow(clippy::too_many_arguments)]
    fn backward(
        &mut self,
        actor: &Net,
        q1: &Net,
        b: &HostBatch,
        (r0, r1): (usize, usize),
        dq: f32,
        bc_w: f32,
        total: usize,
        z: Option<&[f32]>,
    ) {
        let rows = r1 - r0;
        let o = actor.dims[0];
        let a = actor.dims[3];
        if self.grads.is_empty() {
            self.grads = actor.zeros_like();
        }
        if rows == 0 {
            self.grads.iter_mut().for_each(|g| g.fill(0.0));
            return;
        }
        self.dq.clear();
        match z {
            None => self.dq.resize(rows, dq),
            // dQ/dlogit_i = p_i (z_i − Q).
            Some(z) => {
                for (p, q) in self.probs.chunks_exact(z.len()).zip(&self.values) {
                    self.dq
                        .extend(p.iter().zip(z).map(|(p, zi)| dq * p * (zi - q)));
                }
            }
        }
        resize(&mut self.dpi_q, rows * a);
        backward(
            q1,
            &self.x,
            rows,
            &mut self.q,
            &self.dq,
            None,
            Some((&mut self.dpi_q, o)),
        );
        // dL/dπ = the Q term + w · demo · 2(π − a) / total; through tanh: · (1 − π²).
        resize(&mut self.dpi, rows * a);
        for r in 0..rows {
            let demo = b.demo.map_or(0.0, |d| d[r0 + r]);
            for k in 0..a {
                let i = r * a + k;
                let p = self.pi[i];
                let bc = bc_w * demo * 2.0 * (p - b.act[(r0 + r) * a + k]) / total as f32;
                self.dpi[i] = (self.dpi_q[i] + bc) * (1.0 - p * p);
            }
        }
        backward(
            actor,
            &b.obs[r0 * o..r1 * o],
            rows,
            &mut self.actor,
            &self.dpi,
            Some(&mut self.grads),
            None,
        );
    }
}

/// A mini-batch on the host, row-major.
pub struct HostBatch<'a> {
    /// `rows × obs`.
    pub obs: &'a [f32],
    /// `rows × act`.
    pub act: &'a [f32],
    /// `rows`.
    pub reward: &'a [f32],
    /// `rows × obs`.
    pub next_obs: &'a [f32],
    /// `rows`: the bootstrap factor (`γ^k`, 0 where the episode terminated; [`crate::learn::td3::Batch::discount`]).
    pub discount: &'a [f32],
    /// `rows`, 1 = a demonstration's action.
    pub demo: Option<&'a [f32]>,
}

/// `[obs | act]` rows.
fn concat(out: &mut Vec<f32>, obs: &[f32], act: &[f32], rows: usize) {
    let o = obs.len() / rows;
    let a = act.len() / rows;
    out.clear();
    for r in 0..rows {
        out.extend_from_slice(&obs[r * o..(r + 1) * o]);
        out.extend_from_slice(&act[r * a..(r + 1) * a]);
    }
}

impl Learner {
    /// A learner from initial networks (the targets start as copies); `critic_norm` makes the
    /// critics layer-normalised ([`Net::norm`]); `support` makes them distributional (their
    /// outputs are its atoms' logits).
    pub fn new(
        actor: Net,
        mut q1: Net,
        mut q2: Net,
        critic_norm: bool,
        support: Option<Support>,
    ) -> Learner {
        q1.norm = critic_norm;
        q2.norm = critic_norm;
        Learner {
            actor_target: actor.clone(),
            critic_targets: [q1.clone(), q2.clone()],
            actor_adam: Adam::new(&actor),
            actor_grads: actor.zeros_like(),
            actor,
            critics: [Critic::new(q1), Critic::new(q2)],
            parts: Default::default(),
            half_cache: Default::default(),
            target_cache: Default::default(),
            x: Vec::new(),
            y: Vec::new(),
            pi: Vec::new(),
            critic_norm,
            support: support.map(|s| (s, s.values())),
            target_probs: Default::default(),
        }
    }

    /// The online actor.
    pub fn actor(&self) -> &Net {
        &self.actor
    }

    /// Deterministic actions `tanh(μ(x))` of the online actor for `rows` observations.
    pub fn act(&self, x: &[f32], rows: usize) -> Vec<f32> {
        act_of(&self.actor, x, rows)
    }

    /// Deterministic actions of the target (Polyak-averaged) actor.
    pub fn act_target(&self, x: &[f32], rows: usize) -> Vec<f32> {
        act_of(&self.actor_target, x, rows)
    }

    /// The networks in checkpoint order: actor, q1, q2, actor target, q1 target, q2 target.
    pub fn nets(&self) -> [&Net; 6] {
        [
            &self.actor,
            &self.critics[0].net,
            &self.critics[1].net,
            &self.actor_target,
            &self.critic_targets[0],
            &self.critic_targets[1],
        ]
    }

    /// Replaces the networks (same order as [`Learner::nets`]); the critics keep this learner's
    /// normalisation.
    pub fn set_nets(&mut self, [a, mut q1, mut q2, at, mut q1t, mut q2t]: [Net; 6]) {
        for q in [&mut q1, &mut q2, &mut q1t, &mut q2t] {
            q.norm = self.critic_norm;
        }
        self.actor = a;
        self.critics[0].net = q1;
        self.critics[1].net = q2;
        self.actor_target = at;
        self.critic_targets = [q1t, q2t];
    }

    /// The optimiser states: actor, q1, q2.
    pub fn adams(&self) -> [&Adam; 3] {
        [
            &self.actor_adam,
            &self.critics[0].adam,
            &self.critics[1].adam,
        ]
    }

    /// Replaces the optimiser states (same order as [`Learner::adams`]).
    pub fn set_adams(&mut self, [a, q1, q2]: [Adam; 3]) {
        self.actor_adam = a;
        self.critics[0].adam = q1;
        self.critics[1].adam = q2;
    }

    /// One TD3 update (the same schedule as [`crate::learn::td3::Td3::update`]; `updates` is the count
    /// before this one, `key` the update's generator key).
    pub fn update(
        &mut self,
        b: &HostBatch,
        cfg: &Td3Config,
        updates: u64,
        key: Key,
    ) -> UpdateStats {
        let rows = b.reward.len();
        let obs_dim = b.obs.len() / rows;
        // ── TD target ──
        let hv = halves(rows);
        let (at, [c0, c1]) = (&self.actor_target, &mut self.half_cache);
        let obs_rows = |(r0, r1): (usize, usize)| &b.next_obs[r0 * obs_dim..r1 * obs_dim];
        rayon::join(
            || forward(at, obs_rows(hv[0]), hv[0].1 - hv[0].0, c0),
            || forward(at, obs_rows(hv[1]), hv[1].1 - hv[1].0, c1),
        );
        let mut next_act = std::mem::take(&mut self.pi);
        next_act.clear();
        next_act.extend_from_slice(&c0.out);
        next_act.extend_from_slice(&c1.out);
        for (i, a) in next_act.iter_mut().enumerate() {
            let e = (cfg.target_noise * normal(key, Stream::Learner, i as u32))
                .clamp(-cfg.noise_clip, cfg.noise_clip);
            *a = (a.tanh() + e).clamp(-1.0, 1.0);
        }
        concat(&mut self.x, b.next_obs, &next_act, rows);
        self.pi = next_act;
        let [c1, c2] = &mut self.target_cache;
        let x = &self.x;
        let [t1n, t2n] = &self.critic_targets;
        rayon::join(|| forward(t1n, x, rows, c1), || forward(t2n, x, rows, c2));
        if let Some((s, z)) = &self.support {
            // The lower-valued target distribution, projected ([`dist`]).
            let a = s.atoms;
            let [p1, p2] = &mut self.target_probs;
            for (p, c) in [(&mut *p1, &*c1), (&mut *p2, &*c2)] {
                p.clear();
                p.extend_from_slice(&c.out);
                dist::softmax_rows(p, a);
            }
            resize(&mut self.y, rows * a);
            for r in 0..rows {
                let (q1, q2) = (&p1[r * a..(r + 1) * a], &p2[r * a..(r + 1) * a]);
                let p = if dist::expected(q1, z) < dist::expected(q2, z) {
                    q1
                } else {
                    q2
                };
                let out = &mut self.y[r * a..(r + 1) * a];
                s.project_row(z, p, b.reward[r], b.discount[r], out);
            }
        } else {
            resize(&mut self.y, rows);
            for r in 0..rows {
                let t = c1.out[r].min(c2.out[r]);
                self.y[r] = b.reward[r] + b.discount[r] * t;
            }
        }

        // ── critics, on two threads ──
        concat(&mut self.x, b.obs, b.act, rows);
        let lr = cfg.critic_lr as f32;
        let (x, y) = (&self.x, &self.y);
        let z = self.support.as_ref().map(|(_, z)| z.as_slice());
        let [k1, k2] = &mut self.critics;
        let ((se1, sq1), (se2, _)) = rayon::join(
            || k1.train(x, y, rows, lr, z),
            || k2.train(x, y, rows, lr, z),
        );
        let n = rows as f64;
        let critic_loss = (0.5 * (se1 / n + se2 / n)) as f32;
        let q_mean = (sq1 / n) as f32;

        // ── delayed actor and targets: the batch in two halves, one thread each ──
        let mut actor_loss = None;
        if (updates + 1).is_multiple_of(cfg.policy_delay as u64) {
            let halves = halves(rows);
            let (actor, q1) = (&self.actor, &self.critics[0].net);
            let [p0, p1] = &mut self.parts;
            let sums = rayon::join(
                || p0.forward(actor, q1, b, halves[0], cfg.bc_weight, z),
                || p1.forward(actor, q1, b, halves[1], cfg.bc_weight, z),
            );
            let (sq, sa, bc) = (
                sums.0.0 + sums.1.0,
                sums.0.1 + sums.1.1,
                sums.0.2 + sums.1.2,
            );
            let mean_q = (sq / n) as f32;
            let bc_on = b.demo.is_some() && cfg.bc_weight > 0.0;
            // TD3+BC: −Q / max(mean|Q|, 1) + w · mean(demo · ‖π(s) − a‖²); plain TD3: −mean Q.
            let (scale, loss) = if bc_on {
                let scale = ((sa / n) as f32).max(1.0);
                (scale, -mean_q / scale + (bc / n) as f32 * cfg.bc_weight)
            } else {
                (1.0, -mean_q)
            };
            actor_loss = Some(loss);
            let dq = -1.0 / (rows as f32 * scale);
            let bc_w = if bc_on { cfg.bc_weight } else { 0.0 };
            rayon::join(
                || p0.backward(actor, q1, b, halves[0], dq, bc_w, rows, z),
                || p1.backward(actor, q1, b, halves[1], dq, bc_w, rows, z),
            );
            for (g, (g0, g1)) in self
                .actor_grads
                .iter_mut()
                .zip(p0.grads.iter().zip(&p1.grads))
            {
                for (g, (a, b)) in g.iter_mut().zip(g0.iter().zip(g1)) {
                    *g = a + b;
                }
            }
            self.actor_adam
                .step(&mut self.actor, &self.actor_grads, cfg.actor_lr as f32);
            polyak(&mut self.actor_target, &self.actor, cfg.tau);
            for (t, c) in self.critic_targets.iter_mut().zip(&self.critics) {
                polyak(t, &c.net, cfg.tau);
            }
        }
        UpdateStats {
            critic_loss,
            actor_loss,
            q_mean,
        }
    }
}

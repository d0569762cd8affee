//! The distributional (C51) critic's support and its categorical projection (Bellemare, Dabney &
//! Munos 2017; as FastTD3 uses it in TD3), shared by both learner engines
//! (`train.td3.critic_atoms`; MODEL.md, "Distributional critics").
//!
//! A distributional critic outputs `A` logits per row; their softmax `p` is the probability of
//! the return taking the atom values `z_i = v_min + i·Δz`, `Δz = (v_max − v_min)/(A − 1)`, and
//! `Q = Σ p_i z_i`. The TD target of a row with return `R` and bootstrap factor `D` is the target
//! critic's distribution moved to `R + D·z_j`, clipped to the support, and split between the two
//! nearest atoms in proportion to closeness: atom `i` receives `Σ_j p_j · max(0, 1 − |T_j − z_i|/Δz)`,
//! `T_j = clamp(R + D·z_j, v_min, v_max)`. That one formula is the usual lower/upper split,
//! including a `T_j` that lands on an atom, so the burn engine (dense, on the device) and the CPU
//! engine (the two neighbours only) compute the same numbers. The projection keeps the mass (1)
//! and, while nothing is clipped, the mean (`R + D·Q`).
//!
//! Of the twin target critics, the one whose expected value is lower supplies the target
//! distribution of both (the distributional form of TD3's `min(Q1', Q2')`); the critics minimise
//! the cross-entropy `−Σ m_i log softmax(q)_i`; the actor ascends `Q1 = Σ softmax(q1)_i z_i`.

use crate::config::Td3Config;
use burn::tensor::{Device, Tensor, TensorData};

/// The atoms of a distributional critic.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Support {
    /// Number of atoms `A` (≥ 2).
    pub atoms: usize,
    /// The smallest atom.
    pub v_min: f32,
    /// The largest atom.
    pub v_max: f32,
}

impl Support {
    /// The support `cfg` asks for, `None` for scalar critics (`critic_atoms = 0`).
    pub fn of(cfg: &Td3Config) -> Option<Support> {
        (cfg.critic_atoms >= 2).then_some(Support {
            atoms: cfg.critic_atoms as usize,
            v_min: cfg.critic_v_min,
            v_max: cfg.critic_v_max,
        })
    }

    /// The spacing of the atoms.
    pub fn dz(&self) -> f32 {
        (self.v_max - self.v_min) / (self.atoms - 1) as f32
    }

    /// The atom values `z_0 … z_{A−1}`.
    pub fn values(&self) -> Vec<f32> {
        let dz = self.dz();
        (0..self.atoms)
            .map(|i| self.v_min + i as f32 * dz)
            .collect()
    }

    /// The atom values as a `[1, A]` row on `device`.
    pub fn row(&self, device: &Device) -> Tensor<2> {
        Tensor::from_data(TensorData::new(self.values(), [1, self.atoms]), device)
    }

    /// Host: the projection of one row's distribution `p` (length `A`) after the return `r` and
    /// the bootstrap factor `d` into `out` (length `A`, overwritten); `z` are [`Support::values`].
    pub fn project_row(&self, z: &[f32], p: &[f32], r: f32, d: f32, out: &mut [f32]) {
        let dz = self.dz();
        out.fill(0.0);
        for (zj, pj) in z.iter().zip(p) {
            let t = (r + d * zj).clamp(self.v_min, self.v_max);
            // Only the two atoms within Δz of t get a positive weight.
            // t ≥ v_min, so truncation is the floor (and needs no `floorf` call).
            let b = ((t - self.v_min) / dz) as isize;
            for i in [b, b + 1] {
                if i < 0 || i as usize >= self.atoms {
                    continue;
                }
                let w = (1.0 - (t - z[i as usize]).abs() / dz).max(0.0);
                out[i as usize] += pj * w;
            }
        }
    }

    /// Device: the projection of each row of `p` (`[n, A]`) after the returns `r` and bootstrap
    /// factors `d` (`[n, 1]` each), `[n, A]` (the dense form of [`Support::project_row`]).
    pub fn project(&self, p: Tensor<2>, r: Tensor<2>, d: Tensor<2>) -> Tensor<2> {
        let [n, a] = p.dims();
        let z = self.row(&p.device());
        let t = (r + d * z.clone()).clamp(self.v_min, self.v_max);
        let w = (t.reshape([n, a, 1]) - z.reshape([1, 1, a]))
            .abs()
            .div_scalar(self.dz())
            .neg()
            .add_scalar(1.0)
            .clamp_min(0.0);
        (w * p.reshape([n, a, 1])).sum_dim(1).reshape([n, a])
    }
}

/// Host: each row of `logits` (`rows × A`) to its softmax, in place.
pub fn softmax_rows(x: &mut [f32], atoms: usize) {
    for row in x.chunks_exact_mut(atoms) {
        let m = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        row.iter_mut().for_each(|v| *v = exp(*v - m));
        let s = sum(row);
        row.iter_mut().for_each(|v| *v /= s);
    }
}

/// Host: `Σ p_i z_i` of one row.
pub fn expected(p: &[f32], z: &[f32]) -> f32 {
    dot(p, z)
}

/// Lanes of the partial sums in [`sum`] and [`dot`].
const LANES: usize = 8;

/// `Σ x_i` as eight interleaved partial sums, added pairwise at the end: the compiler vectorises
/// this, while one running sum it may not reorder (IEEE addition is not associative).
pub fn sum(x: &[f32]) -> f32 {
    let mut acc = [0.0f32; LANES];
    let chunks = x.chunks_exact(LANES);
    let rest = chunks.remainder();
    for c in chunks {
        for (a, v) in acc.iter_mut().zip(c) {
            *a += v;
        }
    }
    fold_lanes(acc) + rest.iter().sum::<f32>()
}

/// `Σ x_i y_i` over the shorter of the two, in the lanes of [`sum`].
pub fn dot(x: &[f32], y: &[f32]) -> f32 {
    let n = x.len().min(y.len());
    let (x, y) = (&x[..n], &y[..n]);
    let mut acc = [0.0f32; LANES];
    let (cx, cy) = (x.chunks_exact(LANES), y.chunks_exact(LANES));
    let tail: f32 = cx
        .remainder()
        .iter()
        .zip(cy.remainder())
        .map(|(a, b)| a * b)
        .sum();
    for (a, b) in cx.zip(cy) {
        for ((s, a), b) in acc.iter_mut().zip(a).zip(b) {
            *s += a * b;
        }
    }
    fold_lanes(acc) + tail
}

fn fold_lanes(a: [f32; LANES]) -> f32 {
    ((a[0] + a[4]) + (a[1] + a[5])) + ((a[2] + a[6]) + (a[3] + a[7]))
}

/// `e^x` for the softmaxes (their arguments are ≤ 0), without a call into libm, so that the loops
/// over a row's atoms vectorise (the calls were 12 % of a C51 training's time, BENCHMARKS.md):
/// `e^x = 2^n · e^f` with `n` the integer nearest `x / ln 2` and `|f| ≤ ln 2 / 2`, `e^f` by its
/// Taylor polynomial of degree 7 (truncation below 1e-8 of the value). Within a few units in the
/// last place of `f32::exp` down to −87 (tested); below that (under the smallest normal float) 0,
/// above 88 infinity; NaN stays NaN.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    const LO: f32 = -87.0;
    const HI: f32 = 88.0;
    // ln 2 as a 9-bit head (n · head is exact for |n| ≤ 127) and the rest.
    const LN2_HEAD: f32 = 0.693_359_375;
    const LN2_TAIL: f32 = -2.121_944_4e-4;
    // Adding 1.5 · 2^23 rounds a float of magnitude < 2^22 to an integer (and subtracting it again).
    const ROUND: f32 = 12_582_912.0;
    let c = x.clamp(LO, HI);
    let t = c * std::f32::consts::LOG2_E + ROUND;
    let n = t - ROUND;
    let f = (c - n * LN2_HEAD) - n * LN2_TAIL;
    // 1/k! for k = 6 … 0, after 1/7! (Horner's scheme).
    const C: [f32; 7] = [
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ];
    let mut p = 1.0 / 5040.0;
    for c in C {
        p = p * f + c;
    }
    // t's last mantissa bits hold n (t − 1.5 · 2^23 = n exactly): 2^n from its bits, no
    // float-to-integer conversion (which would not vectorise).
    let k = t.to_bits().wrapping_sub(ROUND.to_bits());
    let two_n = f32::from_bits(k.wrapping_add(127) << 23);
    let y = p * two_n;
    if x < LO {
        0.0
    } else if x > HI {
        f32::INFINITY
    } else {
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn support() -> Support {
        Support {
            atoms: 11,
            v_min: -10.0,
            v_max: 10.0,
        }
    }

    /// A distribution over the support from a few arbitrary logits.
    fn some_distribution(s: &Support) -> Vec<f32> {
        let mut p: Vec<f32> = (0..s.atoms).map(|i| ((i * 7 % 5) as f32) * 0.6).collect();
        softmax_rows(&mut p, s.atoms);
        p
    }

    #[test]
    fn exp_agrees_with_the_standard_library_to_a_few_ulp() {
        let mut worst = 0.0f64;
        for i in 0..=200_000 {
            let x = -87.0 + 88.0 * i as f32 / 200_000.0; // −87 … 1
            let (a, b) = (exp(x) as f64, x.exp() as f64);
            worst = worst.max((a - b).abs() / b);
        }
        // f32's unit in the last place is 6e-8 of the value at most; four of them.
        assert!(worst < 2.4e-7, "largest relative error {worst:e}");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-100.0), 0.0);
        assert_eq!(exp(f32::NEG_INFINITY), 0.0);
        assert_eq!(exp(100.0), f32::INFINITY);
        assert!(exp(f32::NAN).is_nan());
    }

    #[test]
    fn lane_sums_equal_plain_sums() {
        let x: Vec<f32> = (0..101)
            .map(|i| ((i * 37 % 11) as f32 - 5.0) * 0.125)
            .collect();
        let y: Vec<f32> = (0..101).map(|i| (i as f32) * 0.5 - 20.0).collect();
        let plain: f64 = x.iter().map(|v| *v as f64).sum();
        assert!(
            (sum(&x) as f64 - plain).abs() < 1e-5,
            "{} against {plain}",
            sum(&x)
        );
        let plain: f64 = x
            .iter()
            .zip(&y)
            .map(|(a, b)| (*a as f64) * (*b as f64))
            .sum();
        assert!(
            (dot(&x, &y) as f64 - plain).abs() < 1e-4,
            "{} against {plain}",
            dot(&x, &y)
        );
        assert_eq!(sum(&[]), 0.0);
        assert_eq!(dot(&[2.0, 3.0], &[4.0]), 8.0);
        let mut p = x.clone();
        softmax_rows(&mut p, 101);
        assert!((sum(&p) - 1.0).abs() < 1e-6);
        let m = x.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let s: f32 = x.iter().map(|v| (v - m).exp()).sum();
        for (pi, xi) in p.iter().zip(&x) {
            assert!((pi - (xi - m).exp() / s).abs() < 1e-7);
        }
    }

    #[test]
    fn the_projection_keeps_the_mass_and_moves_the_mean() {
        let s = support();
        let z = s.values();
        let p = some_distribution(&s);
        let q = expected(&p, &z);
        let mut m = vec![0.0; s.atoms];
        for (r, d) in [(0.3f32, 0.97f32), (-1.7, 0.5), (2.0, 0.0), (0.0, 1.0)] {
            s.project_row(&z, &p, r, d, &mut m);
            let mass: f32 = m.iter().sum();
            assert!((mass - 1.0).abs() < 1e-5, "mass {mass} (r {r}, d {d})");
            assert!(m.iter().all(|v| *v >= 0.0), "{m:?}");
            // Nothing clipped here (|r| + d·10 ≤ 10 for these), so the mean moves exactly.
            let mean = expected(&m, &z);
            assert!(
                (mean - (r + d * q)).abs() < 1e-4,
                "mean {mean} against {} (r {r}, d {d})",
                r + d * q
            );
        }
        // A terminal row (d = 0) puts everything on the return, split between its neighbours.
        s.project_row(&z, &p, 3.0, 0.0, &mut m);
        assert!(
            (m[6] - 0.5).abs() < 1e-6 && (m[7] - 0.5).abs() < 1e-6,
            "{m:?}"
        );
        // Returns beyond the support pile up on its end.
        s.project_row(&z, &p, 50.0, 0.9, &mut m);
        assert!((m[10] - 1.0).abs() < 1e-6, "{m:?}");
    }

    #[test]
    fn the_dense_projection_on_the_device_equals_the_host_one() {
        let s = support();
        let z = s.values();
        let device = Device::flex();
        let rows = [
            (0.3f32, 0.97f32),
            (-1.7, 0.5),
            (3.0, 0.0),
            (50.0, 0.9),
            (-4.0, 1.0),
        ];
        let n = rows.len();
        let p = some_distribution(&s);
        let pt = Tensor::<2>::from_data(TensorData::new(p.repeat(n), [n, s.atoms]), &device);
        let col = |f: fn(&(f32, f32)) -> f32| {
            Tensor::<2>::from_data(
                TensorData::new(rows.iter().map(f).collect(), [n, 1]),
                &device,
            )
        };
        let dense = s.project(pt, col(|x| x.0), col(|x| x.1));
        let dense: Vec<f32> = dense
            .into_data()
            .convert::<f32>()
            .try_into_vec::<f32>()
            .unwrap();
        let mut m = vec![0.0; s.atoms];
        for (k, (r, d)) in rows.iter().enumerate() {
            s.project_row(&z, &p, *r, *d, &mut m);
            for i in 0..s.atoms {
                let e = dense[k * s.atoms + i];
                assert!(
                    (e - m[i]).abs() < 1e-6,
                    "row {k} atom {i}: {e} against {}",
                    m[i]
                );
            }
        }
    }
}

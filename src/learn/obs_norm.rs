//! Observation standardisation (`train.td3.obs_norm`, not in the paper): each observation
//! element shifted by its mean and divided by its standard deviation before it reaches the actor
//! or the critics, so elements of small range weigh in the first layer's gradient as much as the
//! large ones (headings, ±π).
//!
//! The statistics are measured once per role, over the warm-up transitions in the replay when
//! learning begins, and then held fixed (MODEL.md, "Observation standardisation"): a fixed affine
//! map folds exactly into the actor's first layer ([`ObsNorm::fold`]), so what is deployed —
//! exported safetensors, ONNX, the PyTorch layout, Python — stays an actor of the raw
//! observation, and both learner engines see the same standardised batches (the map is applied
//! in [`crate::learn::td3::Td3`], ahead of either engine).

use burn::tensor::{Tensor, TensorData};
use serde::{Deserialize, Serialize};

/// The smallest standard deviation divided by. An element that moved less during the warm-up
/// keeps its scale (divided by 1, only shifted): the sonar slots beyond the first rarely see an
/// obstacle near the start (measured: deviation 0 and 0.02 for approach 1's second and third
/// slots), and dividing by that would turn a later obstacle into an input of −50 or worse.
pub const MIN_STD: f32 = 0.05;

/// The file beside a role's checkpointed networks that holds its statistics.
pub const FILE: &str = "obs_norm.json";

/// Per-element mean and standard deviation of one role's observation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObsNorm {
    /// Mean of each element.
    pub mean: Vec<f32>,
    /// Standard deviation of each element; 1 where it was below [`MIN_STD`].
    pub std: Vec<f32>,
}

impl ObsNorm {
    /// The statistics of `rows` (row-major, `dim` columns), in f64 sums.
    pub fn from_rows(rows: &[f32], dim: usize) -> ObsNorm {
        let n = (rows.len() / dim.max(1)).max(1) as f64;
        let mut mean = vec![0.0f64; dim];
        for r in rows.chunks_exact(dim) {
            for (m, x) in mean.iter_mut().zip(r) {
                *m += *x as f64;
            }
        }
        mean.iter_mut().for_each(|m| *m /= n);
        let mut var = vec![0.0f64; dim];
        for r in rows.chunks_exact(dim) {
            for ((v, m), x) in var.iter_mut().zip(&mean).zip(r) {
                *v += (*x as f64 - m).powi(2);
            }
        }
        ObsNorm {
            mean: mean.iter().map(|m| *m as f32).collect(),
            std: var
                .iter()
                .map(|v| match (v / n).sqrt() as f32 {
                    sd if sd < MIN_STD => 1.0,
                    sd => sd,
                })
                .collect(),
        }
    }

    /// Observation width.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// `(x − mean) / std` for a batch `x` (`B × dim`), on `x`'s device.
    pub fn apply(&self, x: Tensor<2>) -> Tensor<2> {
        let device = x.device();
        let row =
            |v: Vec<f32>| Tensor::<2>::from_data(TensorData::new(v, [1, self.dim()]), &device);
        let inv: Vec<f32> = self.std.iter().map(|s| 1.0 / s).collect();
        (x - row(self.mean.clone())) * row(inv)
    }

    /// Folds the map into a first layer `y = x W + b` (`weight` `[dim, out]` row-major, `bias`
    /// `[out]`): `W' = diag(1/std) W`, `b' = b − (mean/std) W`, so `x W' + b'` of the raw `x`
    /// equals the layer of the standardised one.
    pub fn fold(&self, weight: &mut [f32], bias: &mut [f32]) {
        let out = bias.len();
        assert_eq!(weight.len(), self.dim() * out, "a [dim, out] weight");
        for (i, (m, s)) in self.mean.iter().zip(&self.std).enumerate() {
            let row = &mut weight[i * out..(i + 1) * out];
            for (w, b) in row.iter_mut().zip(bias.iter_mut()) {
                *w /= s;
                *b -= m * *w;
            }
        }
    }

    /// Reads a role's statistics file for an observation of `dim` elements; `Ok(None)` where
    /// there is none (a run without standardisation, or a checkpoint from before learning began).
    pub fn read(dir: &std::path::Path, dim: usize) -> Result<Option<ObsNorm>, String> {
        let path = dir.join(FILE);
        if !path.exists() {
            return Ok(None);
        }
        let text =
            std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let n: ObsNorm =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        let finite = n.mean.iter().chain(&n.std).all(|x| x.is_finite());
        if n.mean.len() != n.std.len() || !finite || n.std.iter().any(|s| *s <= 0.0) {
            return Err(format!(
                "{}: needs `mean` and `std` of one length, finite, std > 0",
                path.display()
            ));
        }
        if n.dim() != dim {
            return Err(format!(
                "{}: statistics of {} elements for an observation of {dim}",
                path.display(),
                n.dim()
            ));
        }
        Ok(Some(n))
    }

    /// Writes the statistics file into `dir`.
    pub fn write(&self, dir: &std::path::Path) -> Result<(), String> {
        let path = dir.join(FILE);
        std::fs::write(&path, serde_json::to_string(self).expect("json"))
            .map_err(|e| format!("{}: {e}", path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_are_the_columns_mean_and_deviation_and_a_still_column_keeps_its_scale() {
        // Column 0: 1, 4 → mean 2.5, std 1.5; column 1 constant, column 2 below the floor →
        // divided by 1.
        let n = ObsNorm::from_rows(&[1.0, 5.0, 0.0, 4.0, 5.0, 0.02], 3);
        assert_eq!(n.mean, vec![2.5, 5.0, 0.01]);
        assert_eq!(n.std, vec![1.5, 1.0, 1.0]);
    }

    #[test]
    fn the_folded_layer_of_raw_input_equals_the_layer_of_standardised_input() {
        let n = ObsNorm {
            mean: vec![0.5, -2.0, 0.03],
            std: vec![2.0, 0.25, 0.05],
        };
        let w0: Vec<f32> = (0..6).map(|k| 0.1 * k as f32 - 0.2).collect(); // [3, 2]
        let b0 = vec![0.3, -0.1];
        let (mut w, mut b) = (w0.clone(), b0.clone());
        n.fold(&mut w, &mut b);
        let x = [1.5f32, -1.0, 0.1];
        for j in 0..2 {
            let standardised: f32 = (0..3)
                .map(|i| (x[i] - n.mean[i]) / n.std[i] * w0[i * 2 + j])
                .sum::<f32>()
                + b0[j];
            let folded: f32 = (0..3).map(|i| x[i] * w[i * 2 + j]).sum::<f32>() + b[j];
            assert!(
                (standardised - folded).abs() < 1e-5,
                "{standardised} vs {folded}"
            );
        }
    }
}

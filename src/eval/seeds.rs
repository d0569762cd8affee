//! Across training seeds, as rliable reports them: each metric's interquartile mean over the seeds'
//! values and a 95 % percentile-bootstrap interval (resampling the seeds with replacement, within
//! each task — here one task: the episodes every seed was evaluated on together).
//!
//! The IQM is `scipy.stats.trim_mean(x, 0.25)`: sort, drop `⌊n/4⌋` values at each end, average
//! the rest (so with 3 seeds it is their mean, with 4 the mean of the middle two).

use rand::{Rng, SeedableRng};
use serde::Serialize;

use crate::eval::{ESTIMATE_KEYS, EvalMetrics};

/// Bootstrap replicates of each interval.
pub const BOOTSTRAP_REPS: usize = 2000;

/// One metric across seeds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AcrossSeeds {
    /// Interquartile mean of the seeds' values.
    pub iqm: f64,
    /// 95 % percentile-bootstrap interval of the IQM over the seeds.
    pub ci95: [f64; 2],
    /// Each seed's value, in the order the policies were given.
    pub per_seed: Vec<f64>,
}

/// The interquartile mean of the finite values of `x` (NaN if none).
pub fn iqm(x: &[f64]) -> f64 {
    let mut v: Vec<f64> = x.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let cut = v.len() / 4;
    let mid = &v[cut..v.len() - cut];
    mid.iter().sum::<f64>() / mid.len() as f64
}

/// The IQM of `x` with its bootstrap interval (fixed generator seed: the same seeds' values give
/// the same interval).
pub fn across(x: &[f64]) -> AcrossSeeds {
    let mut rng = rand::rngs::StdRng::seed_from_u64(0x1a5e_ed5);
    let n = x.len();
    let mut boots: Vec<f64> = (0..BOOTSTRAP_REPS)
        .map(|_| {
            let sample: Vec<f64> = (0..n).map(|_| x[rng.random_range(0..n)]).collect();
            iqm(&sample)
        })
        .filter(|b| b.is_finite())
        .collect();
    boots.sort_by(f64::total_cmp);
    let ci95 = if boots.is_empty() {
        [f64::NAN; 2]
    } else {
        let at = |q: f64| boots[((q * boots.len() as f64) as usize).min(boots.len() - 1)];
        [at(0.025), at(0.975)]
    };
    AcrossSeeds {
        iqm: iqm(x),
        ci95,
        per_seed: x.to_vec(),
    }
}

/// Every published metric across the seeds' evaluations, keyed by its JSON name (the returns as
/// `mean_return_leader`, `_left`, `_right`), in output order.
pub fn aggregate(per_seed: &[EvalMetrics]) -> Vec<(String, AcrossSeeds)> {
    let mut out = Vec::new();
    for (k, (name, _)) in ESTIMATE_KEYS.iter().enumerate() {
        let values: Vec<f64> = per_seed.iter().map(|m| m.estimates()[k].value).collect();
        out.push((name.to_string(), across(&values)));
    }
    for (r, role) in crate::config::ROLES.iter().enumerate() {
        let values: Vec<f64> = per_seed.iter().map(|m| m.mean_return[r]).collect();
        out.push((format!("mean_return_{role}"), across(&values)));
    }
    out
}

#[cfg(test)]
mod tests {
    //! The IQM must trim as scipy does, and the interval must hold the seeds' spread.
    use super::*;

    #[test]
    fn iqm_trims_a_quarter_at_each_end_like_scipy() {
        assert_eq!(iqm(&[0.9, 0.1, 0.5]), 0.5, "three values: their mean");
        assert_eq!(iqm(&[4.0, 1.0, 3.0, 2.0]), 2.5, "four: the middle two");
        assert_eq!(iqm(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 100.0]), 4.5);
        assert!(iqm(&[]).is_nan());
    }

    #[test]
    fn the_bootstrap_interval_lies_within_the_seeds_and_holds_the_iqm() {
        let a = across(&[0.90, 0.94, 0.97, 0.95, 0.80]);
        assert!(a.ci95[0] >= 0.80 && a.ci95[1] <= 0.97, "{a:?}");
        assert!(a.ci95[0] <= a.iqm && a.iqm <= a.ci95[1], "{a:?}");
        assert!(a.ci95[1] > a.ci95[0]);
        let same = across(&[0.5, 0.5, 0.5]);
        assert_eq!(same.ci95, [0.5, 0.5]);
        assert_eq!(
            across(&[0.9, 0.94, 0.97]),
            across(&[0.9, 0.94, 0.97]),
            "reproducible"
        );
    }
}

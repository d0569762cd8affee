//! Across training seeds, as rliable reports them: each metric's interquartile mean over the seeds'
//! values and a 95 % percentile-bootstrap interval (resampling the seeds with replacement, within
//! each task — here one task: the episodes every seed was evaluated on together).
//!
//! The IQM is `scipy.stats.trim_mean(x, 0.25)`: sort, drop `⌊n/4⌋` values at each end, average
//! the rest (so with 3 seeds it is their mean, with 4 the mean of the middle two).
//!
//! The across-seeds numbers need only each seed's pooled metrics, so seeds evaluated apart on the
//! same episodes (saved `--json` reports) aggregate exactly as seeds evaluated together:
//! [`merge_reports`] reads such reports back and checks that their episodes agree.

use rand::{Rng, SeedableRng};
use serde::Serialize;

use crate::error::InputError;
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

/// One training seed's metrics read back from a saved `trainer eval --json` report.
#[derive(Clone, Debug, PartialEq)]
pub struct SavedSeed {
    /// The policy it was measured on, as the report names it.
    pub policy: String,
    /// Its training seed, where the report carries it (reports written before 2026-12-25 do not).
    pub training_seed: Option<u64>,
    /// Its pooled metrics.
    pub metrics: EvalMetrics,
}

/// What makes two reports measurements of the same episodes.
#[derive(Clone, Debug, PartialEq)]
pub struct Episodes {
    /// `approach`.
    pub approach: u64,
    /// `seed`: the evaluation episodes' seed.
    pub seed: u64,
    /// `vehicles`.
    pub vehicles: u64,
    /// `disturbances`, as written.
    pub disturbances: serde_json::Value,
    /// `scenarios`: the names, in the first report's order.
    pub scenarios: Vec<String>,
    /// `episodes` per seed.
    pub episodes: u64,
    /// `device` of each report that named one, deduplicated.
    pub devices: Vec<String>,
}

/// Reads saved `trainer eval --json` reports of learned policies — single-policy reports (one
/// seed each) or across-seeds ones (each of their `policies`) — and checks that all of them
/// measured the same episodes: the same `approach`, `seed`, `vehicles`, `disturbances`,
/// scenario names and `episodes`. `reports` pairs each file's name with its text. Any other
/// report (a baseline's, a different episode set, a missing key, a training seed twice) is one
/// error line naming the file and the key.
pub fn merge_reports(
    reports: &[(String, String)],
) -> Result<(Episodes, Vec<SavedSeed>), InputError> {
    use serde_json::Value;
    let mut seeds: Vec<SavedSeed> = Vec::new();
    let mut first: Option<(String, Episodes)> = None;
    for (file, text) in reports {
        let doc: Value = serde_json::from_str(text).map_err(|e| {
            InputError::new(format!("{file}: not a `trainer eval --json` report ({e})"))
        })?;
        let err = |key: &str, what: &str| InputError::new(format!("{file}: `{key}` {what}"));
        let num = |key: &str| {
            doc.get(key)
                .and_then(Value::as_u64)
                .ok_or_else(|| err(key, "missing or not a whole number"))
        };
        let controller = doc
            .get("controller")
            .and_then(Value::as_str)
            .ok_or_else(|| err("controller", "missing"))?;
        if !controller.starts_with("learned") {
            return Err(err(
                "controller",
                &format!("is `{controller}`: only learned policies' reports are seeds of a recipe"),
            ));
        }
        let rows: Vec<&Value> = match doc.get("policies") {
            Some(Value::Array(list)) if !list.is_empty() => list.iter().collect(),
            Some(_) => return Err(err("policies", "must be a non-empty list")),
            None => vec![&doc],
        };
        let scenarios: Vec<String> = match doc.get("scenarios") {
            None => Vec::new(),
            Some(Value::Array(names)) => names
                .iter()
                .map(|n| {
                    n.as_str()
                        .map(str::to_string)
                        .ok_or_else(|| err("scenarios", "must list names"))
                })
                .collect::<Result<_, _>>()?,
            Some(Value::Object(per)) => per.keys().cloned().collect(),
            Some(_) => {
                return Err(err(
                    "scenarios",
                    "must be a list of names or a table per scenario",
                ));
            }
        };
        let mut row_seeds = Vec::new();
        for (i, row) in rows.iter().enumerate() {
            let at = if doc.get("policies").is_some() {
                format!("policies[{i}].")
            } else {
                String::new()
            };
            let metrics = EvalMetrics::from_json(row)
                .map_err(|k| err(&format!("{at}{k}"), "missing or not a number"))?;
            let policy = match row.get("policy").and_then(Value::as_str) {
                Some(p) => p.to_string(),
                None => controller
                    .strip_prefix("learned (")
                    .and_then(|c| c.strip_suffix(')'))
                    .unwrap_or(file)
                    .to_string(),
            };
            let training_seed =
                match row.get("training_seed") {
                    None | Some(Value::Null) => None,
                    Some(v) => Some(v.as_u64().ok_or_else(|| {
                        err(&format!("{at}training_seed"), "must be a whole number")
                    })?),
                };
            row_seeds.push(SavedSeed {
                policy,
                training_seed,
                metrics,
            });
        }
        let here = Episodes {
            approach: num("approach")?,
            seed: num("seed")?,
            vehicles: num("vehicles")?,
            disturbances: doc
                .get("disturbances")
                .cloned()
                .ok_or_else(|| err("disturbances", "missing"))?,
            scenarios,
            episodes: row_seeds[0].metrics.episodes,
            devices: doc
                .get("device")
                .and_then(Value::as_str)
                .map(str::to_string)
                .into_iter()
                .collect(),
        };
        match &mut first {
            None => first = Some((file.clone(), here)),
            Some((f0, e0)) => {
                let differs = |key: &str, a: String, b: String| {
                    InputError::new(format!(
                        "{file}: `{key}` is {b}, {f0} has {a}: the reports did not measure the same episodes"
                    ))
                };
                let pairs = [
                    (
                        "approach",
                        e0.approach.to_string(),
                        here.approach.to_string(),
                    ),
                    ("seed", e0.seed.to_string(), here.seed.to_string()),
                    (
                        "vehicles",
                        e0.vehicles.to_string(),
                        here.vehicles.to_string(),
                    ),
                    (
                        "disturbances",
                        e0.disturbances.to_string(),
                        here.disturbances.to_string(),
                    ),
                ];
                if let Some((key, a, b)) = pairs.into_iter().find(|(_, a, b)| a != b) {
                    return Err(differs(key, a, b));
                }
                let sorted = |v: &[String]| {
                    let mut v = v.to_vec();
                    v.sort();
                    v
                };
                if sorted(&here.scenarios) != sorted(&e0.scenarios) {
                    return Err(differs(
                        "scenarios",
                        format!("{:?}", e0.scenarios),
                        format!("{:?}", here.scenarios),
                    ));
                }
                for d in here.devices {
                    if !e0.devices.contains(&d) {
                        e0.devices.push(d);
                    }
                }
            }
        }
        let episodes = first.as_ref().map(|(_, e)| e.episodes).unwrap_or_default();
        for s in row_seeds {
            if s.metrics.episodes != episodes {
                return Err(InputError::new(format!(
                    "{file}: `episodes` is {}, the first report has {episodes}: the reports did not measure the same episodes",
                    s.metrics.episodes
                )));
            }
            if let Some(t) = s.training_seed {
                if seeds.iter().any(|o| o.training_seed == Some(t)) {
                    return Err(err(
                        "training_seed",
                        &format!("{t} appears twice among the reports: each seed once"),
                    ));
                }
            }
            if seeds.iter().any(|o| o.policy == s.policy) {
                return Err(err(
                    "policy",
                    &format!(
                        "{} appears twice among the reports: each seed once",
                        s.policy
                    ),
                ));
            }
            seeds.push(s);
        }
    }
    let Some((_, episodes)) = first else {
        return Err(InputError::new("--merge: give at least two reports"));
    };
    if seeds.len() < 2 {
        return Err(InputError::new(format!(
            "--merge: the reports hold {} seed; across seeds needs at least two",
            seeds.len()
        )));
    }
    Ok((episodes, seeds))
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

    #[test]
    fn saved_reports_read_back_their_metrics_and_refuse_other_episodes_by_key() {
        use crate::eval::Estimate;
        let mut m = EvalMetrics {
            episodes: 10,
            ..Default::default()
        };
        m.success_rate = Estimate {
            value: 0.9,
            ci95: [0.6, 0.98],
        };
        m.mean_return = [-1.0, -2.0, -3.0];
        m.formation_angle_rmse_deg.ci95 = [f64::NAN; 2];
        let report = |seed: u64, training_seed: u64| {
            let mut v = serde_json::to_value(&m).unwrap();
            v["controller"] = format!("learned (runs/s{training_seed})").into();
            v["approach"] = 1.into();
            v["seed"] = seed.into();
            v["vehicles"] = 3.into();
            v["disturbances"] = serde_json::json!({"current": false});
            v["training_seed"] = training_seed.into();
            v.to_string()
        };
        let (ep, seeds) =
            merge_reports(&[("a".into(), report(5, 1)), ("b".into(), report(5, 2))]).unwrap();
        assert_eq!(seeds.len(), 2);
        assert_eq!(seeds[0].metrics.success_rate, m.success_rate);
        assert_eq!(seeds[0].metrics.mean_return, m.mean_return);
        assert!(
            seeds[0].metrics.formation_angle_rmse_deg.ci95[0].is_nan(),
            "null reads as NaN"
        );
        assert_eq!(seeds[1].training_seed, Some(2));
        assert_eq!(
            seeds[0].policy, "runs/s1",
            "the policy from the controller's name"
        );
        assert_eq!((ep.seed, ep.episodes, ep.vehicles), (5, 10, 3));
        let err = |reports: &[(String, String)]| merge_reports(reports).unwrap_err().to_string();
        let e = err(&[("a".into(), report(5, 1)), ("b".into(), report(6, 2))]);
        assert!(e.contains("b: `seed` is 6, a has 5"), "{e}");
        let e = err(&[("a".into(), report(5, 1)), ("b".into(), report(5, 1))]);
        assert!(e.contains("b: `training_seed` 1 appears twice"), "{e}");
        let unnamed = |policy: &str| {
            let mut v: serde_json::Value = serde_json::from_str(&report(5, 1)).unwrap();
            v.as_object_mut().unwrap().remove("training_seed");
            v["controller"] = format!("learned ({policy})").into();
            v.to_string()
        };
        let (_, two) = merge_reports(&[("a".into(), unnamed("r1")), ("b".into(), unnamed("r2"))])
            .expect("reports without training seeds, of two policies");
        assert_eq!(two[1].training_seed, None);
        let e = err(&[("a".into(), unnamed("r1")), ("b".into(), unnamed("r1"))]);
        assert!(e.contains("b: `policy` r1 appears twice"), "{e}");
        let mut v: serde_json::Value = serde_json::from_str(&report(5, 2)).unwrap();
        v.as_object_mut().unwrap().remove("timeout_rate_ci95");
        let e = err(&[("a".into(), report(5, 1)), ("b".into(), v.to_string())]);
        assert!(e.contains("b: `timeout_rate_ci95`"), "{e}");
        let e = err(&[("a".into(), report(5, 1))]);
        assert!(e.contains("at least two"), "{e}");
        let e = err(&[("a".into(), "{".into()), ("b".into(), report(5, 1))]);
        assert!(
            e.starts_with("a: not a `trainer eval --json` report"),
            "{e}"
        );
    }
}

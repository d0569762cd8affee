//! The extended observation's parts (`extended_parts`) select elements of the full extended
//! observation: every part set observes, element for element by name, what the full observation
//! holds under that name, and nothing else; the element names come from the deployment contract
//! (`learn::deploy::observation`), which a unit test holds to the environment's lengths.

use shoal::config::{Approach, Config, ObsPart, ObservationKind};
use shoal::learn::deploy::observation;
use shoal::sim::env::{BatchedEnv, random_actions};
use std::collections::HashMap;

fn config(approach: Approach, parts: Option<Vec<ObsPart>>) -> Config {
    let mut cfg = Config::default();
    cfg.approach = approach;
    cfg.observation = ObservationKind::Extended;
    cfg.extended_parts = parts;
    cfg.current.enabled = true;
    cfg.delay.enabled = true;
    cfg.env.max_steps = 40;
    cfg
}

/// Observations over `steps` decisions: per decision, per vehicle, each row's elements keyed
/// `"row/name"`.
fn named_obs(cfg: &Config, steps: u32) -> Vec<Vec<HashMap<String, f32>>> {
    let n = 16;
    let mut env = BatchedEnv::new(cfg, n, 1).unwrap();
    let nveh = cfg.num_vehicles();
    let mut actions = vec![0.0; n * nveh * 2];
    let mut out = Vec::new();
    for k in 1..=steps {
        random_actions(3, k, n, nveh, &mut actions);
        let o = env.step(&actions).clone();
        let p = env.params();
        let mut per_v = Vec::new();
        for v in 0..nveh {
            let names = observation(cfg, v);
            assert_eq!(names.len(), p.obs_dim[v]);
            let mut m = HashMap::new();
            for i in 0..n {
                for (e, x) in names.iter().zip(o.obs_of(p, i, v)) {
                    m.insert(format!("{i}/{}", e.name), *x);
                }
            }
            per_v.push(m);
        }
        out.push(per_v);
    }
    out
}

#[test]
fn each_part_set_observes_exactly_the_full_observations_elements_of_those_parts() {
    for approach in [Approach::AllSense, Approach::LeaderSenses] {
        let full_cfg = config(approach, None);
        let full = named_obs(&full_cfg, 60);
        let paper_dims: Vec<usize> = {
            let mut c = full_cfg.clone();
            c.observation = ObservationKind::Paper;
            c.extended_parts = None;
            (0..c.num_vehicles())
                .map(|v| shoal::sim::env::obs_dim(&c, v))
                .collect()
        };
        let sets: Vec<Vec<ObsPart>> = ObsPart::ALL
            .iter()
            .map(|p| vec![*p])
            .chain([
                vec![],
                vec![ObsPart::OwnRates, ObsPart::HeadingDifference],
                ObsPart::ALL.to_vec(),
            ])
            .collect();
        for set in sets {
            let cfg = config(approach, Some(set.clone()));
            let part = named_obs(&cfg, 60);
            for (k, (f, s)) in full.iter().zip(&part).enumerate() {
                for v in 0..cfg.num_vehicles() {
                    for (name, x) in &s[v] {
                        let y = f[v].get(name).unwrap_or_else(|| {
                            panic!("{approach:?} {set:?}: {name} is not in the full observation")
                        });
                        assert_eq!(x, y, "{approach:?} {set:?} step {k} vehicle {v} {name}");
                    }
                }
            }
            let added: usize = (0..cfg.num_vehicles())
                .map(|v| shoal::sim::env::obs_dim(&cfg, v) - paper_dims[v])
                .sum();
            // The empty set is the paper observation's length; every part adds elements where
            // the approach has them (the circumcircle only in approach 2).
            if set.is_empty() {
                assert_eq!(added, 0, "{approach:?}: no parts, no additions");
            } else if set != [ObsPart::Circumcircle] || approach == Approach::LeaderSenses {
                assert!(added > 0, "{approach:?} {set:?} adds nothing");
            } else {
                assert_eq!(added, 0, "approach 1 has no circumcircle");
            }
        }
    }
}

#[test]
fn no_extended_parts_given_means_all_of_them() {
    for approach in [Approach::AllSense, Approach::LeaderSenses] {
        let all = config(approach, Some(ObsPart::ALL.to_vec()));
        let default = config(approach, None);
        assert_eq!(all.obs_parts(), default.obs_parts());
        assert_eq!(named_obs(&all, 20), named_obs(&default, 20));
    }
}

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
        let full_cfg = config(approach, Some(ObsPart::ALL.to_vec()));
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
fn no_extended_parts_given_means_every_part_but_the_geofence() {
    for approach in [Approach::AllSense, Approach::LeaderSenses] {
        let four = config(approach, Some(ObsPart::DEFAULT.to_vec()));
        let default = config(approach, None);
        assert_eq!(four.obs_parts(), default.obs_parts());
        assert!(!default.has_part(ObsPart::Geofence));
        assert_eq!(named_obs(&four, 20), named_obs(&default, 20));
    }
}

/// The geofence reads the nearest edge of the arena from each vehicle's measured pose: its
/// distance over `env.geofence_range` (clipped to 1) and its bearing from the heading, positive
/// to port; it is the last three elements of every vehicle's observation.
#[test]
fn the_geofence_reads_the_nearest_arena_edge_from_each_vehicles_measured_pose() {
    use shoal::sim::env::{geofence, observe};
    use shoal::sim::rng::Key;
    use std::f32::consts::FRAC_PI_2;
    let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-5);
    // West edge 10 m away, heading north: the edge lies to port.
    assert!(close(
        geofence(500.0, 100.0, 10.0, 250.0, FRAC_PI_2),
        [0.1, 1.0, 0.0]
    ));
    // North edge 5 m away, heading east: to port as well.
    assert!(close(
        geofence(500.0, 100.0, 250.0, 495.0, 0.0),
        [0.05, 1.0, 0.0]
    ));
    // South edge dead ahead 40 m away, heading south.
    assert!(close(
        geofence(500.0, 100.0, 300.0, 40.0, -FRAC_PI_2),
        [0.4, 0.0, 1.0]
    ));
    // East edge 20 m astern, heading west; far from every edge the distance clips to 1.
    assert!(close(
        geofence(500.0, 100.0, 480.0, 250.0, std::f32::consts::PI),
        [0.2, 0.0, -1.0]
    ));
    assert_eq!(geofence(500.0, 100.0, 250.0, 250.0, 0.3)[0], 1.0);
    assert_eq!(geofence(500.0, 300.0, 250.0, 250.0, 0.3)[0], 250.0 / 300.0);

    for approach in [Approach::AllSense, Approach::LeaderSenses] {
        let mut cfg = config(approach, Some(vec![ObsPart::Geofence]));
        cfg.delay.enabled = false;
        let env = BatchedEnv::new(&cfg, 1, 1).unwrap();
        let p = env.params();
        let mut row = env.rows()[0].clone();
        // Each vehicle's measured pose (the newest history slot) near a different edge.
        let poses = [
            (10.0, 250.0, FRAC_PI_2),
            (250.0, 495.0, 0.0),
            (300.0, 40.0, -FRAC_PI_2),
        ];
        for (v, (x, y, psi)) in poses.into_iter().enumerate() {
            let m = &mut row.ring[row.head * p.nveh + v];
            m[0] = x;
            m[1] = y;
            m[2] = psi;
        }
        let mut obs = vec![0.0; p.obs_row];
        observe(p, Key::new(cfg.seed, 0, 0), &row, &mut obs);
        for (v, (x, y, psi)) in poses.into_iter().enumerate() {
            let end = p.obs_offset[v] + p.obs_dim[v];
            let got = [obs[end - 3], obs[end - 2], obs[end - 1]];
            let want = geofence(cfg.env.arena_size, cfg.env.geofence_range, x, y, psi);
            assert_eq!(got, want, "{approach:?} vehicle {v}");
            assert!(want[0] < 0.5, "{approach:?} vehicle {v}: near an edge");
        }
        let names = observation(&cfg, 1);
        assert_eq!(names[names.len() - 3].name, "geofence_distance");
    }
}

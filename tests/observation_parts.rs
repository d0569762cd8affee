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
            } else if approach == Approach::LeaderSenses
                || (set != [ObsPart::Circumcircle] && set != [ObsPart::RelayedObstacle])
            {
                assert!(added > 0, "{approach:?} {set:?} adds nothing");
            } else {
                assert_eq!(
                    added, 0,
                    "approach 1 has no circumcircle and no relayed obstacle"
                );
            }
        }
    }
}

#[test]
fn no_extended_parts_given_means_every_part_but_the_geofence_and_the_neighbours() {
    for approach in [Approach::AllSense, Approach::LeaderSenses] {
        let four = config(approach, Some(ObsPart::DEFAULT.to_vec()));
        let default = config(approach, None);
        assert_eq!(four.obs_parts(), default.obs_parts());
        assert!(!default.has_part(ObsPart::Geofence));
        assert!(!default.has_part(ObsPart::Neighbours));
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

/// The neighbours part reads the nearest other vehicle within `env.neighbour_range` from the
/// true states (acoustic ranging): `(d − R)/R` and the bearing from the heading, positive to
/// port, zeros when none is in range; it is the last three elements of every vehicle's
/// observation, after the geofence's.
#[test]
fn the_neighbours_part_reads_the_nearest_other_vehicle_in_range() {
    use shoal::sim::env::{nearest_vehicle, observe};
    use shoal::sim::rng::Key;
    use std::f32::consts::FRAC_PI_2;
    let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-5);
    let at = |x: f32, y: f32, psi: f32| [x, y, psi, 0.0, 0.0, 0.0];
    // Vehicle 1 10 m east and vehicle 2 5 m north of vehicle 0 heading east: vehicle 2, to port.
    let veh = [
        at(100.0, 100.0, 0.0),
        at(110.0, 100.0, 0.0),
        at(100.0, 105.0, 0.0),
    ];
    assert!(close(nearest_vehicle(&veh, 0, 20.0), [-0.75, 1.0, 0.0]));
    // Vehicle 1 sees vehicle 0 10 m astern (vehicle 2 is 11.2 m away).
    assert!(close(nearest_vehicle(&veh, 1, 20.0), [-0.5, 0.0, -1.0]));
    // Heading north, vehicle 2 sees vehicle 0 dead astern too.
    let mut north = veh;
    north[2][2] = FRAC_PI_2;
    assert!(close(nearest_vehicle(&north, 2, 20.0), [-0.75, 0.0, -1.0]));
    // Nothing within range: zeros; a range past the gap sees it.
    assert_eq!(nearest_vehicle(&veh, 0, 4.0), [0.0; 3]);
    assert!(nearest_vehicle(&veh, 0, 5.5)[0] < 0.0);
    // Equal distances: the lower index.
    let tie = [at(0.0, 0.0, 0.0), at(0.0, 8.0, 0.0), at(0.0, -8.0, 0.0)];
    assert!(close(nearest_vehicle(&tie, 0, 20.0), [-0.6, 1.0, 0.0]));

    for approach in [Approach::AllSense, Approach::LeaderSenses] {
        let mut cfg = config(approach, Some(vec![ObsPart::Geofence, ObsPart::Neighbours]));
        cfg.delay.enabled = false;
        let env = BatchedEnv::new(&cfg, 1, 1).unwrap();
        let p = env.params();
        let mut row = env.rows()[0].clone();
        row.veh = veh.to_vec();
        let mut obs = vec![0.0; p.obs_row];
        observe(p, Key::new(cfg.seed, 0, 0), &row, &mut obs);
        for v in 0..p.nveh {
            let end = p.obs_offset[v] + p.obs_dim[v];
            let got = [obs[end - 3], obs[end - 2], obs[end - 1]];
            assert_eq!(
                got,
                nearest_vehicle(&row.veh, v, cfg.env.neighbour_range),
                "{approach:?} vehicle {v}"
            );
            assert!(got[0] < 0.0, "{approach:?} vehicle {v}: in range");
        }
        let names = observation(&cfg, 1);
        assert_eq!(names[names.len() - 3].name, "neighbour_distance");
        assert_eq!(names[names.len() - 6].name, "geofence_distance");
    }

    // From the jittered start under random actions, vehicles come in range of one another and
    // leave it: the readings take both states.
    let mut cfg = config(Approach::LeaderSenses, Some(vec![ObsPart::Neighbours]));
    cfg.env.randomize_start = true;
    let obs = named_obs(&cfg, 60);
    let readings: Vec<f32> = obs
        .iter()
        .flat_map(|per_v| per_v[1].iter())
        .filter(|(k, _)| k.ends_with("/neighbour_distance"))
        .map(|(_, x)| *x)
        .collect();
    assert!(readings.iter().any(|x| *x < 0.0) && readings.iter().any(|x| *x == 0.0));
}

/// The relayed-obstacle part gives each of approach 2's followers the obstacle whose surface is
/// nearest to it among those inside the leader's sonar range: `(d_s − r_det)/r_det` and the
/// centre's bearing from the follower's heading, positive to port; zeros when none of the
/// leader's obstacles lies within `r_det` of the follower, and nothing the leader cannot see. It
/// is the last three elements of each follower's observation, after the neighbours'; the leader
/// and approach 1 add nothing.
#[test]
fn the_relayed_obstacle_part_reads_the_leaders_obstacle_nearest_to_the_follower() {
    use shoal::sim::env::{observe, relayed_obstacle};
    use shoal::sim::rng::Key;
    use std::f32::consts::FRAC_PI_2;
    let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-5);
    let at = |x: f32, y: f32, psi: f32| [x, y, psi, 0.0, 0.0, 0.0];
    let r = 40.0;
    let leader = at(100.0, 100.0, 0.0);
    let follower = at(80.0, 80.0, 0.0);
    // Obstacle A (radius 5) 30 m north of the follower; obstacle B (radius 5) 10 m east of it.
    // Both lie about 17 m of surface from the leader.
    let a = [80.0, 110.0, 5.0];
    let b = [90.0, 80.0, 5.0];
    let far_leader = at(150.0, 135.0, 0.0);
    // From the follower heading east, A is 25 m of surface away, straight to port.
    assert!(close(
        relayed_obstacle(&[a], &leader, &follower, r),
        [(25.0 - r) / r, 1.0, 0.0]
    ));
    // B alone lies within the follower's range but not the leader's: nothing is relayed.
    let leader_far_from_b = at(90.0, 150.0, 0.0);
    assert_eq!(
        relayed_obstacle(&[b], &leader_far_from_b, &follower, r),
        [0.0; 3]
    );
    // With both in the leader's range, the nearer to the follower (B, 5 m of surface, ahead).
    assert!(close(
        relayed_obstacle(&[a, b], &leader, &follower, r),
        [(5.0 - r) / r, 0.0, 1.0]
    ));
    // Absent slots (radius 0) are skipped; an obstacle out of the follower's range is not relayed.
    assert_eq!(
        relayed_obstacle(&[[80.0, 110.0, 0.0]], &leader, &follower, r),
        [0.0; 3]
    );
    assert_eq!(
        relayed_obstacle(&[[140.0, 135.0, 5.0]], &far_leader, &follower, r),
        [0.0; 3]
    );
    // The follower heading north sees A dead ahead; inside an obstacle the distance is -1.
    let north = at(80.0, 80.0, FRAC_PI_2);
    assert!(close(
        relayed_obstacle(&[a], &leader, &north, r),
        [(25.0 - r) / r, 0.0, 1.0]
    ));
    assert!(close(
        relayed_obstacle(&[[80.0, 82.0, 5.0]], &leader, &follower, r),
        [-1.0, 1.0, 0.0]
    ));

    for approach in [Approach::AllSense, Approach::LeaderSenses] {
        let mut cfg = config(
            approach,
            Some(vec![ObsPart::Neighbours, ObsPart::RelayedObstacle]),
        );
        cfg.delay.enabled = false;
        let env = BatchedEnv::new(&cfg, 1, 1).unwrap();
        let p = env.params();
        let mut row = env.rows()[0].clone();
        row.veh = vec![leader, follower, at(60.0, 120.0, 0.0)];
        row.obstacles.iter_mut().for_each(|o| *o = [0.0; 3]);
        row.obstacles[0] = a;
        row.obstacles[1] = b;
        let mut obs = vec![0.0; p.obs_row];
        observe(p, Key::new(cfg.seed, 0, 0), &row, &mut obs);
        let names = observation(&cfg, 1);
        if approach == Approach::AllSense {
            assert_eq!(names[names.len() - 3].name, "neighbour_distance");
            continue;
        }
        for v in 1..p.nveh {
            let end = p.obs_offset[v] + p.obs_dim[v];
            let got = [obs[end - 3], obs[end - 2], obs[end - 1]];
            let want = relayed_obstacle(&row.obstacles, &row.veh[0], &row.veh[v], r);
            assert_eq!(got, want, "vehicle {v}");
            assert!(got[0] < 0.0, "vehicle {v}: an obstacle in range");
        }
        assert_eq!(names[names.len() - 3].name, "relayed_obstacle_distance");
        assert_eq!(names[names.len() - 6].name, "neighbour_distance");
        assert_eq!(
            observation(&cfg, 0).last().unwrap().name,
            "neighbour_bearing_cos"
        );
    }
}

/// The parent-rate part gives every follower its parent's yaw rate `r` as the delayed message
/// delivers it (`parent_message`, the source of the parent's heading and speed): the last element
/// of each follower's observation, after the relayed obstacle's; the leader adds nothing. Under
/// a turning leader and a message delay the reading is non-zero and, at some decisions, differs
/// from the parent's true yaw rate.
#[test]
fn the_parent_rate_part_reads_the_parents_yaw_rate_from_its_delayed_message() {
    use shoal::sim::env::{observe, parent_message};
    use shoal::sim::rng::Key;
    for approach in [Approach::AllSense, Approach::LeaderSenses] {
        let mut cfg = config(
            approach,
            Some(vec![ObsPart::RelayedObstacle, ObsPart::ParentRate]),
        );
        cfg.delay.enabled = true;
        let without = config(approach, Some(vec![ObsPart::RelayedObstacle]));
        let n = 4;
        let mut env = BatchedEnv::new(&cfg, n, 1).unwrap();
        let nveh = cfg.num_vehicles();
        // Full rudder for every vehicle: the parents turn.
        let mut actions = vec![0.0; n * nveh * 2];
        actions.iter_mut().enumerate().for_each(|(i, a)| {
            *a = if i % 2 == 0 { 0.5 } else { 1.0 };
        });
        let (mut nonzero, mut lagged) = (0, 0);
        for step in 0..30 {
            env.step(&actions);
            let p = env.params();
            assert_eq!(p.obs_dim[0], shoal::sim::env::obs_dim(&without, 0));
            for i in 0..n {
                let row = &env.rows()[i];
                let mut obs = vec![0.0; p.obs_row];
                let key = Key::new(cfg.seed, i as u32, row.t);
                observe(p, key, row, &mut obs);
                for v in 1..nveh {
                    assert_eq!(p.obs_dim[v], shoal::sim::env::obs_dim(&without, v) + 1);
                    let got = obs[p.obs_offset[v] + p.obs_dim[v] - 1];
                    let msg = parent_message(p, key, row, v);
                    assert_eq!(got, msg[5], "{approach:?} step {step} row {i} vehicle {v}");
                    nonzero += usize::from(got.abs() > 1e-3);
                    lagged += usize::from(
                        (got - row.veh[cfg.formation.followers[v - 1].leader as usize][5]).abs()
                            > 1e-4,
                    );
                }
            }
        }
        assert!(nonzero > 0, "{approach:?}: the parents turn");
        assert!(
            lagged > 0,
            "{approach:?}: the message lags the truth at some decisions"
        );
        let names = observation(&cfg, 1);
        assert_eq!(names.last().unwrap().name, "parent_yaw_rate");
        assert_ne!(observation(&cfg, 0).last().unwrap().name, "parent_yaw_rate");
    }
}

/// The followers part gives the leader each direct follower's eq. 9 errors — the last elements
/// of the leader's observation, in follower order — computed from the leader's own measured pose
/// and the follower's delayed message. Without a delay they are the errors the follower itself
/// reads (the same measured states, the same geometry); with one they lag them at some decisions.
/// Followers add nothing, and in the five-vehicle tree only the leader's two direct followers
/// appear.
#[test]
fn the_followers_part_gives_the_leader_each_direct_followers_errors_from_its_message() {
    use shoal::sim::env::obs_dim;
    for approach in [Approach::AllSense, Approach::LeaderSenses] {
        for delay in [false, true] {
            let mut cfg = config(
                approach,
                Some(vec![ObsPart::ParentRate, ObsPart::Followers]),
            );
            cfg.delay.enabled = delay;
            let without = config(approach, Some(vec![ObsPart::ParentRate]));
            let n = 8;
            let mut env = BatchedEnv::new(&cfg, n, 1).unwrap();
            let nveh = cfg.num_vehicles();
            let (mut compared, mut differ, mut nonzero) = (0, 0, 0);
            for k in 1..=40 {
                let mut actions = vec![0.0; n * nveh * 2];
                random_actions(7, k, n, nveh, &mut actions);
                let o = env.step(&actions).clone();
                let p = env.params();
                assert_eq!(p.obs_dim[0], obs_dim(&without, 0) + 2 * (nveh - 1));
                for v in 1..nveh {
                    assert_eq!(p.obs_dim[v], obs_dim(&without, v));
                }
                for i in 0..n {
                    let lead = o.obs_of(p, i, 0);
                    let tail = &lead[lead.len() - 2 * (nveh - 1)..];
                    for u in 1..nveh {
                        let own = &o.obs_of(p, i, u)[..2];
                        let seen = &tail[2 * (u - 1)..2 * u];
                        compared += 1;
                        nonzero += usize::from(seen[1].abs() > 1e-3);
                        if delay {
                            differ += usize::from(seen != own);
                        } else {
                            assert!(
                                (seen[0] - own[0]).abs() < 1e-5 && (seen[1] - own[1]).abs() < 1e-5,
                                "{approach:?} step {k} row {i} follower {u}: {seen:?} against {own:?}"
                            );
                        }
                    }
                }
            }
            assert!(
                compared > 0 && nonzero > 0,
                "{approach:?}: the followers are off their bearings"
            );
            if delay {
                assert!(
                    differ > 0,
                    "{approach:?}: the delayed messages lag at some decisions"
                );
            }
        }
        let cfg = config(approach, Some(vec![ObsPart::Followers]));
        let names: Vec<String> = observation(&cfg, 0).into_iter().map(|e| e.name).collect();
        assert_eq!(
            names[names.len() - 4..],
            [
                "follower_1_distance_error",
                "follower_1_angle_error",
                "follower_2_distance_error",
                "follower_2_angle_error"
            ]
        );
    }
    // The five-vehicle tree: F3 and F4 follow F1 and F2; the leader reads only F1 and F2.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/five_vehicles.toml");
    let mut five = Config::from_file(std::path::Path::new(path)).unwrap();
    five.observation = ObservationKind::Extended;
    five.extended_parts = Some(vec![ObsPart::Followers]);
    let mut plain = five.clone();
    plain.extended_parts = Some(vec![]);
    assert_eq!(obs_dim(&five, 0), obs_dim(&plain, 0) + 4);
    for v in 1..five.num_vehicles() {
        assert_eq!(obs_dim(&five, v), obs_dim(&plain, v));
    }
}

/// The own-rudder part ends every vehicle's observation with the rudder it applied last in the
/// decision just stepped, over δ_max: for a vehicle steering its rudder directly that is its
/// rudder action (clamped), for a turn-limited leader its rate loop's last rudder (which the
/// action does not give), and 0 in a row whose episode has just restarted. The contract names it
/// `own_rudder`, last, for every role.
#[test]
fn the_own_rudder_part_reads_the_rudder_of_the_decision_just_stepped() {
    use shoal::sim::env::obs_dim;
    for approach in [Approach::AllSense, Approach::LeaderSenses] {
        for limited in [false, true] {
            let mut cfg = config(
                approach,
                Some(vec![ObsPart::ParentRate, ObsPart::OwnRudder]),
            );
            let mut without = config(approach, Some(vec![ObsPart::ParentRate]));
            if limited {
                cfg.env.leader_turn_limit = 6.0;
                without.env.leader_turn_limit = 6.0;
            }
            let n = 8;
            let mut env = BatchedEnv::new(&cfg, n, 1).unwrap();
            let nveh = cfg.num_vehicles();
            let rudder_max = env.params().limits.rudder_max;
            let (mut restarted, mut loop_differs, mut compared) = (0, 0, 0);
            for k in 1..=60 {
                let mut actions = vec![0.0; n * nveh * 2];
                // Actions beyond ±1 too: the part reads the clamped rudder.
                random_actions(11, k, n, nveh, &mut actions);
                actions.iter_mut().for_each(|a| *a *= 1.3);
                let o = env.step(&actions).clone();
                let p = env.params();
                for i in 0..n {
                    let ended = o.terminated[i] || o.truncated[i];
                    for v in 0..nveh {
                        assert_eq!(p.obs_dim[v], obs_dim(&without, v) + 1);
                        let seen = *o.obs_of(p, i, v).last().unwrap();
                        let asked = actions[(i * nveh + v) * 2 + 1].clamp(-1.0, 1.0);
                        if ended {
                            restarted += 1;
                            assert_eq!(seen, 0.0, "{approach:?} step {k} row {i} vehicle {v}");
                        } else if limited && v == 0 {
                            let applied = env.rows()[i].prev_rudder[0] / rudder_max;
                            assert!((seen - applied).abs() < 1e-6);
                            loop_differs += usize::from((seen - asked).abs() > 1e-3);
                        } else {
                            compared += 1;
                            assert!(
                                (seen - asked).abs() < 1e-6,
                                "{approach:?} step {k} row {i} vehicle {v}: {seen} against {asked}"
                            );
                        }
                    }
                }
            }
            assert!(
                compared > 0 && restarted > 0,
                "{approach:?}: {compared} {restarted}"
            );
            if limited {
                assert!(loop_differs > 0, "the rate loop's rudder is not the action");
            }
            for v in 0..nveh {
                assert_eq!(observation(&cfg, v).last().unwrap().name, "own_rudder");
                assert_eq!(observation(&cfg, v).len(), obs_dim(&cfg, v));
            }
        }
    }
}

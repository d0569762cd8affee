//! `env.leader_turn_limit`: a vehicle with followers turns no faster than its limit, whatever its
//! policy asks, while its followers keep the paper's rudder; with the key at 0 nothing changes.

use shoal::config::Config;
use shoal::sim::env::BatchedEnv;
use shoal::sim::rng::{Key, Stream, uniform01};

/// Rudder actions that swing between hard over either way every few decisions, thrust across
/// its range: what an untrained policy asks.
fn wild_actions(k: u32, n: usize, nveh: usize) -> Vec<f32> {
    let key = Key::new(77, 0, k);
    (0..n * nveh * 2)
        .map(|j| {
            let u = uniform01(key, Stream::Exploration, j as u32);
            if j % 2 == 1 && (k / 6) % 2 == 0 {
                if u < 0.5 { -1.0 } else { 1.0 }
            } else {
                2.0 * u - 1.0
            }
        })
        .collect()
}

/// The highest |yaw rate| (deg/s) each vehicle reaches over 240 decisions of wild actions, and
/// the actions' leader rudder commands applied (rad) at the end of each decision.
fn peak_rates(cfg: &Config) -> (Vec<f32>, Vec<f32>) {
    let n = 32;
    let mut env = BatchedEnv::new(cfg, n, 0).unwrap();
    let nveh = cfg.num_vehicles();
    let mut peak = vec![0.0f32; nveh];
    let mut rudders = vec![];
    for k in 0..240 {
        env.step(&wild_actions(k, n, nveh));
        for row in env.rows() {
            if row.t < 4 {
                continue; // a fresh episode: the reset's state, not the limit's
            }
            for (v, s) in row.veh.iter().enumerate() {
                peak[v] = peak[v].max(s[5].abs().to_degrees());
            }
            rudders.push(row.prev_rudder[0]);
        }
    }
    (peak, rudders)
}

#[test]
fn a_turn_limited_leader_stays_within_a_degree_per_second_of_its_limit_and_its_followers_do_not() {
    let mut cfg = Config::default();
    cfg.env.leader_turn_limit = 3.0;
    let (peak, rudders) = peak_rates(&cfg);
    assert!(peak[0] <= 4.0, "leader peak {} deg/s", peak[0]);
    assert!(
        peak[0] >= 2.0,
        "the leader still turns: peak {} deg/s",
        peak[0]
    );
    assert!(
        peak[1] > 8.0 && peak[2] > 8.0,
        "followers keep the paper's rudder: {peak:?}"
    );
    // The rate loop moves the rudder between the ends: it is not the action's ±20 deg.
    let inner = rudders
        .iter()
        .filter(|d| d.abs() < 19f32.to_radians())
        .count();
    assert!(inner * 2 > rudders.len(), "{inner} of {}", rudders.len());

    // Without the key the same actions spin the leader up.
    let (free, _) = peak_rates(&Config::default());
    assert!(free[0] > 10.0, "free leader peak {} deg/s", free[0]);
}

/// `env.leader_turn_limit_near`: the leader's limit opens linearly as the nearest obstacle's
/// surface comes within `leader_turn_near_range`, from the limit to the near limit at the surface;
/// the followers stay without a limit, and an absent obstacle opens nothing.
#[test]
fn the_leaders_limit_opens_linearly_towards_an_obstacle_and_only_for_the_leader() {
    let mut cfg = Config::default();
    cfg.env.leader_turn_limit = 4.0;
    cfg.env.leader_turn_limit_near = 12.0;
    cfg.env.leader_turn_near_range = 20.0;
    let mut env = BatchedEnv::new(&cfg, 1, 0).unwrap();
    let p = env.params().clone();
    let row = &mut env.rows_mut()[0];
    let (x, y) = (row.veh[0][0], row.veh[0][1]);
    for o in row.obstacles.iter_mut() {
        *o = [0.0; 3];
    }
    let deg = |r: f32| r.to_degrees();
    assert!((deg(p.limit_at(0, row)) - 4.0).abs() < 1e-4, "no obstacle");
    // An obstacle of radius 5 whose surface lies 30, 10, 0 and −1 m (overlapping) east of the leader.
    for (gap, want) in [(30.0f32, 4.0f32), (10.0, 8.0), (0.0, 12.0), (-1.0, 12.0)] {
        row.obstacles[0] = [x + gap + 5.0, y, 5.0];
        let got = deg(p.limit_at(0, row));
        assert!(
            (got - want).abs() < 1e-3,
            "gap {gap} m: {got} deg/s, want {want}"
        );
        for v in 1..row.veh.len() {
            assert_eq!(p.limit_at(v, row), 0.0, "follower {v} has no limit");
        }
    }
    // The command follows the opened limit: full rudder action asks for the whole of it.
    row.obstacles[0] = [x + 15.0, y, 5.0];
    let (_, c) = p.command(0, 0.0, 1.0, row);
    assert!((deg(-c) - 8.0).abs() < 1e-3, "command {} deg/s", deg(-c));
}

/// A near limit equal to the limit itself opens nothing, even with an obstacle 1 m away.
#[test]
fn a_near_limit_at_the_limit_opens_nothing() {
    let mut cfg = Config::default();
    cfg.env.leader_turn_limit = 4.0;
    cfg.env.leader_turn_limit_near = 4.0;
    let mut env = BatchedEnv::new(&cfg, 1, 0).unwrap();
    let p = env.params().clone();
    let row = &mut env.rows_mut()[0];
    row.obstacles[0] = [row.veh[0][0] + 1.0, row.veh[0][1], 5.0];
    assert!((p.limit_at(0, row).to_degrees() - 4.0).abs() < 1e-4);
}

/// The classical baseline flies its own rudder: on a config with the leader's turn limit (and its
/// opening near obstacles) it flies exactly the episodes it flies without one, while a learned
/// interface under the limit would read the same actions as yaw-rate commands.
#[test]
fn the_baseline_flies_the_same_episodes_with_or_without_the_turn_limit() {
    use shoal::eval::{Controller, Request, run};
    let mut plain = Config::default();
    plain.observation = shoal::config::ObservationKind::Extended;
    let mut limited = plain.clone();
    limited.env.leader_turn_limit = 6.0;
    limited.env.leader_turn_limit_near = 12.0;
    let fly = |cfg: &Config| {
        let req = Request {
            cfg,
            episodes: 24,
            seed: 5,
            scenario: None,
            record: 0,
            wgsl: None,
        };
        run(&req, &mut Controller::Baseline).unwrap().0
    };
    let (a, b) = (fly(&plain), fly(&limited));
    assert_eq!(a.len(), 24);
    assert!(a.iter().any(|r| r.length > 10), "the episodes ran");
    assert_eq!(a, b);
}

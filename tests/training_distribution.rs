//! The training distribution's variety on the CPU reference (the WGSL twin is held to it by
//! `wgsl_equivalence`): current in a share of the episodes, a random obstacle count, clustered
//! obstacles with bounded gaps, the defaults keeping the standard layout, and bad keys refused
//! (these and the learner's new `train.td3.n_step` and `train.eval_actor`).

mod common;

use common::{TempDir, assert_input_error, trainer, write};
use shoal::config::Config;
use shoal::sim::env::{BatchedEnv, random_actions};

const N: usize = 4000;

fn present(row: &shoal::sim::env::RowState) -> usize {
    row.obstacles.iter().filter(|o| o[2] > 0.0).count()
}

#[test]
fn current_acts_in_its_fraction_of_episodes_and_still_water_stays_still() {
    let mut cfg = Config::default();
    cfg.current.enabled = true;
    cfg.current.fraction = 0.3;
    let mut env = BatchedEnv::new(&cfg, N, 0).unwrap();
    let on: Vec<bool> = env.rows().iter().map(|r| r.current[2] == 1.0).collect();
    let share = on.iter().filter(|b| **b).count() as f64 / N as f64;
    assert!((share - 0.3).abs() < 0.03, "share with current {share}");
    let nveh = cfg.num_vehicles();
    let mut actions = vec![0.0; N * nveh * 2];
    for k in 1..=20 {
        random_actions(3, k, N, nveh, &mut actions);
        env.step(&actions);
    }
    for (r, was_on) in env.rows().iter().zip(&on) {
        if r.t == 20 && !was_on {
            assert_eq!(r.current, [0.0; 3], "still water gained a current");
        }
        if r.current[2] == 1.0 {
            assert!(r.current[0] >= 0.0 && r.current[0] <= 0.3);
        }
    }
    // A fraction of 1 puts a current in every episode.
    cfg.current.fraction = 1.0;
    let env = BatchedEnv::new(&cfg, N, 0).unwrap();
    assert!(env.rows().iter().all(|r| r.current[2] == 1.0));
}

/// The largest offset of any follower from its slot at reset, on either axis (the slot placed
/// from the follower's parent and the leader's start heading, as the reset does).
fn start_offset(p: &shoal::sim::env::EnvParams, row: &shoal::sim::env::RowState) -> f32 {
    let heading = row.veh[0][2];
    let mut worst = 0.0f32;
    for v in 1..p.nveh {
        let par = row.veh[p.parent[v]];
        let bearing = heading + p.desired_angle[v];
        let dx = row.veh[v][0] - (par[0] + p.desired_dist[v] * bearing.cos());
        let dy = row.veh[v][1] - (par[1] + p.desired_dist[v] * bearing.sin());
        worst = worst.max(dx.abs()).max(dy.abs());
    }
    worst
}

#[test]
fn displaced_starts_take_their_fraction_of_episodes_within_their_box() {
    let mut cfg = Config::default();
    cfg.env.randomize_start = true;
    cfg.env.displaced_fraction = 0.25;
    cfg.env.displaced_jitter = 30.0;
    let env = BatchedEnv::new(&cfg, N, 0).unwrap();
    let offsets: Vec<f32> = env
        .rows()
        .iter()
        .map(|r| start_offset(env.params(), r))
        .collect();
    // Within the box, with a little room for f32 rounding of the slot.
    assert!(offsets.iter().all(|o| *o <= 30.0 + 1e-3), "outside the box");
    // A displaced formation has both followers' offsets uniform on ±30 m: all four within 5 m
    // with chance (1/6)^4 < 0.1 %, so the share beyond 5 m is the fraction, to sampling error.
    let share = offsets.iter().filter(|o| **o > 5.0 + 1e-3).count() as f64 / N as f64;
    assert!((share - 0.25).abs() < 0.03, "share displaced {share}");
    // The fraction 0 (the default) keeps every follower within start_jitter of its slot, and
    // leaves every other draw of the episode as it was.
    let mut plain = cfg.clone();
    plain.env.displaced_fraction = 0.0;
    let env0 = BatchedEnv::new(&plain, N, 0).unwrap();
    assert!(
        env0.rows()
            .iter()
            .all(|r| start_offset(env0.params(), r) <= 5.0 + 1e-3)
    );
    for (a, b) in env.rows().iter().zip(env0.rows()) {
        assert_eq!(a.veh[0], b.veh[0], "the leader's start moved");
        assert_eq!(a.target, b.target, "the target moved");
    }
}

#[test]
fn the_standard_episodes_drop_the_training_variety_and_displaced_starts() {
    let mut cfg = Config::default();
    cfg.env.randomize_start = true;
    cfg.env.displaced_fraction = 0.5;
    cfg.obstacles.count = 8;
    cfg.obstacles.count_min = Some(4);
    cfg.obstacles.cluster_fraction = 0.25;
    cfg.to_standard_episodes();
    assert_eq!(cfg.env.displaced_fraction, 0.0);
    assert_eq!(cfg.obstacles, shoal::config::ObstacleConfig::default());
    // The rest of the start (randomised, jittered) is the recipe's.
    assert!(cfg.env.randomize_start);
    assert_eq!(cfg.env.start_jitter, 5.0);
}

#[test]
fn obstacle_count_is_drawn_over_its_whole_range() {
    let mut cfg = Config::default();
    cfg.obstacles.count = 6;
    cfg.obstacles.count_min = Some(2);
    // Small obstacles: every placement succeeds, so the count is what was drawn.
    cfg.obstacles.radius_min = 2.0;
    cfg.obstacles.radius_max = 2.0;
    let env = BatchedEnv::new(&cfg, N, 0).unwrap();
    let mut hist = [0usize; 7];
    for r in env.rows() {
        hist[present(r)] += 1;
    }
    assert_eq!(hist[0] + hist[1], 0, "below count_min: {hist:?}");
    for (k, h) in hist.iter().enumerate().skip(2) {
        let share = *h as f64 / N as f64;
        assert!(
            (share - 0.2).abs() < 0.04,
            "count {k}: share {share} ({hist:?})"
        );
    }
    // The default is the standard layout: exactly `count` (placements permitting).
    let env = BatchedEnv::new(&Config::default(), N, 0).unwrap();
    let six = env.rows().iter().filter(|r| present(r) == 6).count();
    assert!(
        six as f64 > 0.95 * N as f64,
        "{six} of {N} rows with 6 obstacles"
    );
}

#[test]
fn clustered_obstacles_stand_beside_the_previous_one_with_a_gap_in_range() {
    let mut cfg = Config::default();
    cfg.obstacles.cluster_fraction = 1.0;
    cfg.obstacles.cluster_gap = [4.0, 12.0];
    cfg.obstacles.radius_min = 8.0;
    cfg.obstacles.radius_max = 20.0;
    let env = BatchedEnv::new(&cfg, 500, 0).unwrap();
    let mut checked = 0;
    for r in env.rows() {
        for j in cfg.obstacles.on_path as usize..r.obstacles.len() {
            let (a, b) = (r.obstacles[j - 1], r.obstacles[j]);
            if a[2] == 0.0 || b[2] == 0.0 {
                continue;
            }
            let gap = ((a[0] - b[0]).hypot(a[1] - b[1])) - a[2] - b[2];
            assert!(
                (4.0 - 1e-3..=12.0 + 1e-3).contains(&gap),
                "gap {gap} between obstacles {} and {j}",
                j - 1
            );
            assert!(b[0] >= b[2] && b[0] <= 500.0 - b[2] && b[1] >= b[2] && b[1] <= 500.0 - b[2]);
            checked += 1;
        }
    }
    assert!(checked > 1000, "only {checked} clustered pairs");
    // Without clustering the off-path obstacles spread over the arena: most pairs are far apart.
    cfg.obstacles.cluster_fraction = 0.0;
    let env = BatchedEnv::new(&cfg, 500, 0).unwrap();
    let near = env
        .rows()
        .iter()
        .flat_map(|r| (3..6).map(move |j| (r.obstacles[j - 1], r.obstacles[j])))
        .filter(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]) - a[2] - b[2] <= 12.0)
        .count();
    assert!(near < 100, "{near} of 1500 unclustered pairs within 12 m");
}

#[test]
fn bad_variety_learner_and_eval_actor_keys_are_refused_with_their_names() {
    let dir = TempDir::new("variety-keys");
    for (file, body, key) in [
        ("f.toml", "[current]\nfraction = 1.5\n", "current.fraction"),
        (
            "c.toml",
            "[obstacles]\ncount = 4\ncount_min = 5\n",
            "obstacles.count_min",
        ),
        (
            "k.toml",
            "[obstacles]\ncluster_fraction = -0.1\n",
            "obstacles.cluster_fraction",
        ),
        (
            "g.toml",
            "[obstacles]\ncluster_gap = [10.0, 5.0]\n",
            "obstacles.cluster_gap[1]",
        ),
        (
            "d.toml",
            "[env]\ndisplaced_fraction = 1.5\n",
            "env.displaced_fraction",
        ),
        (
            "j.toml",
            "[env]\ndisplaced_jitter = -1.0\n",
            "env.displaced_jitter",
        ),
        (
            "r.toml",
            "[train]\nformation_share_ramp = [80000, 20000]\n",
            "train.formation_share_ramp[1]",
        ),
        (
            "s.toml",
            "[train]\nslot_speed_ramp = [80000, 20000]\n",
            "train.slot_speed_ramp[1]",
        ),
        (
            "g.toml",
            "[reward]\nslot_speed = -0.5\n",
            "reward.slot_speed",
        ),
        (
            "t.toml",
            "[env]\nleader_turn_limit = 45.0\n",
            "env.leader_turn_limit",
        ),
        (
            "tn.toml",
            "[env]\nleader_turn_limit = 4.0\nleader_turn_limit_near = 3.0\n",
            "env.leader_turn_limit_near",
        ),
        (
            "tn0.toml",
            "[env]\nleader_turn_limit_near = 8.0\n",
            "env.leader_turn_limit_near",
        ),
        (
            "tr.toml",
            "[env]\nleader_turn_limit = 4.0\nleader_turn_limit_near = 8.0\nleader_turn_near_range = 50.0\n",
            "env.leader_turn_near_range",
        ),
        ("n.toml", "[train.td3]\nn_step = 0\n", "train.td3.n_step"),
        (
            "l.toml",
            "[train.td3]\ncritic_layer_norm = 1\n",
            "train.td3.critic_layer_norm",
        ),
        (
            "a.toml",
            "[train]\neval_actor = \"polyak\"\n",
            "train.eval_actor",
        ),
        (
            "o.toml",
            "[train.td3]\nobs_norm = \"yes\"\n",
            "train.td3.obs_norm",
        ),
        (
            "z.toml",
            "[train.td3]\ncritic_atoms = 1\n",
            "train.td3.critic_atoms",
        ),
        (
            "v.toml",
            "[train.td3]\ncritic_atoms = 51\ncritic_v_min = 10.0\ncritic_v_max = -10.0\n",
            "train.td3.critic_v_max",
        ),
        (
            "w.toml",
            "[train.td3]\ncritic_v_min = \"low\"\n",
            "train.td3.critic_v_min",
        ),
        (
            "s.toml",
            "[train]\nflush_subnormals = \"yes\"\n",
            "train.flush_subnormals",
        ),
    ] {
        let cfg = write(dir.path(), file, body);
        let o = trainer(&["rollout", "--config", &cfg, "--steps", "1"]);
        assert_input_error(&o, &[file, key]);
    }
}

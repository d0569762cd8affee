//! Episode semantics of the batched CPU environment: terminated vs truncated, same-step auto-reset
//! that keeps the final observation, determinism by seed and independence of thread count, the
//! disturbances touching only what they must, obstacle placement, and the chosen decision interval
//! and horizon being enough for a simple heading controller to stabilise yaw and reach every target.

use shoal::config::Config;
use shoal::sim::env::{BatchedEnv, event, random_actions};
use shoal::sim::geometry::wrap_pi;

fn quiet(cfg: &mut Config) {
    cfg.obstacles.count = 0;
    cfg.obstacles.on_path = 0;
}

fn all_on(cfg: &mut Config) {
    cfg.current.enabled = true;
    cfg.delay.enabled = true;
    cfg.nav_error.enabled = true;
}

/// A hand-written controller from the true state: the leader steers its heading to the target by
/// PD; each follower steers to a point 15 m ahead of its formation slot and sets thrust from its
/// along-track error. Positive rudder turns clockwise, so a point on the left (positive heading
/// error) needs negative rudder.
fn pd_actions(env: &BatchedEnv, actions: &mut [f32]) {
    let p = env.params();
    let nveh = p.nveh;
    for (i, row) in env.rows().iter().enumerate() {
        for v in 0..nveh {
            let s = row.veh[v];
            let (aim, thrust) = if v == 0 {
                (row.target, -0.87) // 3.64 N: 1.5 m/s
            } else {
                let l = row.veh[p.parent[v]];
                let b = l[2] + p.desired_angle[v];
                let slot = [
                    l[0] + p.desired_dist[v] * b.cos(),
                    l[1] + p.desired_dist[v] * b.sin(),
                ];
                let along = (slot[0] - s[0]) * l[2].cos() + (slot[1] - s[1]) * l[2].sin();
                (
                    [slot[0] + 15.0 * l[2].cos(), slot[1] + 15.0 * l[2].sin()],
                    (-0.87 + 0.1 * along).clamp(-1.0, 1.0),
                )
            };
            let err = wrap_pi((aim[1] - s[1]).atan2(aim[0] - s[0]) - s[2]);
            actions[(i * nveh + v) * 2] = thrust;
            actions[(i * nveh + v) * 2 + 1] = (-(1.5 * err) + 3.0 * s[5]).clamp(-1.0, 1.0);
        }
    }
}

#[test]
fn time_limit_truncates_without_terminating() {
    let mut cfg = Config::default();
    quiet(&mut cfg);
    cfg.env.max_steps = 5;
    let mut env = BatchedEnv::new(&cfg, 8, 1).unwrap();
    let actions = vec![0.0; 8 * 3 * 2];
    for k in 1..=5 {
        let out = env.step(&actions);
        let ended = k == 5;
        for i in 0..8 {
            assert_eq!(out.truncated[i], ended, "step {k}");
            assert!(!out.terminated[i]);
            assert_eq!(out.events[i] & event::TIME_LIMIT != 0, ended);
            assert_eq!(out.episode_length[i], if ended { 5 } else { 0 });
        }
    }
    assert!(
        env.rows().iter().all(|r| r.t == 0),
        "rows were reset in the same step"
    );
}

#[test]
fn leaving_the_arena_terminates_and_resets_in_the_same_step() {
    // Zero rudder at full thrust runs dead straight (+y from the paper's start) out of the arena.
    let mut cfg = Config::default();
    quiet(&mut cfg);
    cfg.env.max_steps = 10_000;
    let mut env = BatchedEnv::new(&cfg, 1, 1).unwrap();
    for row in env.rows_mut() {
        row.target = [0.0, 100.0]; // out of the way
    }
    let mut actions = vec![0.0; 6];
    for v in 0..3 {
        actions[2 * v] = 1.0;
    }
    let mut ended = None;
    for k in 1..=400 {
        let out = env.step(&actions);
        if out.terminated[0] {
            ended = Some((k, out.events[0], out.final_obs.clone(), out.obs.clone()));
            break;
        }
        assert!(!out.truncated[0]);
    }
    let (k, ev, final_obs, obs) = ended.expect("the formation must leave the arena");
    assert!(
        ev & event::LEFT_ARENA != 0 && ev & event::REACHED == 0,
        "events {ev:b}"
    );
    assert!(
        k > 100,
        "250 m at ≤ 2.2 m/s takes > 100 decisions (took {k})"
    );
    // The final observation is of the moving leader; the new one starts at rest.
    let p = env.params();
    let (u_final, u_new) = (final_obs[p.obs_offset[0] + 1], obs[p.obs_offset[0] + 1]);
    assert!(
        u_final > 1.5 && u_new == 0.0,
        "leader surge in final_obs {u_final}, in obs {u_new}"
    );
    assert_eq!(env.rows()[0].t, 0);
    assert_eq!(env.rows()[0].veh[0][..2], [250.0, 250.0]);
}

#[test]
fn reaching_the_target_terminates_with_success() {
    let mut cfg = Config::default();
    quiet(&mut cfg);
    let mut env = BatchedEnv::new(&cfg, 2, 1).unwrap();
    env.rows_mut()[0].target = [250.0, 253.02]; // 3.02 m ahead of the leader
    env.rows_mut()[1].target = [250.0, 300.0];
    let mut actions = vec![0.0; 2 * 6];
    actions.iter_mut().step_by(2).for_each(|a| *a = 1.0);
    let out = env.step(&actions);
    assert!(out.terminated[0] && out.events[0] & event::REACHED != 0);
    assert!(!out.terminated[1] && !out.truncated[1] && out.events[1] == 0);
    assert_eq!(out.terms[7], 1.0, "goal term of the leader in row 0");
    assert_eq!(out.episode_length[0], 1);
}

#[test]
fn same_seed_same_rollout_other_seed_other_rollout_any_thread_count() {
    let mut cfg = Config::default();
    all_on(&mut cfg);
    let n = 2 * shoal::sim::env::PARALLEL_MIN_ROWS; // large enough that 2 threads really use the pool
    let run = |cfg: &Config, threads: usize| {
        let mut env = BatchedEnv::new(cfg, n, threads).unwrap();
        let mut actions = vec![0.0; n * 6];
        let mut trace = Vec::new();
        for k in 1..=60 {
            random_actions(7, k, n, 3, &mut actions);
            let out = env.step(&actions);
            trace.extend_from_slice(&out.obs);
            trace.extend_from_slice(&out.reward);
        }
        trace
    };
    let a = run(&cfg, 1);
    assert_eq!(a, run(&cfg, 1), "same seed, same rollout");
    assert_eq!(a, run(&cfg, 2), "thread count must not change a single bit");
    cfg.seed = 1;
    assert_ne!(a, run(&cfg, 1), "another seed, another rollout");
}

#[test]
fn navigation_error_and_delay_change_observations_but_not_rewards() {
    let n = 32;
    let roll = |cfg: &Config| {
        let mut env = BatchedEnv::new(cfg, n, 1).unwrap();
        let mut actions = vec![0.0; n * 6];
        let (mut obs, mut rew) = (Vec::new(), Vec::new());
        for k in 1..=40 {
            random_actions(3, k, n, 3, &mut actions);
            let out = env.step(&actions);
            obs.extend_from_slice(&out.obs);
            rew.extend_from_slice(&out.reward);
        }
        (obs, rew)
    };
    let base = Config::default();
    let (obs0, rew0) = roll(&base);
    for which in ["nav_error", "delay"] {
        let mut cfg = base.clone();
        match which {
            "nav_error" => cfg.nav_error.enabled = true,
            _ => cfg.delay.enabled = true,
        }
        let (obs1, rew1) = roll(&cfg);
        assert_eq!(
            rew0, rew1,
            "{which} must not touch the true dynamics or the rewards"
        );
        assert_ne!(obs0, obs1, "{which} must reach the observations");
    }
    let mut cfg = base.clone();
    cfg.current.enabled = true;
    assert_ne!(rew0, roll(&cfg).1, "the current moves the vehicles");
}

#[test]
fn delayed_follower_sees_an_older_leader() {
    // Leader accelerating from rest: with delay, the follower's view of the leader's speed lags.
    let mut cfg = Config::default();
    quiet(&mut cfg);
    cfg.delay.enabled = true;
    cfg.delay.mode = 0.5;
    cfg.delay.max = 1.2;
    let n = 64;
    let mut env = BatchedEnv::new(&cfg, n, 1).unwrap();
    let actions: Vec<f32> = (0..n * 6)
        .map(|j| if j % 2 == 0 { 1.0 } else { 0.0 })
        .collect();
    for _ in 0..4 {
        env.step(&actions);
    }
    let p = env.params().clone();
    let out = env.output();
    let mut lagging = 0;
    for i in 0..n {
        let seen = out.obs_of(&p, i, 1)[4]; // (V_L − V_d)/V_d as F1 sees it
        let u = env.rows()[i].veh[0][3];
        let truth = (u - 1.5) / 1.5;
        assert!(
            seen <= truth + 1e-6,
            "a delayed view of an accelerating leader cannot be ahead of it"
        );
        lagging += (seen < truth - 1e-4) as usize;
    }
    assert!(
        lagging > n / 2,
        "most draws of a 0.5 s-mode delay lag by ≥ 1 step ({lagging}/{n})"
    );
}

#[test]
fn obstacles_keep_clear_of_starts_and_target_and_often_block_the_way() {
    let cfg = Config::default();
    let n = 1000;
    let env = BatchedEnv::new(&cfg, n, 0).unwrap();
    let o = &cfg.obstacles;
    let mut blocked = 0;
    for row in env.rows() {
        let (l, t) = (row.veh[0], row.target);
        let mut on_way = false;
        for ob in row.obstacles.iter().filter(|ob| ob[2] > 0.0) {
            for s in &row.veh {
                let d = ((ob[0] - s[0]).powi(2) + (ob[1] - s[1]).powi(2)).sqrt();
                assert!(
                    d >= ob[2] + cfg.env.shell_radius + o.clearance - 1e-3,
                    "obstacle on a start pose"
                );
            }
            let d = ((ob[0] - t[0]).powi(2) + (ob[1] - t[1]).powi(2)).sqrt();
            assert!(
                d >= ob[2] + cfg.env.target_radius + o.clearance - 1e-3,
                "obstacle on the target"
            );
            // Distance from the obstacle centre to the start–target segment.
            let (ex, ey) = (t[0] - l[0], t[1] - l[1]);
            let s =
                (((ob[0] - l[0]) * ex + (ob[1] - l[1]) * ey) / (ex * ex + ey * ey)).clamp(0.0, 1.0);
            let (px, py) = (l[0] + s * ex, l[1] + s * ey);
            on_way |= ((ob[0] - px).powi(2) + (ob[1] - py).powi(2)).sqrt() < ob[2] + 25.0;
        }
        blocked += on_way as usize;
    }
    assert!(
        blocked > n * 8 / 10,
        "only {blocked}/{n} episodes have an obstacle in the formation's way"
    );
}

#[test]
fn heading_controller_at_the_default_decision_interval_reaches_every_target() {
    // A PD heading controller holding each decision for 0.5 s stabilises the open-loop unstable
    // yaw and brings the formation to random boundary targets within the 400 s horizon (with a
    // proportional gain of 0.5 instead of 1.5 it fails about two episodes in three: the test
    // can fail).
    let mut cfg = Config::default();
    quiet(&mut cfg);
    // This controller does not avoid its own followers when the target lies behind the formation
    // and the leader turns through them (2 of these 64 episodes): not what this test is about.
    cfg.env.collision_ends_episode = false;
    let n = 64;
    let mut env = BatchedEnv::new(&cfg, n, 0).unwrap();
    let mut actions = vec![0.0; n * 6];
    let mut reached = vec![false; n];
    let mut first = vec![true; n];
    for _ in 0..cfg.env.max_steps {
        pd_actions(&env, &mut actions);
        let out = env.step(&actions);
        for i in 0..n {
            if first[i] && (out.terminated[i] || out.truncated[i]) {
                reached[i] = out.events[i] & event::REACHED != 0;
                first[i] = false;
            }
        }
        if first.iter().all(|f| !f) {
            break;
        }
    }
    let ok = reached.iter().filter(|r| **r).count();
    assert_eq!(ok, n, "{ok}/{n} first episodes reached the target");
}

#[test]
fn curriculum_switch_turns_obstacles_off_and_on_for_new_episodes() {
    let cfg = Config::default();
    let mut env = BatchedEnv::new(&cfg, 64, 1).unwrap();
    let present = |env: &BatchedEnv| {
        env.rows()
            .iter()
            .filter(|r| r.obstacles.iter().any(|o| o[2] > 0.0))
            .count()
    };
    assert_eq!(present(&env), 64, "obstacles by default");
    env.set_obstacles_active(false);
    env.reset_all();
    assert_eq!(present(&env), 0, "none while the curriculum keeps them off");
    env.set_obstacles_active(true);
    env.reset_all();
    assert_eq!(present(&env), 64);
}

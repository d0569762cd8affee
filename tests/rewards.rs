//! Every reward term of eqs 11–19 computed by the environment on a hand-posed formation, checked
//! against values worked out by hand, for both approaches, plus the degenerate (collinear)
//! formation and the five-vehicle tree in which a follower leads followers.

use std::f32::consts::PI;

use shoal::config::Config;
use shoal::sim::env::BatchedEnv;
use shoal::sim::reward::{NUM_TERMS, term};

/// f32 trig/sqrt on ~250 m coordinates, and the 0.75 m the formation moves during the step.
const TOL: f32 = 2e-3;

/// Leader at (250, 250) heading +y at 1.5 m/s, F1 and F2 exactly on their 25 m / ±150° slots,
/// target straight ahead, one obstacle of radius 14 m 18 m to the leader's right.
fn posed(cfg: &Config) -> BatchedEnv {
    let mut env = BatchedEnv::new(cfg, 1, 1).unwrap();
    let row = &mut env.rows_mut()[0];
    let l = [250.0f32, 250.0];
    let h = PI / 2.0;
    row.veh[0] = [l[0], l[1], h, 1.5, 0.0, 0.0];
    for (v, lam) in [(1, 150f32.to_radians()), (2, -150f32.to_radians())] {
        row.veh[v] = [
            l[0] + 25.0 * (h + lam).cos(),
            l[1] + 25.0 * (h + lam).sin(),
            h,
            1.5,
            0.0,
            0.0,
        ];
    }
    row.target = [250.0, 500.0];
    row.obstacles.fill([0.0; 3]);
    row.obstacles[0] = [268.0, 250.0, 14.0];
    env.refresh_obs();
    env
}

/// Cruise thrust 3.64 N (a = (3.64 − 8)/5), zero rudder, for every vehicle.
fn cruise(nveh: usize) -> Vec<f32> {
    (0..nveh * 2)
        .map(|j| if j % 2 == 0 { (3.64 - 8.0) / 5.0 } else { 0.0 })
        .collect()
}

fn terms_of(env: &BatchedEnv, v: usize) -> [f32; NUM_TERMS] {
    let t = &env.output().terms[v * NUM_TERMS..(v + 1) * NUM_TERMS];
    t.try_into().unwrap()
}

#[test]
fn approach_1_terms_match_hand_computation() {
    let cfg = Config::default();
    let mut env = posed(&cfg);
    env.step(&cruise(3));
    let y = env.rows()[0].veh[0][1]; // the leader moved straight ahead during the step
    assert!(y > 250.5 && y < 251.0, "leader moved to y = {y}");
    let l = terms_of(&env, 0);
    // Eq. 11: target dead ahead.
    assert!(l[term::TARGET].abs() < TOL);
    // Eq. 12: d_LO = √(18² + (y−250)²), d_avoid = 0.5 + 5 + 14.
    let d = (18f32.powi(2) + (y - 250.0).powi(2)).sqrt();
    assert!(
        (l[term::OBSTACLE] - (d - 19.5)).abs() < TOL,
        "{} vs {}",
        l[term::OBSTACLE],
        d - 19.5
    );
    // Eq. 14: followers are 25 m away, beyond 2·(0.5 + 5) = 11 m.
    assert_eq!(l[term::COLLISION_AVOID], 0.0);
    // Eq. 15, normalised: −3.64/13 and 0.
    assert!((l[term::THRUST] + 3.64 / 13.0).abs() < 1e-5);
    assert_eq!(l[term::RUDDER], 0.0);
    // Speed term (leader): at 1.5 m/s and cruise thrust, |V − V_d| / V_d ≈ 0.
    assert!(l[term::SPEED].abs() < 2e-3, "speed term {}", l[term::SPEED]);
    assert_eq!(
        [
            l[term::DISTANCE],
            l[term::ANGLE],
            l[term::GOAL],
            l[term::FAILURE]
        ],
        [0.0; 4]
    );
    // Followers: on their slots (eqs 17–18) and F2 (at (262.5, 228.3)) outside the obstacle's d_avoid.
    for v in [1, 2] {
        let f = terms_of(&env, v);
        assert!(
            f[term::DISTANCE].abs() < TOL && f[term::ANGLE].abs() < TOL,
            "F{v}: {f:?}"
        );
        assert_eq!(f[term::TARGET], 0.0);
        assert_eq!(f[term::OBSTACLE], 0.0);
    }
    // Eq. 16: the weighted sum.
    let w = cfg.reward.weights();
    let want: f32 = (0..NUM_TERMS).map(|k| w[k] * l[k]).sum();
    assert!((env.output().reward[0] - want).abs() < 1e-5);
}

#[test]
fn approach_2_leader_is_rewarded_on_the_circumcircle() {
    let mut cfg = Config::default();
    cfg.approach = shoal::config::Approach::LeaderSenses;
    let mut env = posed(&cfg);
    env.step(&cruise(3));
    let y = env.rows()[0].veh[0][1];
    // Equilateral triangle of side 25: centre 25/√3 behind the leader, R = 25/√3.
    let r = 25.0 / 3f32.sqrt();
    let (cx, cy) = (250.0, y - r);
    let d_co = ((268.0 - cx) * (268.0f32 - cx) + (250.0 - cy) * (250.0 - cy)).sqrt();
    let want = -((r + 5.0 + 14.0) - d_co);
    let l = terms_of(&env, 0);
    assert!(
        (l[term::OBSTACLE] - want).abs() < TOL,
        "{} vs {want}",
        l[term::OBSTACLE]
    );
    for v in [1, 2] {
        assert_eq!(
            terms_of(&env, v)[term::OBSTACLE],
            0.0,
            "approach 2 followers have no obstacle term"
        );
    }
}

#[test]
fn formation_errors_are_scaled_distance_and_wrapped_angle() {
    let cfg = Config::default();
    let mut env = posed(&cfg);
    // Move F1 to 30 m straight behind the leader: e_d = 5/25, angle error 180° − 150° = 30°.
    env.rows_mut()[0].veh[1] = [250.0, 220.0, PI / 2.0, 1.5, 0.0, 0.0];
    env.refresh_obs();
    env.step(&cruise(3));
    let f = terms_of(&env, 1);
    assert!(
        (f[term::DISTANCE] + 0.2).abs() < TOL,
        "{}",
        f[term::DISTANCE]
    );
    assert!(
        (f[term::ANGLE] + 30f32.to_radians()).abs() < TOL,
        "{}",
        f[term::ANGLE]
    );
    // The observation (eq. 9) carries the signed errors.
    let p = env.params().clone();
    let o = env.output().obs_of(&p, 0, 1);
    assert!((o[0] - 0.2).abs() < TOL, "e_d {}", o[0]);
    assert!(
        (o[1] - (-PI - 150f32.to_radians() + 2.0 * PI)).abs() < TOL,
        "e_A {}",
        o[1]
    );
}

#[test]
fn auvs_inside_the_safety_distance_are_penalised_and_collisions_fail() {
    let cfg = Config::default();
    let mut env = posed(&cfg);
    // F2 6 m to the right of F1: inside 2·(0.5 + 5) = 11 m, so each gets −(11 − 6) = −5.
    let f1 = env.rows()[0].veh[1];
    env.rows_mut()[0].veh[2] = [f1[0] + 6.0, f1[1], f1[2], 1.5, 0.0, 0.0];
    env.refresh_obs();
    env.step(&cruise(3));
    let (a, b) = (terms_of(&env, 1), terms_of(&env, 2));
    assert!(
        (a[term::COLLISION_AVOID] + 5.0).abs() < TOL
            && (b[term::COLLISION_AVOID] + 5.0).abs() < TOL
    );
    assert_eq!(a[term::FAILURE], 0.0);
    // Shells overlapping (0.8 m apart < 1 m): both fail and the episode terminates.
    let mut env = posed(&cfg);
    let f1 = env.rows()[0].veh[1];
    env.rows_mut()[0].veh[2] = [f1[0] + 0.8, f1[1], f1[2], 1.5, 0.0, 0.0];
    env.refresh_obs();
    let out = env.step(&cruise(3)).clone();
    assert!(out.terminated[0]);
    assert_eq!(out.terms[NUM_TERMS + term::FAILURE], -1.0);
    assert_eq!(out.terms[2 * NUM_TERMS + term::FAILURE], -1.0);
    assert_eq!(out.terms[term::FAILURE], 0.0, "the leader did not collide");
}

#[test]
fn a_shorter_auv_margin_shrinks_only_the_auv_term() {
    // F2 `gap` m to the right of F1, both on the same course, under a config.
    let step_with = |cfg: &Config, gap: f32| {
        let mut env = posed(cfg);
        let f1 = env.rows()[0].veh[1];
        env.rows_mut()[0].veh[2] = [f1[0] + gap, f1[1], f1[2], 1.5, 0.0, 0.0];
        env.refresh_obs();
        env.step(&cruise(3));
        (terms_of(&env, 0), terms_of(&env, 1), terms_of(&env, 2))
    };
    let base = Config::default();
    assert_eq!(base.reward.d_safe_auv, None, "d_safe by default");
    assert_eq!(base.reward.auv_margin(), base.reward.d_safe);
    let mut cfg = Config::default();
    cfg.reward.d_safe_auv = Some(2.0);
    // Radius 2·(0.5 + 2) = 5 m: 6 m apart is now outside it (11 m by default: −5 each) ...
    let (l0, a0, _) = step_with(&base, 6.0);
    let (l, a, b) = step_with(&cfg, 6.0);
    assert!((a0[term::COLLISION_AVOID] + 5.0).abs() < TOL);
    assert_eq!(
        (a[term::COLLISION_AVOID], b[term::COLLISION_AVOID]),
        (0.0, 0.0)
    );
    // ... 4 m apart is inside: −(5 − 4) = −1 each.
    let (_, a, b) = step_with(&cfg, 4.0);
    assert!(
        (a[term::COLLISION_AVOID] + 1.0).abs() < TOL
            && (b[term::COLLISION_AVOID] + 1.0).abs() < TOL,
        "{} {}",
        a[term::COLLISION_AVOID],
        b[term::COLLISION_AVOID]
    );
    // The obstacles' margin stays d_safe: the leader's obstacle term (18 m from a 14 m obstacle,
    // inside 0.5 + 5 + 14 = 19.5 m) is the same under both configs.
    assert!(l0[term::OBSTACLE] < -1.0);
    assert_eq!(l[term::OBSTACLE], l0[term::OBSTACLE]);
}

#[test]
fn collinear_formation_gives_finite_rewards_and_observations() {
    let mut cfg = Config::default();
    cfg.approach = shoal::config::Approach::LeaderSenses;
    cfg.observation = shoal::config::ObservationKind::Extended;
    let mut env = posed(&cfg);
    {
        let row = &mut env.rows_mut()[0];
        row.veh[1] = [230.0, 250.0, PI / 2.0, 1.5, 0.0, 0.0];
        row.veh[2] = [240.0, 250.0, PI / 2.0, 1.5, 0.0, 0.0];
    }
    env.refresh_obs();
    assert!(env.output().obs.iter().all(|x| x.is_finite()));
    let out = env.step(&cruise(3));
    assert!(out.reward.iter().all(|r| r.is_finite()) && out.obs.iter().all(|x| x.is_finite()));
    assert!(
        out.terms[term::OBSTACLE] < 0.0,
        "the enclosing circle still sees the obstacle"
    );
}

#[test]
fn five_vehicle_tree_measures_each_follower_against_its_own_leader() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/five_vehicles.toml");
    let cfg = Config::from_file(std::path::Path::new(path)).unwrap();
    assert_eq!(cfg.num_vehicles(), 5);
    let mut env = BatchedEnv::new(&cfg, 1, 1).unwrap();
    assert_eq!(env.params().parent, vec![0, 0, 0, 1, 2]);
    // Put F3 exactly on its slot behind-left of F1 (which is off its own slot).
    let h = PI / 2.0;
    let f1 = env.rows()[0].veh[1];
    let b = h + 150f32.to_radians();
    env.rows_mut()[0].veh[3] = [
        f1[0] + 25.0 * b.cos(),
        f1[1] + 25.0 * b.sin(),
        h,
        0.0,
        0.0,
        0.0,
    ];
    env.refresh_obs();
    let p = env.params().clone();
    let o3 = env.output().obs_of(&p, 0, 3).to_vec();
    let o1 = env.output().obs_of(&p, 0, 1).to_vec();
    assert!(
        o3[0].abs() < 1e-4 && o3[1].abs() < 1e-4,
        "F3 on its slot relative to F1: {o3:?}"
    );
    assert!(
        o1[0].abs() > 0.1,
        "F1 is not on its slot relative to the leader: {o1:?}"
    );
    let out = env.step(&vec![0.0; 10]);
    assert_eq!(out.reward.len(), 5);
    assert!(out.reward.iter().all(|r| r.is_finite()));
}

/// Actions with the leader's rudder at `a` (in [−1, 1]) and everything else at cruise.
fn leader_rudder(a: f32) -> Vec<f32> {
    let mut act = cruise(3);
    act[1] = a;
    act
}

#[test]
fn rudder_change_term_measures_the_change_since_the_previous_decision() {
    let mut cfg = Config::default();
    cfg.reward.w_rudder_change = 2.0;
    let mut env = posed(&cfg);
    // Half rudder (10° of 20°) from a centred rudder, then full swing to −10°, then held.
    let mut seen = Vec::new();
    for a in [0.5, -0.5, -0.5] {
        env.step(&leader_rudder(a));
        let l = terms_of(&env, 0);
        seen.push(l[term::RUDDER_CHANGE]);
        let w = cfg.reward.weights();
        let want: f32 = (0..NUM_TERMS).map(|k| w[k] * l[k]).sum();
        assert!((env.output().reward[0] - want).abs() < 1e-5);
        for v in [1, 2] {
            assert_eq!(terms_of(&env, v)[term::RUDDER_CHANGE], 0.0, "F{v}");
        }
    }
    let want = [-10.0 / 40.0, -20.0 / 40.0, 0.0];
    for (s, w) in seen.iter().zip(want) {
        assert!((s - w).abs() < 1e-6, "{seen:?} vs {want:?}");
    }
    assert!((env.rows()[0].prev_rudder[0] + 10f32.to_radians()).abs() < 1e-6);
    // An episode that ends (here at the time limit) starts the next one from a centred rudder.
    env.rows_mut()[0].t = cfg.env.max_steps - 1;
    env.step(&leader_rudder(-0.5));
    assert!(env.output().truncated[0]);
    assert_eq!(env.rows()[0].prev_rudder, vec![0.0; 3]);
    env.step(&leader_rudder(-0.5));
    assert!((terms_of(&env, 0)[term::RUDDER_CHANGE] + 0.25).abs() < 1e-6);
}

/// Distance and angle terms of vehicle `v` in `env`'s last step.
fn formation_of(env: &BatchedEnv, v: usize) -> (f32, f32) {
    let t = terms_of(env, v);
    (t[term::DISTANCE], t[term::ANGLE])
}

/// Moves `posed`'s followers off their slots, differently: F1 5 m too far out on its bearing,
/// F2 turned 20° off it.
fn displace_followers(env: &mut BatchedEnv) {
    let row = &mut env.rows_mut()[0];
    let h = PI / 2.0;
    let b1 = h + 150f32.to_radians();
    row.veh[1][0] = 250.0 + 30.0 * b1.cos();
    row.veh[1][1] = 250.0 + 30.0 * b1.sin();
    let b2 = h - 130f32.to_radians();
    row.veh[2][0] = 250.0 + 25.0 * b2.cos();
    row.veh[2][1] = 250.0 + 25.0 * b2.sin();
    env.refresh_obs();
}

#[test]
fn formation_share_gives_a_leader_the_mean_of_its_followers_terms() {
    let base = Config::default();
    assert_eq!(base.reward.formation_share, 0.0, "off by default");
    let mut env = posed(&base);
    displace_followers(&mut env);
    env.step(&cruise(3));
    assert_eq!(
        formation_of(&env, 0),
        (0.0, 0.0),
        "no share: the paper's leader"
    );
    let (f1, f2) = (formation_of(&env, 1), formation_of(&env, 2));
    assert!(
        f1.0 < -0.15 && f2.1 < -0.3,
        "followers off their slots: {f1:?} {f2:?}"
    );

    let mut cfg = Config::default();
    cfg.reward.formation_share = 0.5;
    let mut env = posed(&cfg);
    displace_followers(&mut env);
    env.step(&cruise(3));
    let l = formation_of(&env, 0);
    let want = (0.25 * (f1.0 + f2.0), 0.25 * (f1.1 + f2.1));
    assert!(
        (l.0 - want.0).abs() < 1e-6 && (l.1 - want.1).abs() < 1e-6,
        "{l:?} vs {want:?}"
    );
    // The followers' own terms do not change, and the reward weighs the shared terms.
    assert_eq!((formation_of(&env, 1), formation_of(&env, 2)), (f1, f2));
    let t = terms_of(&env, 0);
    let w = cfg.reward.weights();
    let sum: f32 = (0..NUM_TERMS).map(|k| w[k] * t[k]).sum();
    assert!((env.output().reward[0] - sum).abs() < 1e-5);
}

/// `train.formation_share_ramp`: the share in force follows the ramp (0 before it, 1 % steps on
/// it, the configured share after), and an environment whose share is set mid-run pays its leader
/// what an environment configured with that share pays.
#[test]
fn the_formation_share_ramp_sets_the_leaders_share_as_a_configured_share_would() {
    use shoal::train::ramped_share;
    assert_eq!(
        ramped_share(2.0, [0, 0], 0),
        2.0,
        "no ramp: the share throughout"
    );
    assert_eq!(ramped_share(2.0, [0, 0], 7), 2.0);
    assert_eq!(ramped_share(2.0, [100, 300], 99), 0.0, "before the ramp");
    assert_eq!(ramped_share(2.0, [100, 300], 100), 0.0);
    assert_eq!(ramped_share(2.0, [100, 300], 200), 1.0, "half way");
    assert_eq!(ramped_share(2.0, [100, 300], 203), 1.02, "1 % steps");
    assert_eq!(ramped_share(2.0, [100, 300], 299), 1.98);
    assert_eq!(ramped_share(2.0, [100, 300], 300), 2.0);
    assert_eq!(ramped_share(2.0, [50, 50], 49), 0.0, "a switch");
    assert_eq!(ramped_share(2.0, [50, 50], 50), 2.0);

    let mut cfg = Config::default();
    cfg.reward.formation_share = 0.5;
    let mut want = posed(&cfg);
    displace_followers(&mut want);
    want.step(&cruise(3));
    cfg.reward.formation_share = 0.0;
    let mut env = posed(&cfg);
    displace_followers(&mut env);
    env.set_formation_share(0.5);
    env.step(&cruise(3));
    assert_ne!(
        formation_of(&env, 0),
        (0.0, 0.0),
        "the set share pays the leader"
    );
    assert_eq!(formation_of(&env, 0), formation_of(&want, 0));
    assert_eq!(env.output().reward, want.output().reward);
    env.set_formation_share(0.0);
    env.step(&cruise(3));
    assert_eq!(formation_of(&env, 0), (0.0, 0.0), "and 0 takes it away");
}

#[test]
fn clear_water_gain_scales_a_followers_terms_only_with_no_obstacle_in_range() {
    // The followers off their slots (`displace_followers`); the obstacle of `posed` is within
    // r_det (40 m) of both followers, and a second layout moves it out of everyone's range.
    let displace = |env: &mut BatchedEnv, far: bool| {
        if far {
            env.rows_mut()[0].obstacles[0] = [450.0, 60.0, 14.0];
        }
        displace_followers(env);
    };
    let run = |gain: f32, far: bool| {
        let mut cfg = Config::default();
        assert_eq!(cfg.reward.clear_water_gain, 0.0, "off by default");
        cfg.reward.clear_water_gain = gain;
        let mut env = posed(&cfg);
        displace(&mut env, far);
        env.step(&cruise(3));
        let r = env.output().reward.to_vec();
        (
            formation_of(&env, 0),
            formation_of(&env, 1),
            formation_of(&env, 2),
            r,
        )
    };
    for far in [false, true] {
        let (l0, f1, f2, r0) = run(0.0, far);
        assert!(
            f1.0 < -0.15 && f2.1 < -0.3,
            "off their slots: {f1:?} {f2:?}"
        );
        let (l, g1, g2, r) = run(1.5, far);
        assert_eq!(l, l0, "the leader has no formation terms of its own");
        let k = if far { 2.5 } else { 1.0 };
        for (g, f) in [(g1, f1), (g2, f2)] {
            assert!(
                (g.0 - k * f.0).abs() < 1e-6 && (g.1 - k * f.1).abs() < 1e-6,
                "far {far}: {g:?} vs {k} x {f:?}"
            );
        }
        // The reward moves by the weighted extra of the two terms, and only the followers'.
        let w = Config::default().reward;
        for (v, f) in [(1, f1), (2, f2)] {
            let extra = (k - 1.0) * (w.w_distance * f.0 + w.w_angle * f.1);
            assert!((r[v] - r0[v] - extra).abs() < 1e-4, "far {far}, F{v}");
        }
        assert_eq!(r[0], r0[0]);
    }
}

#[test]
fn angle_bonus_rewards_a_followers_bearing_near_its_slot_only_in_clear_water() {
    // The followers off their slots (`displace_followers`), the obstacle of `posed` within r_det
    // of both or moved out of everyone's range.
    let run = |bonus: f32, width_deg: f32, far: bool| {
        let mut cfg = Config::default();
        assert_eq!(cfg.reward.angle_bonus, 0.0, "off by default");
        cfg.reward.angle_bonus = bonus;
        cfg.reward.angle_bonus_width_deg = width_deg;
        let mut env = posed(&cfg);
        if far {
            env.rows_mut()[0].obstacles[0] = [450.0, 60.0, 14.0];
        }
        displace_followers(&mut env);
        env.step(&cruise(3));
        let r = env.output().reward.to_vec();
        ((0..3).map(|v| formation_of(&env, v)).collect::<Vec<_>>(), r)
    };
    for far in [false, true] {
        let (f0, r0) = run(0.0, 5.0, far);
        let (a1, a2) = (-f0[1].1, -f0[2].1);
        assert!(
            a1 >= 0.0 && a1 < 0.5 && a2 > 0.3,
            "bearing errors (rad) {a1} {a2}"
        );
        // A tent 60 deg wide reaches both followers; one 5 deg wide only F1, on its bearing.
        for width in [60f32, 5.0] {
            let (f, r) = run(0.4, width, far);
            assert_eq!(f[0], f0[0], "the leader has no formation terms");
            assert_eq!(r[0], r0[0]);
            for v in [1, 2] {
                let reach = -f0[v].1 < width.to_radians();
                let want = if far && reach {
                    0.4 * (1.0 - (-f0[v].1) / width.to_radians())
                } else {
                    0.0
                };
                assert_eq!(
                    reach,
                    v == 1 || width > 30.0,
                    "F{v} in the {width} deg tent"
                );
                assert_eq!(f[v].0, f0[v].0, "the distance term is untouched");
                assert!(
                    (f[v].1 - f0[v].1 - want).abs() < 1e-6,
                    "far {far}, width {width}, F{v}: {} vs {} + {want}",
                    f[v].1,
                    f0[v].1
                );
                let w = Config::default().reward.w_angle;
                assert!((r[v] - r0[v] - w * want).abs() < 1e-4, "reward of F{v}");
                if far && reach {
                    assert!(want > 0.01, "F{v} inside the tent earns a bonus");
                }
            }
        }
    }
}

#[test]
fn a_leader_margin_widens_only_the_leaders_obstacle_term() {
    // The obstacle of `posed` (r 14 m) stands 18 m from the leader's centre and within range of
    // both followers.
    let obstacle_terms = |cfg: &Config| {
        let mut env = posed(cfg);
        env.step(&cruise(3));
        (0..3)
            .map(|v| terms_of(&env, v)[term::OBSTACLE])
            .collect::<Vec<_>>()
    };
    let base = Config::default();
    assert_eq!(
        base.reward.leader_margin(),
        base.reward.d_safe,
        "unset: d_safe"
    );
    let plain = obstacle_terms(&base);
    let mut cfg = Config::default();
    cfg.reward.d_safe_leader = Some(base.reward.d_safe + 6.0);
    let wide = obstacle_terms(&cfg);
    assert!(
        plain[0] < 0.0,
        "inside the paper's radius already: {plain:?}"
    );
    // Inside both radii the term is linear in the radius: 6 m more margin, 6 more penalty.
    assert!(
        (wide[0] - (plain[0] - 6.0)).abs() < 1e-3,
        "{wide:?} vs {plain:?}"
    );
    assert_eq!(&wide[1..], &plain[1..], "the followers keep d_safe");
}

#[test]
fn formation_share_adds_to_a_follower_that_leads_followers() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/five_vehicles.toml");
    let mut cfg = Config::from_file(std::path::Path::new(path)).unwrap();
    let act = cruise(5);
    let mut plain = BatchedEnv::new(&cfg, 1, 1).unwrap();
    plain.step(&act);
    cfg.reward.formation_share = 1.0;
    let mut shared = BatchedEnv::new(&cfg, 1, 1).unwrap();
    shared.step(&act);
    // F1 (vehicle 1) leads F3 (vehicle 3): its own terms plus F3's; F3 leads no one.
    let (own, f3) = (formation_of(&plain, 1), formation_of(&plain, 3));
    let got = formation_of(&shared, 1);
    assert!(f3.0 < 0.0 || f3.1 < 0.0, "F3 starts off its slot: {f3:?}");
    assert!(
        (got.0 - (own.0 + f3.0)).abs() < 1e-6 && (got.1 - (own.1 + f3.1)).abs() < 1e-6,
        "{got:?} vs {own:?} + {f3:?}"
    );
    assert_eq!(formation_of(&shared, 3), f3);
    let mean = |a: f32, b: f32| 0.5 * (a + b);
    let (p1, p2) = (formation_of(&plain, 1), formation_of(&plain, 2));
    let l = formation_of(&shared, 0);
    assert!((l.0 - mean(p1.0, p2.0)).abs() < 1e-6 && (l.1 - mean(p1.1, p2.1)).abs() < 1e-6);
}

#[test]
fn failure_share_charges_a_vehicle_with_followers_a_share_of_another_vehicles_collision() {
    // An obstacle on vehicle `v`: it collides in the first step, the others do not.
    let collide_at = |cfg: &Config, v: usize| {
        let mut env = posed(cfg);
        let s = env.rows()[0].veh[v];
        env.rows_mut()[0].obstacles[0] = [s[0], s[1], 3.0];
        env.refresh_obs();
        env.step(&cruise(3));
        env
    };
    let collide = |cfg: &Config| collide_at(cfg, 1);
    let failure = |env: &BatchedEnv, v: usize| terms_of(env, v)[term::FAILURE];
    for approach in [1, 2] {
        let mut base = Config::default();
        base.approach = shoal::config::Approach::from_number(approach).unwrap();
        assert_eq!(base.reward.failure_share, 0.0, "off by default");
        let env = collide(&base);
        assert_eq!(
            [failure(&env, 0), failure(&env, 1), failure(&env, 2)],
            [0.0, -1.0, 0.0],
            "approach {approach}, no share: only the vehicle that collided"
        );

        let mut cfg = base.clone();
        cfg.reward.failure_share = 0.4;
        let env = collide(&cfg);
        assert_eq!(
            [failure(&env, 0), failure(&env, 1), failure(&env, 2)],
            [-0.4, -1.0, 0.0],
            "approach {approach}, share 0.4: the leader answers for F1, F2 leads no one"
        );
        let env = collide_at(&cfg, 0);
        assert_eq!(
            [failure(&env, 0), failure(&env, 1), failure(&env, 2)],
            [-1.0, 0.0, 0.0],
            "approach {approach}, share 0.4, the leader collides: its own penalty only"
        );
        let w = cfg.reward.weights();
        for v in 0..3 {
            let t = terms_of(&env, v);
            let sum: f32 = (0..NUM_TERMS).map(|k| w[k] * t[k]).sum();
            assert!((env.output().reward[v] - sum).abs() < 1e-3, "vehicle {v}");
        }
    }
    // The five-vehicle tree: F3 (vehicle 3, F1's follower) collides; the leader, F1 and F2 lead
    // followers and are charged, F4 is not.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/five_vehicles.toml");
    let mut cfg = Config::from_file(std::path::Path::new(path)).unwrap();
    cfg.reward.failure_share = 0.25;
    let mut env = BatchedEnv::new(&cfg, 1, 1).unwrap();
    let f3 = env.rows()[0].veh[3];
    env.rows_mut()[0].obstacles.fill([0.0; 3]);
    env.rows_mut()[0].obstacles[0] = [f3[0], f3[1], 3.0];
    env.refresh_obs();
    env.step(&cruise(5));
    assert_eq!(
        (0..5).map(|v| failure(&env, v)).collect::<Vec<_>>(),
        [-0.25, -0.25, -0.25, -1.0, 0.0]
    );
    // No failure, no share: the posed formation flies on untouched.
    let mut cfg = Config::default();
    cfg.reward.failure_share = 1.0;
    let mut env = posed(&cfg);
    env.step(&cruise(3));
    assert_eq!((0..3).map(|v| failure(&env, v)).sum::<f32>(), 0.0);
}

/// `posed`'s leader at 2.5 m/s already turning right at 0.25 rad/s, stepped at full thrust and
/// full right rudder (the followers cruise).
fn hard_right(env: &mut BatchedEnv) {
    env.rows_mut()[0].veh[0][3] = 2.5;
    env.rows_mut()[0].veh[0][5] = -0.25;
    env.refresh_obs();
    let mut act = cruise(3);
    act[0] = 1.0;
    act[1] = -1.0;
    env.step(&act);
}

#[test]
fn slot_speed_charges_the_leader_for_a_turn_its_followers_cannot_fly() {
    // `posed`'s leader cruises straight at 1.5 m/s: its slots move at its own speed, inside the
    // followers' 1.36–2.83 m/s, so the key changes nothing.
    let base = Config::default();
    assert_eq!(base.reward.slot_speed, 0.0, "off by default");
    let mut cfg = Config::default();
    cfg.reward.slot_speed = 3.0;
    let straight = |cfg: &Config| {
        let mut env = posed(cfg);
        env.step(&cruise(3));
        terms_of(&env, 0)
    };
    assert_eq!(straight(&base), straight(&cfg));

    // A hard right turn at 2.5 m/s (full rudder): the left slot swings outward faster than any
    // follower flies. The leader's speed term pays the mean excess of its two slots over V_d;
    // the slot velocities by hand from the leader's state after the step.
    let turn = |cfg: &Config| {
        let mut env = posed(cfg);
        hard_right(&mut env);
        (
            terms_of(&env, 0),
            env.rows()[0].veh[0],
            env.output().reward[0],
        )
    };
    let (plain, _, _) = turn(&base);
    let (charged, s, reward) = turn(&cfg);
    let mut excess = 0.0;
    for lam in [150f32.to_radians(), -150f32.to_radians()] {
        let (a, p) = (s[2] + lam, s[2]);
        let vx = s[3] * p.cos() - s[4] * p.sin() - s[5] * 25.0 * a.sin();
        let vy = s[3] * p.sin() + s[4] * p.cos() + s[5] * 25.0 * a.cos();
        let w = vx.hypot(vy);
        excess += (w - 2.83).max(1.36 - w).max(0.0) / 2.0;
    }
    assert!(excess > 0.2, "the turn asks too much: {excess}");
    let want = plain[term::SPEED] - 3.0 * excess / cfg.env.desired_speed;
    assert!(
        (charged[term::SPEED] - want).abs() < 0.01,
        "{} against {want}",
        charged[term::SPEED]
    );
    for k in (0..NUM_TERMS).filter(|&k| k != term::SPEED) {
        assert_eq!(charged[k], plain[k], "term {k}");
    }
    let w = cfg.reward.weights();
    let sum: f32 = (0..NUM_TERMS).map(|k| w[k] * charged[k]).sum();
    assert!((reward - sum).abs() < 1e-4);
}

/// `train.slot_speed_ramp`: an environment whose slot-speed gain is set mid-run (the ramp's
/// setter) charges its leader what an environment configured with that gain charges.
#[test]
fn a_slot_speed_set_mid_run_charges_as_a_configured_one_would() {
    let mut cfg = Config::default();
    cfg.reward.slot_speed = 1.5;
    let mut want = posed(&cfg);
    hard_right(&mut want);
    cfg.reward.slot_speed = 0.0;
    let mut plain = posed(&cfg);
    hard_right(&mut plain);
    let mut env = posed(&cfg);
    env.set_slot_speed(1.5);
    hard_right(&mut env);
    assert!(terms_of(&env, 0)[term::SPEED] < terms_of(&plain, 0)[term::SPEED] - 0.1);
    assert_eq!(terms_of(&env, 0), terms_of(&want, 0));
    assert_eq!(env.output().reward, want.output().reward);
}

//! The WGSL kernels equal the CPU reference, on the software adapter (lavapipe).
//!
//! Generator draws are compared bit for bit. The environment is compared decision by decision from
//! identical states: before each step the CPU reference is given the kernel's state, both take
//! the same actions, and every output and the next state must agree within the tolerances below,
//! with the same rows terminating, truncating and resetting at the same steps. (Comparing free
//! runs would measure chaos, not correctness: the plant's yaw mode e-folds in 1.2 s, so one ULP
//! becomes metres within a minute.) 256 formations × 200 decisions, with current, delay and
//! navigation error on, for both approaches and both observation variants (and some of the extended parts alone).

use shoal::config::{Config, ObsPart, ObservationKind};
use shoal::gpu::device::test_adapter;
use shoal::gpu::wgsl_env::{WgslEnv, probe_draws};
use shoal::sim::env::{BatchedEnv, RowState, StepOutput, random_actions};
use shoal::sim::rng::{Key, Stream, draw_u32, normal, uniform_range, uniform01};

/// Tolerances, from what the differences are made of. WGSL `sin`, `cos`, `atan2`, `log`, `exp`
/// are not correctly rounded (lavapipe's are within a few ULP) and the shader compiler may fuse
/// multiply–adds, so one decision from identical states differs by a few ULP of the values
/// involved: measured on lavapipe, at most 6.1e-5 on states (positions ~500 m, where 1 ULP is
/// 3.1e-5), 3.8e-6 on observations, 5.5e-6 on rewards, 1.4e-5 on reward terms and 1.5e-5 on
/// running returns. The tolerances leave ~5× headroom for other drivers and stay far below what
/// a wrong coefficient produces (1 % on X_u|u| moves u by ~6e-4 in one decision).
const STATE_ABS_TOL: f32 = 3e-4; // ≈ 10 ULP at 500 m
const STATE_REL_TOL: f32 = 1e-6;
const OBS_TOL: f32 = 3e-5;
const REWARD_TOL: f32 = 1e-4;
const RETURN_TOL: f32 = 2e-4;
/// Box–Muller through WGSL `log`/`cos`: a few ULP of a value of order 1.
const NORMAL_TOL: f32 = 1e-5;
/// Approach 2's extended leader observation holds the circumcircle of the three vehicles (centre
/// in the leader's frame and radius, over the sonar range). For a nearly collinear formation the
/// circumcircle is ill-conditioned: its centre moves by (R / side)² times a position's ULPs, so a
/// 360 m circle over 25–50 m sides turns a few ULP of the positions into differences up to 1.2e-4
/// on values near 9, about 1.3e-5 relative (measured on lavapipe, seed 11, once the current's
/// frame change had put such a formation into the run).
/// These three elements get a relative tolerance of 1e-4: still 100× below a 1 % error.
const CIRCUMCIRCLE_REL_TOL: f32 = 1e-4;

fn close(a: f32, b: f32, abs: f32, rel: f32) -> bool {
    let d = (a - b).abs();
    // Angles wrapped to [-π, π) may land on opposite seams.
    let d = d.min((d - std::f32::consts::TAU).abs());
    d <= abs + rel * a.abs().max(b.abs())
}

fn assert_slices(what: &str, step: u32, a: &[f32], b: &[f32], abs: f32, rel: f32) {
    assert_eq!(a.len(), b.len(), "{what}: length");
    if std::env::var("SHOAL_PRINT_DIFF").is_ok() {
        let m = a
            .iter()
            .zip(b)
            .map(|(x, y)| {
                let d = (x - y).abs();
                d.min((d - std::f32::consts::TAU).abs())
            })
            .fold(0.0f32, f32::max);
        let w = what.split(' ').next().unwrap();
        eprintln!("DIFF {w} {m:e}");
    }
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            close(*x, *y, abs, rel),
            "{what} at step {step}, index {i}: CPU {x} vs WGSL {y}"
        );
    }
}

fn flat(row: &RowState) -> Vec<f32> {
    let mut v = Vec::new();
    row.veh.iter().for_each(|s| v.extend_from_slice(s));
    row.nav.iter().for_each(|s| v.extend_from_slice(s));
    row.ring.iter().for_each(|s| v.extend_from_slice(s));
    v.extend_from_slice(&row.target);
    v.extend_from_slice(&row.current);
    row.obstacles.iter().for_each(|s| v.extend_from_slice(s));
    v.extend_from_slice(&row.ep_return);
    v.extend_from_slice(&row.prev_rudder);
    v.push(row.head as f32);
    v.push(row.t as f32);
    v
}

fn assert_rows(step: u32, cpu: &[RowState], gpu: &[RowState]) {
    for (i, (c, g)) in cpu.iter().zip(gpu).enumerate() {
        assert_eq!(
            (c.head, c.t),
            (g.head, g.t),
            "row {i} at step {step}: ring head and episode step"
        );
        assert_slices(
            &format!("row {i} state"),
            step,
            &flat(c),
            &flat(g),
            STATE_ABS_TOL,
            STATE_REL_TOL,
        );
    }
}

/// Observations: `circumcircle` are the indices within a row of `row` values that hold the
/// circumcircle (compared with [`CIRCUMCIRCLE_REL_TOL`]), the rest with the observation tolerance.
fn assert_obs(
    what: &str,
    step: u32,
    a: &[f32],
    b: &[f32],
    row: usize,
    circumcircle: &std::ops::Range<usize>,
) {
    assert_eq!(a.len(), b.len(), "{what}: length");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let rel = if circumcircle.contains(&(i % row)) {
            CIRCUMCIRCLE_REL_TOL
        } else {
            STATE_REL_TOL
        };
        assert!(
            close(*x, *y, OBS_TOL, rel),
            "{what} at step {step}, index {i}: CPU {x} vs WGSL {y}"
        );
    }
}

fn assert_outputs(
    step: u32,
    c: &StepOutput,
    g: &StepOutput,
    row: usize,
    circumcircle: &std::ops::Range<usize>,
) {
    assert_eq!(c.terminated, g.terminated, "terminated rows at step {step}");
    assert_eq!(c.truncated, g.truncated, "truncated rows at step {step}");
    assert_eq!(c.events, g.events, "event bits at step {step}");
    assert_eq!(
        c.episode_length, g.episode_length,
        "episode lengths at step {step}"
    );
    assert_obs("obs", step, &c.obs, &g.obs, row, circumcircle);
    assert_obs(
        "final_obs",
        step,
        &c.final_obs,
        &g.final_obs,
        row,
        circumcircle,
    );
    assert_slices(
        "reward",
        step,
        &c.reward,
        &g.reward,
        REWARD_TOL,
        STATE_REL_TOL,
    );
    assert_slices("terms", step, &c.terms, &g.terms, REWARD_TOL, STATE_REL_TOL);
    assert_slices(
        "episode_return",
        step,
        &c.episode_return,
        &g.episode_return,
        RETURN_TOL,
        STATE_REL_TOL,
    );
}

#[test]
fn generator_draws_are_bit_exact() {
    let Some(dev) = test_adapter("generator_draws_are_bit_exact") else {
        return;
    };
    let streams = [
        Stream::Reset,
        Stream::Current,
        Stream::Delay,
        Stream::NavError,
        Stream::Exploration,
    ];
    let mut keys = Vec::new();
    for i in 0..4096u32 {
        let seed = (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        let s = streams[i as usize % streams.len()];
        keys.push([
            seed as u32,
            (seed >> 32) as u32,
            i % 300,
            i / 7,
            s as u32,
            (i * 2654435761) & 0x7fff_ffff,
        ]);
    }
    let got = probe_draws(&dev.device, &keys);
    for (k, g) in keys.iter().zip(&got) {
        let key = Key {
            seed_lo: k[0],
            seed_hi: k[1],
            env: k[2],
            step: k[3],
        };
        let s = streams
            .iter()
            .find(|s| **s as u32 == k[4])
            .copied()
            .unwrap();
        assert_eq!(g[0], draw_u32(key, s, k[5]), "draw_u32 for key {k:?}");
        assert_eq!(
            g[1],
            uniform01(key, s, k[5]).to_bits(),
            "uniform01 for key {k:?}"
        );
        let n = f32::from_bits(g[2]);
        assert!(
            (n - normal(key, s, k[5])).abs() <= NORMAL_TOL * (1.0 + n.abs()),
            "normal for key {k:?}"
        );
        let u = f32::from_bits(g[3]);
        // lo + (hi − lo)·u may be fused into one multiply–add: one rounding apart.
        assert!(
            (u - uniform_range(key, s, k[5], -3.0, 5.0)).abs() <= 1e-6,
            "uniform_range for key {k:?}"
        );
    }
}

fn config(approach: u8, observation: ObservationKind) -> Config {
    let mut cfg = Config::default();
    cfg.seed = 11;
    cfg.approach = shoal::config::Approach::from_number(approach as i64).unwrap();
    cfg.observation = observation;
    cfg.current.enabled = true;
    cfg.delay.enabled = true;
    cfg.nav_error.enabled = true;
    // Every reward term weighs in, the rudder-change term, the formation share, the clear-water
    // gain and bearing bonus, the failure share and the slot-speed excess (default 0) included; the AUV–AUV term has its own margin (3 m
    // against the obstacles' 5) and so has the leader's obstacle term (9 m).
    cfg.reward.w_rudder_change = 0.1;
    cfg.reward.formation_share = 0.5;
    cfg.reward.clear_water_gain = 0.7;
    cfg.reward.angle_bonus = 0.3;
    cfg.reward.angle_bonus_width_deg = 20.0;
    cfg.reward.failure_share = 0.4;
    cfg.reward.slot_speed = 0.8;
    cfg.reward.d_safe_auv = Some(3.0);
    cfg.reward.d_safe_leader = Some(9.0);
    // Short episodes, so the 200 decisions cross many resets.
    cfg.env.max_steps = 60;
    // The training distribution's variety: current in half the episodes, 2-6 obstacles of 8-20 m,
    // most off-path ones clustered.
    cfg.current.fraction = 0.5;
    cfg.obstacles.count_min = Some(2);
    cfg.obstacles.radius_min = 8.0;
    cfg.obstacles.radius_max = 20.0;
    cfg.obstacles.cluster_fraction = 0.7;
    cfg
}

fn equivalent(approach: u8, observation: ObservationKind) {
    equivalent_with_parts(approach, observation, None);
}

fn equivalent_with_parts(approach: u8, observation: ObservationKind, parts: Option<Vec<ObsPart>>) {
    equivalent_with(approach, observation, parts, |_| {});
}

fn equivalent_with(
    approach: u8,
    observation: ObservationKind,
    parts: Option<Vec<ObsPart>>,
    edit: impl Fn(&mut Config),
) {
    let name = format!("wgsl_equals_cpu_approach_{approach}_{observation:?}_{parts:?}");
    let Some(dev) = test_adapter(&name) else {
        return;
    };
    let mut cfg = config(approach, observation);
    cfg.extended_parts = parts;
    edit(&mut cfg);
    // Starts lie 200-300 m from every edge: a geofence range beyond that keeps its distance
    // reading off its clip.
    cfg.env.geofence_range = 320.0;
    let n = 256;
    let mut cpu = BatchedEnv::new(&cfg, n, 0).unwrap();
    let mut gpu = WgslEnv::new(&cfg, n, &dev.device, dev.max_binding).unwrap();
    // The resets agree: targets, obstacles, disturbance states, observations.
    assert_rows(0, cpu.rows(), &gpu.read_rows());
    assert_slices(
        "initial obs",
        0,
        &cpu.output().obs,
        &gpu.read_output().obs,
        OBS_TOL,
        STATE_REL_TOL,
    );
    // The resets cover the variety: episodes with and without current, several obstacle counts,
    // clustered obstacles.
    let rows0 = cpu.rows();
    assert!(rows0.iter().any(|r| r.current[2] == 1.0) && rows0.iter().any(|r| r.current[2] == 0.0));
    let counts: std::collections::BTreeSet<usize> = rows0
        .iter()
        .map(|r| r.obstacles.iter().filter(|o| o[2] > 0.0).count())
        .collect();
    assert!(counts.len() >= 4, "obstacle counts at reset: {counts:?}");
    let nveh = cfg.num_vehicles();
    let p = cpu.params();
    let row = p.obs_row;
    // The leader's last three extended elements in approach 2 (before the geofence's and the
    // neighbours' three and the followers' two each, when it observes them): the circumcircle.
    let circumcircle = if approach == 2 && cfg.has_part(ObsPart::Circumcircle) {
        let after = 3 * [ObsPart::Geofence, ObsPart::Neighbours]
            .iter()
            .filter(|q| cfg.has_part(**q))
            .count()
            + if cfg.has_part(ObsPart::Followers) {
                2 * (nveh - 1)
            } else {
                0
            };
        let end = p.obs_offset[0] + p.obs_dim[0] - after;
        end - 3..end
    } else {
        0..0
    };
    let mut actions = vec![0.0; n * nveh * 2];
    let (mut ends, mut terminations) = (0, 0);
    for k in 1..=200u32 {
        if k == 60 {
            // The formation share's ramp (`train.formation_share_ramp`): a new share from now on.
            cpu.set_formation_share(1.5);
            gpu.set_formation_share(1.5);
            // So does the slot speed's (`train.slot_speed_ramp`).
            cpu.set_slot_speed(2.5);
            gpu.set_slot_speed(2.5);
        }
        if k == 120 {
            // Curriculum switch (paper §5.3): episodes starting from now on have no obstacles.
            cpu.set_obstacles_active(false);
            gpu.set_obstacles_active(false);
        }
        random_actions(5, k, n, nveh, &mut actions);
        let start = gpu.read_rows();
        cpu.rows_mut().clone_from_slice(&start);
        let c = cpu.step(&actions).clone();
        gpu.step_host(&actions);
        let g = gpu.read_output();
        assert_outputs(k, &c, &g, row, &circumcircle);
        assert_rows(k, cpu.rows(), &gpu.read_rows());
        ends += c
            .terminated
            .iter()
            .zip(&c.truncated)
            .filter(|(a, b)| **a || **b)
            .count();
        terminations += c.terminated.iter().filter(|t| **t).count();
    }
    assert!(
        ends > n && terminations > 0,
        "the run must cross resets of both kinds ({ends} ends, {terminations} terminations)"
    );
    // Episodes begun after the switch at step 120 (at most 80 decisions old) have no obstacles.
    let rows = gpu.read_rows();
    let fresh: Vec<&RowState> = rows.iter().filter(|r| r.t < 80).collect();
    assert!(!fresh.is_empty());
    assert!(
        fresh
            .iter()
            .all(|r| r.obstacles.iter().all(|o| o[2] == 0.0)),
        "obstacles after the switch"
    );
}

#[test]
fn wgsl_equals_cpu_approach_1_paper_observation() {
    equivalent(1, ObservationKind::Paper);
}

#[test]
fn wgsl_equals_cpu_approach_1_extended_observation() {
    equivalent(1, ObservationKind::Extended);
}

#[test]
fn wgsl_equals_cpu_approach_2_paper_observation() {
    equivalent(2, ObservationKind::Paper);
}

#[test]
fn wgsl_equals_cpu_approach_2_extended_observation() {
    equivalent(2, ObservationKind::Extended);
}

/// `extended_parts` picks parts in the kernel as in the reference: approach 1 with the follower's
/// heading difference alone, approach 2 with own rates and the circumcircle (no bearings).
#[test]
fn wgsl_equals_cpu_with_some_extended_parts() {
    equivalent_with_parts(
        1,
        ObservationKind::Extended,
        Some(vec![ObsPart::HeadingDifference]),
    );
    equivalent_with_parts(
        2,
        ObservationKind::Extended,
        Some(vec![ObsPart::OwnRates, ObsPart::Circumcircle]),
    );
}

/// The geofence part (every vehicle's nearest arena edge) in the kernel as in the reference:
/// approach 1 with it alone, approach 2 with every part.
#[test]
fn wgsl_equals_cpu_with_the_geofence() {
    equivalent_with_parts(1, ObservationKind::Extended, Some(vec![ObsPart::Geofence]));
    equivalent_with_parts(2, ObservationKind::Extended, Some(ObsPart::ALL.to_vec()));
}

/// The neighbours part (every vehicle's nearest other vehicle in range) in the kernel as in the
/// reference: approach 2 with it alone, approach 1 with every part.
#[test]
fn wgsl_equals_cpu_with_the_neighbours() {
    equivalent_with_parts(
        2,
        ObservationKind::Extended,
        Some(vec![ObsPart::Neighbours]),
    );
    equivalent_with_parts(1, ObservationKind::Extended, Some(ObsPart::ALL.to_vec()));
}

/// The relayed-obstacle part (approach 2's followers: the nearest of the leader's obstacles) in
/// the kernel as in the reference: with it alone, and beside the neighbours.
#[test]
fn wgsl_equals_cpu_with_the_relayed_obstacle() {
    equivalent_with_parts(
        2,
        ObservationKind::Extended,
        Some(vec![ObsPart::RelayedObstacle]),
    );
    equivalent_with_parts(
        2,
        ObservationKind::Extended,
        Some(vec![ObsPart::Neighbours, ObsPart::RelayedObstacle]),
    );
}

/// The parent-rate part (every follower: its parent's yaw rate from the delayed message) in the
/// kernel as in the reference: approach 2 with it alone and approach 1 beside the own rates.
#[test]
fn wgsl_equals_cpu_with_the_parent_rate() {
    equivalent_with_parts(
        2,
        ObservationKind::Extended,
        Some(vec![ObsPart::ParentRate]),
    );
    equivalent_with_parts(
        1,
        ObservationKind::Extended,
        Some(vec![ObsPart::OwnRates, ObsPart::ParentRate]),
    );
}

/// The followers part (the leader: each direct follower's eq. 9 errors from its delayed message)
/// in the kernel as in the reference: approach 1 with it alone and approach 2 beside the
/// circumcircle and the parent's yaw rate.
#[test]
fn wgsl_equals_cpu_with_the_followers_errors() {
    equivalent_with_parts(1, ObservationKind::Extended, Some(vec![ObsPart::Followers]));
    equivalent_with_parts(
        2,
        ObservationKind::Extended,
        Some(vec![
            ObsPart::Circumcircle,
            ObsPart::ParentRate,
            ObsPart::Followers,
        ]),
    );
}

/// The leader's turn limit (`env.leader_turn_limit`): its rudder action a yaw-rate command, held
/// by the rate loop at every integration step, in the kernel as in the reference; both approaches.
#[test]
fn wgsl_equals_cpu_with_the_leader_turn_limit() {
    for approach in [1, 2] {
        equivalent_with(approach, ObservationKind::Extended, None, |c| {
            c.env.leader_turn_limit = 3.0;
        });
    }
}

/// The leader's limit opened near obstacles (`env.leader_turn_limit_near`), from the nearest
/// obstacle's surface distance at each decision's start, in the kernel as in the reference.
#[test]
fn wgsl_equals_cpu_with_the_leader_turn_limit_opened_near_obstacles() {
    for approach in [1, 2] {
        equivalent_with(approach, ObservationKind::Extended, None, |c| {
            c.env.leader_turn_limit = 3.0;
            c.env.leader_turn_limit_near = 15.0;
            c.env.leader_turn_near_range = 40.0;
        });
    }
}

/// The own-rudder part (every vehicle: its previous decision's last rudder over δ_max) in the
/// kernel as in the reference: approach 1 with it alone, and approach 2 beside the followers'
/// errors with the leader's turn limit, whose rate loop sets the leader's rudder.
#[test]
fn wgsl_equals_cpu_with_the_own_rudder() {
    equivalent_with_parts(1, ObservationKind::Extended, Some(vec![ObsPart::OwnRudder]));
    equivalent_with(
        2,
        ObservationKind::Extended,
        Some(vec![ObsPart::Followers, ObsPart::OwnRudder]),
        |c| c.env.leader_turn_limit = 6.0,
    );
}

/// Randomised starts (the leader's pose, each follower within `start_jitter` of its slot) and the
/// displaced share of them (within `displaced_jitter`) in the kernel as in the reference.
#[test]
fn wgsl_equals_cpu_with_randomised_and_displaced_starts() {
    let name = "wgsl_equals_cpu_with_randomised_and_displaced_starts";
    let Some(dev) = test_adapter(name) else {
        return;
    };
    let mut cfg = config(2, ObservationKind::Extended);
    cfg.env.randomize_start = true;
    cfg.env.displaced_fraction = 0.5;
    cfg.env.displaced_jitter = 30.0;
    let n = 256;
    let cpu = BatchedEnv::new(&cfg, n, 0).unwrap();
    let gpu = WgslEnv::new(&cfg, n, &dev.device, dev.max_binding).unwrap();
    let rows = cpu.rows();
    assert_rows(0, rows, &gpu.read_rows());
    // Both kinds of start are in the batch: against the same batch without displaced starts,
    // some formations moved and some did not.
    let mut plain = cfg.clone();
    plain.env.displaced_fraction = 0.0;
    let cpu0 = BatchedEnv::new(&plain, n, 0).unwrap();
    let far = rows
        .iter()
        .zip(cpu0.rows())
        .filter(|(a, b)| a.veh[1] != b.veh[1])
        .count();
    assert!(far > 0 && far < n, "displaced formations: {far} of {n}");
}

#[test]
fn batch_past_the_storage_binding_limit_is_refused_with_what_to_change() {
    let Some(dev) = test_adapter("batch_past_the_storage_binding_limit") else {
        return;
    };
    let cfg = config(1, ObservationKind::Paper);
    let stride =
        shoal::gpu::wgsl_env::Layout::new(&shoal::sim::env::EnvParams::new(&cfg).unwrap()).stride;
    let too_many = (dev.max_binding / (4 * stride as u64)) as usize + 1;
    let err = WgslEnv::new(&cfg, too_many, &dev.device, dev.max_binding)
        .err()
        .expect("must refuse")
        .to_string();
    assert!(
        err.contains("max_storage_buffer_binding_size")
            && err.contains(&format!("--envs {}", too_many - 1)),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1);
}

#[test]
fn trainer_bench_prints_one_json_object_with_both_backends() {
    let Some(_) = test_adapter("trainer_bench_prints_one_json_object") else {
        return;
    };
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args([
            "bench", "--device", "software", "--envs", "64", "--secs", "0.05", "--json",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    assert_eq!(text.trim().lines().count(), 1, "{text}");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let backends: Vec<&str> = v["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["backend"].as_str().unwrap())
        .collect();
    assert_eq!(backends, ["wgsl", "cpu"]);
    assert!(v["results"][0]["formation_steps_per_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn ou_noise_on_the_device_equals_the_host_process() {
    use shoal::learn::noise::{OuDevice, OuNoise};
    let Some(dev) = test_adapter("ou_noise_on_the_device_equals_the_host_process") else {
        return;
    };
    let (rows, per_row) = (256, 6);
    let sigma: Vec<f32> = (0..rows).map(|r| 0.05 + 0.002 * r as f32).collect();
    let mut cpu = OuNoise::new(9, rows, per_row, 0.15, 0.0, sigma.clone());
    let mut gpu = OuDevice::new(&dev.device, 9, rows, per_row, 0.15, 0.0, &sigma);
    let mut policy = vec![0.0; rows * per_row];
    for k in 1..=100u32 {
        random_actions(2, k, rows, per_row / 2, &mut policy);
        // Some rows end their episode at each step.
        let ended: Vec<bool> = (0..rows).map(|r| (r as u32 + k) % 17 == 0).collect();
        let done: Vec<f32> = ended
            .iter()
            .flat_map(|e| [*e as u8 as f32, 0.0, 0.0, 0.0])
            .collect();
        let want = cpu.apply(k, &policy, &ended);
        let p = burn::tensor::Tensor::<1>::from_data(
            burn::tensor::TensorData::new(policy.clone(), [policy.len()]),
            &dev.device,
        );
        let d = burn::tensor::Tensor::<1>::from_data(
            burn::tensor::TensorData::new(done, [rows * 4]),
            &dev.device,
        );
        let got = gpu
            .apply(k, p, d)
            .into_data()
            .as_slice::<f32>()
            .unwrap()
            .to_vec();
        // Normals differ by a few ULP (NORMAL_TOL), accumulated through ≤ 100 AR(1) steps.
        assert_slices("ou actions", k, &want, &got, 1e-4, 0.0);
        assert_slices("ou state", k, &cpu.state, &gpu.read_state(), 1e-4, 0.0);
    }
}

/// `trainer eval --device gpu|software` steps the WGSL environment and reads rows back: the same
/// episodes give the same outcomes and formation errors as on the CPU reference — for the baseline
/// on random episodes with every disturbance on, and for a posed scenario (its start is written
/// into the kernel's state).
#[test]
fn evaluation_on_the_wgsl_environment_matches_the_cpu_reference() {
    use shoal::eval::{Controller, Request, metrics, run};
    let Some(dev) = test_adapter("evaluation_on_the_wgsl_environment_matches_the_cpu_reference")
    else {
        return;
    };
    let mut cfg = Config::default();
    cfg.current.enabled = true;
    cfg.delay.enabled = true;
    cfg.nav_error.enabled = true;
    let s = shoal::eval::scenario::named("obstacles_1")
        .unwrap()
        .remove(0);
    for scenario in [None, Some(&s)] {
        let go = |wgsl| {
            let req = Request {
                cfg: &cfg,
                episodes: 64,
                seed: 5,
                scenario,
                record: 1,
                wgsl,
            };
            run(&req, &mut Controller::Baseline).unwrap()
        };
        let (cpu, cpu_tr) = go(None);
        let (gpu, gpu_tr) = go(Some((&dev.device, dev.max_binding)));
        let (a, b) = (metrics(&cpu, 0.5), metrics(&gpu, 0.5));
        let what = scenario.map_or("random", |s| s.name.as_str());
        let same_ends = cpu
            .iter()
            .zip(&gpu)
            .filter(|(x, y)| x.events == y.events)
            .count();
        assert!(
            same_ends >= 62,
            "{what}: {same_ends}/64 episodes ended the same way"
        );
        assert!(
            (a.success_rate.value - b.success_rate.value).abs() <= 2.0 / 64.0,
            "{what}: {a} vs {b}"
        );
        let rel = (a.formation_dist_rmse_m.value - b.formation_dist_rmse_m.value).abs()
            / a.formation_dist_rmse_m.value;
        assert!(rel < 0.05, "{what}: formation RMS {a} vs {b}");
        // The first recorded decision is the same start.
        assert_eq!(cpu_tr[0].veh[0], gpu_tr[0].veh[0], "{what}");
    }
}

/// What holds over whole episodes (README, `--device`): the WGSL path equals the CPU reference per
/// decision, not bit for bit over hundreds of decisions of a chaotic plant, so single episodes
/// may end differently; the shipped policy's metrics over the same episodes must agree within
/// their 95 % intervals. `SHOAL_EQUIV_EPISODES` sets the episodes (default 200).
#[test]
fn whole_episode_metrics_on_the_wgsl_path_agree_with_the_cpu_reference_within_their_intervals() {
    use shoal::eval::{Controller, Request, metrics, run};
    let Some(dev) = test_adapter("whole_episode_metrics_agree_within_their_intervals") else {
        return;
    };
    let episodes = std::env::var("SHOAL_EQUIV_EPISODES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    let cpu_dev = burn::tensor::Device::flex();
    let on_cpu = shoal::learn::policy::load(
        &shoal::learn::policy::shipped_dir(shoal::config::Approach::AllSense),
        &cpu_dev,
    )
    .unwrap();
    let on_gpu = shoal::learn::policy::load(
        &shoal::learn::policy::shipped_dir(shoal::config::Approach::AllSense),
        &dev.device,
    )
    .unwrap();
    let cfg = on_cpu.meta.config.clone();
    let go = |wgsl, ctl: &mut Controller| {
        let req = Request {
            cfg: &cfg,
            episodes,
            seed: 20261212,
            scenario: None,
            record: 0,
            wgsl,
        };
        metrics(&run(&req, ctl).unwrap().0, cfg.env.decision_interval)
    };
    let a = go(None, &mut Controller::Policy(&on_cpu, cpu_dev.clone()));
    let b = go(
        Some((&dev.device, dev.max_binding)),
        &mut Controller::Policy(&on_gpu, dev.device.clone()),
    );
    let overlap = |x: [f64; 2], y: [f64; 2]| x[0] <= y[1] && y[0] <= x[1];
    for (name, x, y) in [
        ("success", a.success_rate.ci95, b.success_rate.ci95),
        ("collision", a.collision_rate.ci95, b.collision_rate.ci95),
        ("timeout", a.timeout_rate.ci95, b.timeout_rate.ci95),
        ("left arena", a.left_arena_rate.ci95, b.left_arena_rate.ci95),
        (
            "formation distance",
            a.formation_dist_rmse_m.ci95,
            b.formation_dist_rmse_m.ci95,
        ),
        (
            "formation angle",
            a.formation_angle_rmse_deg.ci95,
            b.formation_angle_rmse_deg.ci95,
        ),
    ] {
        assert!(
            overlap(x, y),
            "{name}: CPU {x:?} vs WGSL {y:?} over {episodes} episodes"
        );
    }
    eprintln!(
        "{episodes} episodes, CPU vs WGSL: success {:.4} vs {:.4}, distance RMS {:.4} vs {:.4} m, angle RMS {:.3} vs {:.3} deg",
        a.success_rate.value,
        b.success_rate.value,
        a.formation_dist_rmse_m.value,
        b.formation_dist_rmse_m.value,
        a.formation_angle_rmse_deg.value,
        b.formation_angle_rmse_deg.value
    );
}

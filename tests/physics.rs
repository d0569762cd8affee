//! The REMUS plant (eq. 1, Table 2) behaves as the physics says it must: thrust balances quadratic
//! drag at the paper's design speed, the hull is mirror-symmetric, nothing turns without a rudder,
//! Prestero's larger cross-flow drag damps sway, RK4 at the default step has converged, the yaw
//! mode is open-loop unstable (why decisions must be frequent), and the current enters through the
//! relative velocity (a vehicle without thrust drifts with the water).

use std::f32::consts::PI;

use shoal::sim::simulate::{Segment, plant_of, simulate};
use shoal::sim::vehicle::{Plant, Preset, VehicleState, rk4_step};

fn run(
    plant: &Plant,
    s0: VehicleState,
    x_prop: f32,
    rudder: f32,
    current: (f32, f32),
    dt: f32,
    secs: f32,
) -> Vec<VehicleState> {
    let mut s = s0;
    let mut out = vec![s];
    for _ in 0..(secs / dt).round() as usize {
        s = rk4_step(plant, &s, x_prop, rudder, current.0, current.1, dt);
        out.push(s);
    }
    out
}

/// [`run`] from 1.5 m/s straight ahead at the origin, no current, 0.1 s steps.
fn cruising(plant: &Plant, x_prop: f32, rudder: f32, secs: f32) -> Vec<VehicleState> {
    run(
        plant,
        [0.0, 0.0, 0.0, 1.5, 0.0, 0.0],
        x_prop,
        rudder,
        (0.0, 0.0),
        0.1,
        secs,
    )
}

/// `trainer simulate`'s integration: from rest at the origin, constant thrust and a centred
/// rudder for `secs`, 0.1 s steps, no current.
fn from_rest(plant: &Plant, secs: f32, x_prop: f32) -> Vec<(f32, VehicleState)> {
    let seg = Segment {
        t_end: secs,
        x_prop,
        rudder: 0.0,
    };
    simulate(plant, &[seg], 0.1, (0.0, 0.0))
}

#[test]
fn thrust_3_64_n_settles_at_1_5_m_s() {
    let p = plant_of(Preset::Paper);
    let traj = from_rest(&p, 300.0, 3.64);
    let u = traj.last().unwrap().1[3];
    assert!(
        (u - 1.5).abs() <= 0.015,
        "surge settled at {u} m/s, want 1.50 ± 1 %"
    );
    // Settled: the last 10 s change it by less than 0.1 %.
    let u_before = traj[traj.len() - 101].1[3];
    assert!(
        (u - u_before).abs() < 1.5e-3,
        "still accelerating: {u_before} → {u}"
    );
}

#[test]
fn mirrored_rudder_gives_mirrored_turns() {
    let p = plant_of(Preset::Paper);
    let s0 = [0.0, 0.0, 0.0, 1.5, 0.0, 0.0];
    let a = run(&p, s0, 8.0, 10f32.to_radians(), (0.0, 0.0), 0.1, 60.0);
    let b = run(&p, s0, 8.0, -10f32.to_radians(), (0.0, 0.0), 0.1, 60.0);
    let turned = a.last().unwrap()[2].abs();
    assert!(
        turned > PI / 2.0,
        "a 10° rudder for 60 s must turn the vehicle (turned {turned} rad)"
    );
    for (sa, sb) in a.iter().zip(&b) {
        for (i, sign) in [
            (0, 1.0),
            (1, -1.0),
            (2, -1.0),
            (3, 1.0),
            (4, -1.0),
            (5, -1.0),
        ] {
            assert!(
                (sa[i] - sign * sb[i]).abs() <= 1e-4 * (1.0 + sa[i].abs()),
                "component {i}: {} vs {}",
                sa[i],
                sb[i]
            );
        }
    }
}

#[test]
fn positive_rudder_turns_clockwise() {
    // N_uuδr < 0: a positive rudder gives a negative (clockwise, rightward) yaw rate.
    let p = plant_of(Preset::Paper);
    let a = cruising(&p, 8.0, 5f32.to_radians(), 5.0);
    assert!(a.last().unwrap()[5] < 0.0 && a.last().unwrap()[1] < 0.0);
}

#[test]
fn straight_running_with_zero_rudder_stays_straight() {
    let p = plant_of(Preset::Paper);
    let traj = from_rest(&p, 200.0, 13.0);
    let end = traj.last().unwrap().1;
    assert!(
        end[0] > 300.0,
        "full thrust for 200 s covers > 300 m (got {})",
        end[0]
    );
    for (_, s) in &traj {
        assert_eq!(
            [s[1], s[2], s[4], s[5]],
            [0.0; 4],
            "no sway, heading or yaw without rudder"
        );
    }
}

#[test]
fn prestero_preset_damps_sway_more() {
    // An initial sway of 0.3 m/s at cruise speed: the larger cross-flow drag kills it faster.
    let s0 = [0.0, 0.0, 0.0, 1.5, 0.3, 0.0];
    let [paper, prestero] = [Preset::Paper, Preset::Prestero]
        .map(|preset| run(&plant_of(preset), s0, 3.64, 0.0, (0.0, 0.0), 0.01, 1.0));
    let (vp, vq) = (
        paper.last().unwrap()[4].abs(),
        prestero.last().unwrap()[4].abs(),
    );
    assert!(vq < 0.5 * vp, "after 1 s: |v| paper {vp}, prestero {vq}");
}

#[test]
fn rk4_at_0_1_s_agrees_with_0_01_s_within_0_1_percent_of_distance() {
    let p = plant_of(Preset::Paper);
    let s0 = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0];
    let rudder = 10f32.to_radians();
    let coarse = run(&p, s0, 8.0, rudder, (0.0, 0.0), 0.1, 100.0);
    let fine = run(&p, s0, 8.0, rudder, (0.0, 0.0), 0.01, 100.0);
    let path: f32 = fine
        .windows(2)
        .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
        .sum();
    for (k, c) in coarse.iter().enumerate() {
        let f = fine[10 * k];
        let err = ((c[0] - f[0]).powi(2) + (c[1] - f[1]).powi(2)).sqrt();
        assert!(
            err <= 1e-3 * path,
            "t = {} s: position differs by {err} m over a {path} m path",
            k as f32 * 0.1
        );
    }
    assert!(
        fine.last().unwrap()[2].abs() > 2.0 * PI,
        "the test must turn through at least a full circle"
    );
}

#[test]
fn short_rudder_pulse_leaves_a_steady_turn() {
    // Directional instability: after a 2 s, 5° pulse the yaw rate does not decay back to zero.
    let p = plant_of(Preset::Paper);
    let after_pulse = cruising(&p, 3.64, 5f32.to_radians(), 2.0);
    let s = *after_pulse.last().unwrap();
    let later = run(&p, s, 3.64, 0.0, (0.0, 0.0), 0.1, 60.0);
    let r_end = later.last().unwrap()[5];
    assert!(
        r_end.abs() > 0.5 * s[5].abs(),
        "yaw rate decayed from {} to {r_end}: the plant would be stable",
        s[5]
    );
}

#[test]
fn vehicle_at_rest_in_the_water_drifts_with_the_current() {
    // Moving exactly with the water, the relative velocity is zero: no force, so the vehicle keeps
    // the current's velocity.
    let p = plant_of(Preset::Paper);
    let (vc, beta) = (0.3f32, 70f32.to_radians());
    let s0 = [0.0, 0.0, 0.0, vc * beta.cos(), vc * beta.sin(), 0.0];
    let traj = run(&p, s0, 0.0, 0.0, (vc, beta), 0.1, 100.0);
    let s = traj.last().unwrap();
    assert!(
        (s[3] - s0[3]).abs() < 1e-5 && (s[4] - s0[4]).abs() < 1e-5 && s[5].abs() < 1e-6,
        "{s:?}"
    );
    assert!(
        (s[0] - 100.0 * s0[3]).abs() < 1e-2 && (s[1] - 100.0 * s0[4]).abs() < 1e-2,
        "{s:?}"
    );
}

#[test]
fn following_current_adds_to_ground_speed() {
    // A head current (β − ψ = π) is left out: f32 sin(π) ≈ −8.7e-8 seeds the yaw instability.
    let p = plant_of(Preset::Paper);
    let s0 = [0.0, 0.0, 0.0, 1.5, 0.0, 0.0];
    let still = run(&p, s0, 3.64, 0.0, (0.0, 0.0), 0.1, 60.0)
        .last()
        .unwrap()[3];
    let follow = run(&p, s0, 3.64, 0.0, (0.2, 0.0), 0.1, 60.0)
        .last()
        .unwrap()[3];
    assert!(
        (follow - still - 0.2).abs() < 0.01,
        "ground surge {still} still vs {follow} following"
    );
}

#[test]
fn yaw_perturbation_grows_faster_than_one_decision_can_ignore() {
    // The measured e-folding time of a yaw-rate perturbation at 1.5 m/s is ~1.2 s, which is why the
    // decision interval defaults to 0.5 s (see MODEL.md). Growth over 4 s: ×29.
    let p = plant_of(Preset::Paper);
    let traj = run(
        &p,
        [0.0, 0.0, 0.0, 1.5, 0.0, 1e-6],
        3.64,
        0.0,
        (0.0, 0.0),
        0.1,
        4.0,
    );
    let growth = traj.last().unwrap()[5] / 1e-6;
    assert!(
        growth > 10.0 && growth < 100.0,
        "yaw-rate growth over 4 s: ×{growth}"
    );
}

#[test]
fn going_backwards_through_the_water_stays_bounded() {
    // A vehicle pushed backwards and sideways (as a trained leader was, in approach 2 with
    // current: u −0.22 m/s, v −3 m/s, full rudder, minimum thrust) must recover, not diverge. With
    // `u_r` in the lift terms it did: u, v, r reached 1e28–1e32 within seconds. Using |u_r| there
    // keeps forward flight unchanged and the lift dissipative going backwards (MODEL.md).
    let p = plant_of(Preset::Paper);
    let s0 = [0.0, 0.0, 1.56, -0.22, -2.99, 0.02];
    let traj = run(&p, s0, 3.0, 20f32.to_radians(), (0.21, 2.14), 0.1, 120.0);
    for s in &traj {
        assert!(
            s[3].abs() < 3.0 && s[4].abs() < 3.5 && s[5].abs() < 2.0,
            "diverged: {s:?}"
        );
    }
}

//! The REMUS 3-DOF plant: paper eq. (1) with Table 2, ocean current through relative velocity
//! (eqs 25–26), the affine action map, and one fixed-step RK4 integration step.
//!
//! Frame: x east, y north (a plot's x right, y up), ψ counter-clockwise from +x, body y to port,
//! so a follower on the left sits at a positive bearing and a positive yaw rate turns left. The
//! model is mirror-symmetric, so this only fixes the rudder's sign: with `N_uuδr < 0` a positive
//! rudder turns the vehicle clockwise (right). The paper's §5.2 start poses put F1 left and F2
//! right of the leader only when all head +y (ψ = 90°), which is the default (see `docs/MODEL.md`). The state integrated is the
//! ground-referenced body velocity `(u, v, r)`; hydrodynamic terms see the velocity relative to the
//! water `(u − u_c, v − v_c)` as eq. 26 writes them (see `docs/MODEL.md`).
//!
//! Every function here has a WGSL twin of the same name in `shaders/` (issue 3) and keeps its order
//! of operations; all arithmetic is `f32` so the twin can match it.

use serde::{Deserialize, Serialize};

/// Hydrodynamic coefficients and rigid-body data of one vehicle (Table 2 names, SI units).
/// `repr(C)` and `Pod`: uploaded as is into the WGSL `Coef` struct (`shaders/params.wgsl`).
#[repr(C)]
#[derive(
    Clone, Copy, Debug, PartialEq, Serialize, Deserialize, bytemuck::Pod, bytemuck::Zeroable,
)]
#[allow(missing_docs)] // field names are the paper's symbols; units in Table 1
pub struct Coefficients {
    pub m: f32,
    pub iz: f32,
    pub x_g: f32,
    pub y_g: f32,
    pub x_udot: f32,
    pub y_vdot: f32,
    pub y_rdot: f32,
    pub n_vdot: f32,
    pub n_rdot: f32,
    pub x_uu: f32,
    pub x_vr: f32,
    pub x_rr: f32,
    pub y_vv: f32,
    pub y_rr: f32,
    pub y_ur: f32,
    pub y_uv: f32,
    pub y_uud: f32,
    pub n_vv: f32,
    pub n_rr: f32,
    pub n_ur: f32,
    pub n_uv: f32,
    pub n_uud: f32,
}

pub use crate::config::Preset;

impl Preset {
    /// The coefficient set, with the centre of gravity at `(x_g, y_g)`.
    pub fn coefficients(self, x_g: f32, y_g: f32) -> Coefficients {
        let paper = Coefficients {
            m: 30.51,
            iz: 3.45,
            x_g,
            y_g,
            x_udot: -0.94,
            y_vdot: -35.5,
            y_rdot: 1.93,
            n_vdot: 1.93,
            n_rdot: -4.88,
            x_uu: -1.62,
            x_vr: 35.5,
            x_rr: -1.93,
            y_vv: -1.31,
            y_rr: 0.632,
            y_ur: 5.22,
            y_uv: -28.6,
            y_uud: 9.64,
            n_vv: -3.18,
            n_rr: -94.0,
            n_ur: -2.0,
            n_uv: -24.0,
            n_uud: -6.15,
        };
        match self {
            Preset::Paper => paper,
            Preset::Prestero => Coefficients {
                y_vv: -1310.0,
                ..paper
            },
        }
    }
}

/// Actuator limits of §5.1.1 and the affine map from normalised actions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActuatorLimits {
    /// Propeller thrust range, N.
    pub thrust: [f32; 2],
    /// Rudder deflection magnitude, rad.
    pub rudder_max: f32,
}

impl Default for ActuatorLimits {
    fn default() -> Self {
        ActuatorLimits {
            thrust: [3.0, 13.0],
            rudder_max: 20f32.to_radians(),
        }
    }
}

impl ActuatorLimits {
    /// Maps a normalised action in `[-1, 1]²` (clamped) to `(X_prop N, δ_r rad)`. Twin: `action_to_inputs`.
    #[inline]
    pub fn action_to_inputs(&self, a_thrust: f32, a_rudder: f32) -> (f32, f32) {
        let at = a_thrust.clamp(-1.0, 1.0);
        let ar = a_rudder.clamp(-1.0, 1.0);
        let mid = 0.5 * (self.thrust[0] + self.thrust[1]);
        let half = 0.5 * (self.thrust[1] - self.thrust[0]);
        (mid + half * at, self.rudder_max * ar)
    }

    /// The normalised thrust action (clamped to `[-1, 1]`) that asks for `x_prop` N: the inverse
    /// of [`ActuatorLimits::action_to_inputs`]'s thrust half.
    #[inline]
    pub fn thrust_to_action(&self, x_prop: f32) -> f32 {
        let mid = 0.5 * (self.thrust[0] + self.thrust[1]);
        let half = 0.5 * (self.thrust[1] - self.thrust[0]);
        ((x_prop - mid) / half).clamp(-1.0, 1.0)
    }
}

/// Proportional gain of [`rate_loop_rudder`], rad of rudder per rad/s of yaw-rate error.
pub const RATE_LOOP_GAIN: f32 = 2.0;
/// Feed-forward of [`rate_loop_rudder`], rad of rudder per rad/s of commanded yaw rate: about
/// the rudder that holds a steady turn of the paper's REMUS at 1.3–2.8 m/s (the plant is
/// directionally unstable, so a steady turn needs rudder *against* it; MODEL.md).
pub const RATE_LOOP_FEEDFORWARD: f32 = 0.5;

/// The rudder (rad) of a yaw-rate loop that holds `r_cmd` (rad/s) from the present yaw rate `r`:
/// `RATE_LOOP_GAIN · (r − r_cmd) + RATE_LOOP_FEEDFORWARD · r_cmd`, clamped to `±rudder_max`. A
/// positive rudder turns the vehicle clockwise (`r` < 0). Run at every integration step for a
/// vehicle with `env.leader_turn_limit` (MODEL.md, "The leader's turn limit"). Twin:
/// `rate_loop_rudder`.
#[inline]
pub fn rate_loop_rudder(r_cmd: f32, r: f32, rudder_max: f32) -> f32 {
    (RATE_LOOP_GAIN * (r - r_cmd) + RATE_LOOP_FEEDFORWARD * r_cmd).clamp(-rudder_max, rudder_max)
}

/// The steady straight-line speeds at the ends of the thrust range, m/s: the plant integrated
/// from rest with the rudder centred and no current for 600 s in steps of `dt` (1.36 and 2.83 m/s
/// for the paper's REMUS at 3 and 13 N). A follower can hold any speed between them.
pub fn steady_speeds(plant: &Plant, limits: &ActuatorLimits, dt: f32) -> [f32; 2] {
    limits.thrust.map(|x_prop| {
        let mut s = [0.0f32; 6];
        for _ in 0..(600.0 / dt).ceil() as usize {
            s = rk4_step(plant, &s, x_prop, 0.0, 0.0, 0.0, dt);
        }
        (s[3] * s[3] + s[4] * s[4]).sqrt()
    })
}

/// The plant as the integrator needs it: coefficients plus the inverse of the 3×3 mass matrix of
/// eq. (1), computed once (row-major).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plant {
    /// Coefficients used for the force terms.
    pub c: Coefficients,
    /// Inverse mass matrix (rigid body + added mass), row-major, rows = (u̇, v̇, ṙ).
    pub m_inv: [f32; 9],
}

impl Plant {
    /// Builds the plant, inverting the mass matrix of eq. (1) as written (x_g, y_g kept).
    pub fn new(c: Coefficients) -> Self {
        let (m, xg, yg) = (c.m as f64, c.x_g as f64, c.y_g as f64);
        // Rows: surge, sway, yaw; columns: u̇, v̇, ṙ.
        let a = [
            [m - c.x_udot as f64, 0.0, -m * yg],
            [0.0, m - c.y_vdot as f64, m * xg - c.y_rdot as f64],
            [
                -m * yg,
                m * xg - c.n_vdot as f64,
                c.iz as f64 - c.n_rdot as f64,
            ],
        ];
        let inv = invert3(a);
        let mut m_inv = [0f32; 9];
        for i in 0..3 {
            for j in 0..3 {
                m_inv[3 * i + j] = inv[i][j] as f32;
            }
        }
        Plant { c, m_inv }
    }
}

fn invert3(a: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let cof =
        |r0: usize, r1: usize, c0: usize, c1: usize| a[r0][c0] * a[r1][c1] - a[r0][c1] * a[r1][c0];
    let det = a[0][0] * cof(1, 2, 1, 2) - a[0][1] * cof(1, 2, 0, 2) + a[0][2] * cof(1, 2, 0, 1);
    assert!(det.abs() > 1e-9, "mass matrix is singular (det {det})");
    let adj = [
        [cof(1, 2, 1, 2), -cof(0, 2, 1, 2), cof(0, 1, 1, 2)],
        [-cof(1, 2, 0, 2), cof(0, 2, 0, 2), -cof(0, 1, 0, 2)],
        [cof(1, 2, 0, 1), -cof(0, 2, 0, 1), cof(0, 1, 0, 1)],
    ];
    adj.map(|row| row.map(|x| x / det))
}

/// Pose and body velocity of one vehicle: `[x, y, ψ, u, v, r]` (m, m, rad, m/s, m/s, rad/s).
pub type VehicleState = [f32; 6];

/// Time derivative of the state under thrust `x_prop` (N), rudder `delta_r` (rad) and an
/// earth-fixed current of speed `vc` (m/s) toward direction `beta_c` (rad). Twin: `derivs`.
#[inline]
pub fn derivs(
    p: &Plant,
    s: &VehicleState,
    x_prop: f32,
    delta_r: f32,
    vc: f32,
    beta_c: f32,
) -> VehicleState {
    let c = &p.c;
    let (psi, u, v, r) = (s[2], s[3], s[4], s[5]);
    let (sp, cp) = psi.sin_cos();
    // Eq. 25: current in the body frame, relative velocity.
    let rel = beta_c - psi;
    let ur = u - vc * rel.cos();
    let vr = v - vc * rel.sin();
    // Eq. 26 right-hand sides, with the rigid-body Coriolis terms moved to the right.
    let fu = c.m * (vr * r + c.x_g * r * r)
        + c.x_uu * ur.abs() * ur
        + c.x_vr * vr * r
        + c.x_rr * r * r
        + x_prop;
    let fv = -c.m * (ur * r - c.y_g * r * r)
        + c.y_vv * vr.abs() * vr
        + c.y_rr * r.abs() * r
        + c.y_ur * ur.abs() * r
        + c.y_uv * ur.abs() * vr
        + c.y_uud * ur * ur * delta_r;
    let fr = -c.m * (c.x_g * ur * r + c.y_g * vr * r)
        + c.n_vv * vr.abs() * vr
        + c.n_rr * r.abs() * r
        + c.n_ur * ur.abs() * r
        + c.n_uv * ur.abs() * vr
        + c.n_uud * ur * ur * delta_r;
    let mi = &p.m_inv;
    [
        cp * u - sp * v,
        sp * u + cp * v,
        r,
        mi[0] * fu + mi[1] * fv + mi[2] * fr,
        mi[3] * fu + mi[4] * fv + mi[5] * fr,
        mi[6] * fu + mi[7] * fv + mi[8] * fr,
    ]
}

/// One classical RK4 step of length `dt` with inputs held constant. Twin: `rk4_step`.
#[inline]
pub fn rk4_step(
    p: &Plant,
    s: &VehicleState,
    x_prop: f32,
    delta_r: f32,
    vc: f32,
    beta_c: f32,
    dt: f32,
) -> VehicleState {
    let k1 = derivs(p, s, x_prop, delta_r, vc, beta_c);
    let s2 = add_scaled(s, &k1, 0.5 * dt);
    let k2 = derivs(p, &s2, x_prop, delta_r, vc, beta_c);
    let s3 = add_scaled(s, &k2, 0.5 * dt);
    let k3 = derivs(p, &s3, x_prop, delta_r, vc, beta_c);
    let s4 = add_scaled(s, &k3, dt);
    let k4 = derivs(p, &s4, x_prop, delta_r, vc, beta_c);
    let mut out = *s;
    for i in 0..6 {
        out[i] = s[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    out
}

#[inline]
fn add_scaled(s: &VehicleState, k: &VehicleState, h: f32) -> VehicleState {
    let mut out = *s;
    for i in 0..6 {
        out[i] = s[i] + h * k[i];
    }
    out
}

#[cfg(test)]
mod tests {
    //! The mass-matrix inverse must be exact to f32 precision; physics behaviour is tested in
    //! `tests/physics.rs`.
    use super::*;

    #[test]
    fn the_steady_speeds_are_the_documented_ends_of_the_thrust_range() {
        // MODEL.md: 3 N holds 1.36 m/s, 13 N 2.83 m/s (the paper preset, rudder centred).
        let plant = Plant::new(Preset::Paper.coefficients(0.0, 0.0));
        let [lo, hi] = steady_speeds(&plant, &ActuatorLimits::default(), 0.1);
        assert!(
            (lo - 1.36).abs() < 0.01 && (hi - 2.83).abs() < 0.01,
            "{lo} {hi}"
        );
        // A stronger propeller range flies faster at both ends.
        let strong = ActuatorLimits {
            thrust: [6.0, 20.0],
            ..ActuatorLimits::default()
        };
        let [lo2, hi2] = steady_speeds(&plant, &strong, 0.1);
        assert!(lo2 > lo + 0.3 && hi2 > hi + 0.3, "{lo2} {hi2}");
    }

    #[test]
    fn mass_matrix_inverse_times_matrix_is_identity_with_offset_cg() {
        let c = Preset::Paper.coefficients(0.05, -0.02);
        let p = Plant::new(c);
        let (m, xg, yg) = (c.m, c.x_g, c.y_g);
        let a = [
            [m - c.x_udot, 0.0, -m * yg],
            [0.0, m - c.y_vdot, m * xg - c.y_rdot],
            [-m * yg, m * xg - c.n_vdot, c.iz - c.n_rdot],
        ];
        for i in 0..3 {
            for j in 0..3 {
                let e: f32 = (0..3).map(|k| p.m_inv[3 * i + k] * a[k][j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((e - want).abs() < 1e-5, "({i},{j}) = {e}");
            }
        }
    }

    #[test]
    fn action_map_hits_the_paper_bounds() {
        let l = ActuatorLimits::default();
        assert_eq!(l.action_to_inputs(-1.0, -1.0), (3.0, -20f32.to_radians()));
        assert_eq!(l.action_to_inputs(1.0, 1.0), (13.0, 20f32.to_radians()));
        assert_eq!(l.action_to_inputs(0.0, 0.0), (8.0, 0.0));
        assert_eq!(l.action_to_inputs(5.0, -7.0), (13.0, -20f32.to_radians()));
    }

    /// The rate loop run at every 0.1 s integration step holds a commanded turn within 0.75°/s (and
    /// never past 1°/s beyond it) from the thrust floor to full thrust, where the open rudder
    /// would spiral at about 18°/s whatever its deflection.
    #[test]
    fn the_rate_loop_holds_a_commanded_turn_at_every_thrust() {
        let plant = Plant::new(Preset::Paper.coefficients(0.0, 0.0));
        let l = ActuatorLimits::default();
        for x_prop in [3.0f32, 8.0, 13.0] {
            for cmd_deg in [-3.0f32, 1.0, 3.0, 6.0] {
                let cmd = cmd_deg.to_radians();
                let mut s = [0.0, 0.0, 0.0, 2.0, 0.0, 0.0];
                let mut peak = 0.0f32;
                for k in 0..1200 {
                    let d = rate_loop_rudder(cmd, s[5], l.rudder_max);
                    s = rk4_step(&plant, &s, x_prop, d, 0.0, 0.0, 0.1);
                    if k > 100 {
                        peak = peak.max(s[5].to_degrees() * cmd_deg.signum());
                    }
                }
                let r = s[5].to_degrees();
                assert!(
                    (r - cmd_deg).abs() <= 0.75,
                    "{x_prop} N, {cmd_deg} °/s: settles at {r} °/s"
                );
                assert!(
                    peak <= cmd_deg.abs() + 1.0,
                    "{x_prop} N, {cmd_deg} °/s: peak {peak}"
                );
            }
        }
        // Without the loop a small fixed rudder spirals.
        let mut s = [0.0, 0.0, 0.0, 2.0, 0.0, 0.0];
        for _ in 0..600 {
            s = rk4_step(&plant, &s, 8.0, 1f32.to_radians(), 0.0, 0.0, 0.1);
        }
        assert!(
            s[5].abs().to_degrees() > 10.0,
            "open loop: {} °/s",
            s[5].to_degrees()
        );
    }
}

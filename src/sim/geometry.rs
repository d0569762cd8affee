//! Planar geometry of the formation task: angle wrapping, the leader–follower distance and
//! formation angle (eqs 9, 17, 18), the circumcircle of approach 2 (eq. 13), and sonar slots (eq. 8).
//!
//! Angles: every angle difference that enters an observation or a reward is wrapped to `[-π, π)`
//! by [`wrap_pi`]. Bearings are measured from the vehicle's heading, positive to the left
//! (counter-clockwise, the frame of `vehicle.rs`), so the paper's left follower at 150° has a
//! desired angle of +150° and the right follower −150°.
//! Every function has a WGSL twin of the same name.

use std::f32::consts::{PI, TAU};

/// Wraps an angle to `[-π, π)`. Twin: `wrap_pi`.
#[inline]
pub fn wrap_pi(a: f32) -> f32 {
    a - TAU * ((a + PI) / TAU).floor()
}

/// Bearing of point `(px, py)` seen from a vehicle at `(x, y)` with heading `psi`, relative to the
/// heading, in `[-π, π)`, positive to the left. Twin: `relative_bearing`.
#[inline]
pub fn relative_bearing(x: f32, y: f32, psi: f32, px: f32, py: f32) -> f32 {
    wrap_pi((py - y).atan2(px - x) - psi)
}

/// Distance `d_FL` and formation angle `λ_FL` of a follower at `(fx, fy)` relative to its leader at
/// `(lx, ly)` heading `lpsi`: the angle between the leader's direction of motion and the line from
/// leader to follower. Twin: `formation_geometry`.
#[inline]
pub fn formation_geometry(lx: f32, ly: f32, lpsi: f32, fx: f32, fy: f32) -> (f32, f32) {
    let dx = fx - lx;
    let dy = fy - ly;
    (
        (dx * dx + dy * dy).sqrt(),
        relative_bearing(lx, ly, lpsi, fx, fy),
    )
}

/// A circle: centre and radius, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Circle {
    /// Centre x, m.
    pub x: f32,
    /// Centre y, m.
    pub y: f32,
    /// Radius, m.
    pub r: f32,
}

/// Below this |sin| of the triangle's angle at `a` (relative to the side lengths) the triangle is
/// treated as collinear: the circumradius would exceed ~10⁶ times the longest side and f32
/// cancellation makes the centre meaningless.
pub const COLLINEAR_SIN: f32 = 1e-6;

/// Circumcircle of the triangle `a, b, c` (eq. 13). A degenerate (collinear or coincident)
/// triangle has no finite circumcircle; it gets the smallest circle containing the three points,
/// i.e. the circle on its longest side as diameter, so the reward never sees NaN or ∞.
/// Twin: `circumcircle`.
pub fn circumcircle(a: (f32, f32), b: (f32, f32), c: (f32, f32)) -> Circle {
    // Work relative to `a` to keep f32 cancellation small at arena coordinates of ~500 m.
    let (bx, by) = (b.0 - a.0, b.1 - a.1);
    let (cx, cy) = (c.0 - a.0, c.1 - a.1);
    let b2 = bx * bx + by * by;
    let c2 = cx * cx + cy * cy;
    let d = 2.0 * (bx * cy - by * cx);
    if d.abs() <= 2.0 * COLLINEAR_SIN * (b2 * c2).sqrt() || b2 == 0.0 || c2 == 0.0 {
        return longest_side_circle(a, b, c);
    }
    let ux = (cy * b2 - by * c2) / d;
    let uy = (bx * c2 - cx * b2) / d;
    Circle {
        x: a.0 + ux,
        y: a.1 + uy,
        r: (ux * ux + uy * uy).sqrt(),
    }
}

/// The circle on the longest side of a triangle as diameter. Twin: `longest_side_circle`.
fn longest_side_circle(a: (f32, f32), b: (f32, f32), c: (f32, f32)) -> Circle {
    let d2 = |p: (f32, f32), q: (f32, f32)| (p.0 - q.0) * (p.0 - q.0) + (p.1 - q.1) * (p.1 - q.1);
    let (ab, bc, ca) = (d2(a, b), d2(b, c), d2(c, a));
    let (p, q, l2) = if ab >= bc && ab >= ca {
        (a, b, ab)
    } else if bc >= ca {
        (b, c, bc)
    } else {
        (c, a, ca)
    };
    Circle {
        x: 0.5 * (p.0 + q.0),
        y: 0.5 * (p.1 + q.1),
        r: 0.5 * l2.sqrt(),
    }
}

/// One sonar return: scaled distance `(d − r_det)/r_det ∈ [-1, 0]` (eq. 8) and bearing, rad.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SonarSlot {
    /// `(d_surface − r_det) / r_det`; 0 when the slot is empty.
    pub scaled: f32,
    /// Bearing of the obstacle centre from the heading, rad; 0 when empty.
    pub bearing: f32,
    /// Whether an obstacle fills the slot.
    pub filled: bool,
}

impl SonarSlot {
    /// An empty slot (nothing in range).
    pub const EMPTY: SonarSlot = SonarSlot {
        scaled: 0.0,
        bearing: 0.0,
        filled: false,
    };
}

/// Fills `slots` with the obstacles whose surface lies within `r_det` of the vehicle, nearest first
/// (ties keep obstacle order); obstacles are `[x, y, radius]`, radius 0 = absent. Twin: `sense`.
pub fn sense(
    x: f32,
    y: f32,
    psi: f32,
    obstacles: &[[f32; 3]],
    r_det: f32,
    slots: &mut [SonarSlot],
) {
    slots.fill(SonarSlot::EMPTY);
    let mut dist = [f32::INFINITY; MAX_SLOTS];
    let k = slots.len();
    for o in obstacles {
        if o[2] <= 0.0 {
            continue;
        }
        let dx = o[0] - x;
        let dy = o[1] - y;
        let surface = ((dx * dx + dy * dy).sqrt() - o[2]).max(0.0);
        if surface > r_det {
            continue;
        }
        // Insertion into the sorted slot list.
        let mut j = k;
        while j > 0 && surface < dist[j - 1] {
            j -= 1;
        }
        if j >= k {
            continue;
        }
        let mut i = k - 1;
        while i > j {
            dist[i] = dist[i - 1];
            slots[i] = slots[i - 1];
            i -= 1;
        }
        dist[j] = surface;
        slots[j] = SonarSlot {
            scaled: (surface - r_det) / r_det,
            bearing: relative_bearing(x, y, psi, o[0], o[1]),
            filled: true,
        };
    }
}

pub use crate::config::MAX_SLOTS;

#[cfg(test)]
mod tests {
    //! Hand-computed geometry: wrapping at the seams, the paper's formation slots, the equilateral
    //! triangle of the 25 m / 150° formation, and the degenerate triangles.
    use super::*;

    const EPS: f32 = 1e-4; // f32 trig and sqrt at unit scale

    #[test]
    fn wrap_pi_maps_into_half_open_interval() {
        assert!((wrap_pi(3.0 * PI / 2.0) + PI / 2.0).abs() < EPS);
        assert!((wrap_pi(-3.0 * PI / 2.0) - PI / 2.0).abs() < EPS);
        assert_eq!(wrap_pi(0.25), 0.25);
        assert!((wrap_pi(PI) + PI).abs() < EPS, "π maps to −π");
        assert!((wrap_pi(7.0 * TAU + 0.5) - 0.5).abs() < 1e-3);
        for i in -100..100 {
            let w = wrap_pi(i as f32 * 0.37);
            assert!((-PI..PI).contains(&w), "{w}");
        }
    }

    #[test]
    fn paper_start_poses_put_f1_left_and_f2_right_at_135_degrees() {
        // §5.2: leader (250,250), F1 (220,220), F2 (280,220), all heading +y (ψ = 90°).
        let (d1, a1) = formation_geometry(250.0, 250.0, PI / 2.0, 220.0, 220.0);
        let (d2, a2) = formation_geometry(250.0, 250.0, PI / 2.0, 280.0, 220.0);
        assert!((d1 - 30.0 * 2f32.sqrt()).abs() < EPS && (d2 - d1).abs() < EPS);
        assert!(
            (a1.to_degrees() - 135.0).abs() < 1e-3,
            "F1 behind-left: {}",
            a1.to_degrees()
        );
        assert!(
            (a2.to_degrees() + 135.0).abs() < 1e-3,
            "F2 behind-right: {}",
            a2.to_degrees()
        );
    }

    #[test]
    fn formation_angle_turns_with_the_leader_heading() {
        // Leader heading +x (ψ = 0): a follower at −y is on its right at −90°. Heading +y, the
        // same follower is straight behind, and ±180° wraps to −180°.
        let (d, a) = formation_geometry(0.0, 0.0, 0.0, 0.0, -10.0);
        assert!((d - 10.0).abs() < EPS);
        assert!((a + PI / 2.0).abs() < EPS, "{a}");
        let (_, a) = formation_geometry(0.0, 0.0, PI / 2.0, 0.0, -10.0);
        assert!((a + PI).abs() < EPS, "{a}");
    }

    #[test]
    fn circumcircle_of_the_desired_formation_is_equilateral() {
        // 25 m at ±150°: the triangle is equilateral with side 25, so R = 25/√3.
        let l = (100.0f32, 100.0f32);
        let ang = 150f32.to_radians();
        let f1 = (l.0 + 25.0 * (-ang).cos(), l.1 + 25.0 * (-ang).sin());
        let f2 = (l.0 + 25.0 * ang.cos(), l.1 + 25.0 * ang.sin());
        let c = circumcircle(l, f1, f2);
        assert!((c.r - 25.0 / 3f32.sqrt()).abs() < 1e-3, "{c:?}");
        for p in [l, f1, f2] {
            let d = ((p.0 - c.x).powi(2) + (p.1 - c.y).powi(2)).sqrt();
            assert!((d - c.r).abs() < 1e-3);
        }
    }

    #[test]
    fn circumcircle_of_right_triangle_is_centred_on_hypotenuse() {
        let c = circumcircle((0.0, 0.0), (6.0, 0.0), (0.0, 8.0));
        assert!((c.x - 3.0).abs() < EPS && (c.y - 4.0).abs() < EPS && (c.r - 5.0).abs() < EPS);
    }

    #[test]
    fn collinear_and_coincident_triangles_give_finite_enclosing_circles() {
        let c = circumcircle((0.0, 0.0), (10.0, 0.0), (4.0, 0.0));
        assert_eq!(
            c,
            Circle {
                x: 5.0,
                y: 0.0,
                r: 5.0
            }
        );
        let c = circumcircle((250.0, 250.0), (250.0, 250.0), (260.0, 250.0));
        assert!(c.r.is_finite() && (c.r - 5.0).abs() < EPS && (c.x - 255.0).abs() < EPS);
        let c = circumcircle((3.0, 3.0), (3.0, 3.0), (3.0, 3.0));
        assert_eq!(
            c,
            Circle {
                x: 3.0,
                y: 3.0,
                r: 0.0
            }
        );
        // Nearly collinear at arena scale stays finite too.
        let c = circumcircle((250.0, 250.0), (275.0, 250.0 + 1e-5), (300.0, 250.0));
        assert!(c.r.is_finite() && c.x.is_finite() && c.y.is_finite());
    }

    #[test]
    fn sonar_fills_nearest_first_and_scales_surface_distance() {
        let obstacles = [
            [50.0, 0.0, 14.0],
            [0.0, 30.0, 14.0],
            [200.0, 0.0, 14.0],
            [0.0, -20.0, 0.0],
        ];
        let mut slots = [SonarSlot::EMPTY; 3];
        sense(0.0, 0.0, 0.0, &obstacles, 40.0, &mut slots);
        // Heading +x: surfaces 36 m ahead, 16 m to the left (+y), 186 m (out of range), absent.
        assert!(slots[0].filled && slots[1].filled && !slots[2].filled);
        assert!((slots[0].scaled - (16.0 - 40.0) / 40.0).abs() < EPS);
        assert!((slots[0].bearing - PI / 2.0).abs() < EPS);
        assert!((slots[1].scaled - (36.0 - 40.0) / 40.0).abs() < EPS);
        assert!(slots[1].bearing.abs() < EPS);
        assert_eq!(slots[2], SonarSlot::EMPTY);
    }

    #[test]
    fn sonar_keeps_only_the_k_nearest() {
        let obstacles = [[30.0, 0.0, 1.0], [10.0, 0.0, 1.0], [20.0, 0.0, 1.0]];
        let mut slots = [SonarSlot::EMPTY; 2];
        sense(0.0, 0.0, 0.0, &obstacles, 40.0, &mut slots);
        assert!((slots[0].scaled - (9.0 - 40.0) / 40.0).abs() < EPS);
        assert!((slots[1].scaled - (19.0 - 40.0) / 40.0).abs() < EPS);
    }
}

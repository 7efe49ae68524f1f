//! Frames, units and the meteorological wind, with one owner: the DCM `C_I^B` of the paper's
//! Eq. 7 (3-2-1 Euler angles, NED to body FRD), knots, the direction the wind comes *from*
//! (Eq. 3 and the contract), and the wrapping of angles and direction differences.
//!
//! Every heliwind crate uses these — except the simulator, which keeps its own copies on
//! purpose: it is the independent truth the estimator is scored against.

use std::f64::consts::{PI, TAU};

/// Metres per second in one knot (1 kt = 1852/3600 m/s).
pub const MPS_PER_KT: f64 = 1852.0 / 3600.0;

/// Knots per m/s.
pub const KT_PER_MPS: f64 = 3600.0 / 1852.0;

/// m/s to knots.
pub fn kt(mps: f64) -> f64 {
    mps * KT_PER_MPS
}

/// The sines and cosines of the Euler angles `[Φ Θ Ψ]`, computed once for everything that
/// needs them (the DCM, gravity in body axes, the Euler-angle rates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EulerTrig {
    /// `[sin Φ, sin Θ, sin Ψ]`.
    pub sin: [f64; 3],
    /// `[cos Φ, cos Θ, cos Ψ]`.
    pub cos: [f64; 3],
}

impl EulerTrig {
    /// The sines and cosines of `euler_rad` = `[Φ Θ Ψ]`.
    pub fn of(euler_rad: [f64; 3]) -> Self {
        let [(sf, cf), (st, ct), (sp, cp)] = euler_rad.map(f64::sin_cos);
        EulerTrig {
            sin: [sf, st, sp],
            cos: [cf, ct, cp],
        }
    }

    /// The DCM `C_I^B(Φ, Θ, Ψ)` of Eq. 7, rows = body axes: `v_body = C · v_ned`.
    pub fn dcm_ned_to_body(&self) -> [[f64; 3]; 3] {
        let [sf, st, sp] = self.sin;
        let [cf, ct, cp] = self.cos;
        [
            [cp * ct, sp * ct, -st],
            [cp * st * sf - sp * cf, sp * st * sf + cp * cf, ct * sf],
            [cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf],
        ]
    }
}

/// The DCM `C_I^B(Φ, Θ, Ψ)` of Eq. 7, rows = body axes: `v_body = C · v_ned`.
pub fn dcm_ned_to_body(euler_rad: [f64; 3]) -> [[f64; 3]; 3] {
    EulerTrig::of(euler_rad).dcm_ned_to_body()
}

/// `C · v`.
pub fn rotate(c: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [
        c[0][0] * v[0] + c[0][1] * v[1] + c[0][2] * v[2],
        c[1][0] * v[0] + c[1][1] * v[1] + c[1][2] * v[2],
        c[2][0] * v[0] + c[2][1] * v[1] + c[2][2] * v[2],
    ]
}

/// `Cᵀ · v`: a body vector back to NED, with `c` from [`dcm_ned_to_body`].
pub fn rotate_back(c: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [
        c[0][0] * v[0] + c[1][0] * v[1] + c[2][0] * v[2],
        c[0][1] * v[0] + c[1][1] * v[1] + c[2][1] * v[2],
        c[0][2] * v[0] + c[1][2] * v[1] + c[2][2] * v[2],
    ]
}

/// Horizontal wind speed `|W0|`, m/s.
pub fn speed_mps(north_mps: f64, east_mps: f64) -> f64 {
    north_mps.hypot(east_mps)
}

/// Meteorological direction the wind comes *from*, `atan2(−W_E, −W_N)` in degrees, [0, 360);
/// `W` is the velocity of the air (where it moves to). 0 for a zero vector.
pub fn direction_from_deg(north_mps: f64, east_mps: f64) -> f64 {
    if north_mps == 0.0 && east_mps == 0.0 {
        return 0.0;
    }
    wrap_360((-east_mps).atan2(-north_mps).to_degrees())
}

/// An angle wrapped to (−π, π], rad; one already there is returned unchanged.
pub fn wrap_pi(angle: f64) -> f64 {
    if angle > -PI && angle <= PI {
        return angle;
    }
    let wrapped = (angle + PI).rem_euclid(TAU) - PI;
    if wrapped <= -PI {
        wrapped + TAU
    } else {
        wrapped
    }
}

/// An angle in degrees wrapped to [0, 360).
pub fn wrap_360(deg: f64) -> f64 {
    let w = deg.rem_euclid(360.0);
    // rem_euclid can round up to exactly 360 for tiny negative inputs.
    if w >= 360.0 { 0.0 } else { w }
}

/// A direction difference `a − b` in degrees wrapped to [−180, 180): 359° against 1° is −2°.
pub fn direction_error_deg(a_deg: f64, b_deg: f64) -> f64 {
    (a_deg - b_deg + 180.0).rem_euclid(360.0) - 180.0
}

/// Unwraps a sequence of angles (rad) so that consecutive values differ by less than π.
pub fn unwrap_rad(angles: &mut [f64]) {
    let mut offset = 0.0;
    let mut previous: Option<f64> = None;
    for a in angles.iter_mut() {
        let raw = *a;
        if let Some(p) = previous {
            let d = raw + offset - p;
            offset -= TAU * (d / TAU).round();
        }
        *a = raw + offset;
        previous = Some(*a);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wind_from_the_north_blows_south() {
        // Air moving south (W_N < 0) comes from the north.
        assert!((direction_from_deg(-5.0, 0.0) - 0.0).abs() < 1e-12);
        assert!((direction_from_deg(0.0, -5.0) - 90.0).abs() < 1e-12);
        assert!((direction_from_deg(5.0, 0.0) - 180.0).abs() < 1e-12);
        assert!((direction_from_deg(0.0, 5.0) - 270.0).abs() < 1e-12);
    }

    #[test]
    fn direction_errors_wrap_across_north() {
        assert!((direction_error_deg(1.0, 359.0) - 2.0).abs() < 1e-12);
        assert!((direction_error_deg(359.0, 1.0) + 2.0).abs() < 1e-12);
        assert!((direction_error_deg(180.0, 0.0).abs() - 180.0).abs() < 1e-12);
        assert!((direction_error_deg(10.0, 350.0) - 20.0).abs() < 1e-12);
    }

    #[test]
    fn yaw_rotates_north_into_body_x() {
        // Heading east: a north wind vector has body components x = 0, y = −1.
        let c = dcm_ned_to_body([0.0, 0.0, PI / 2.0]);
        let b = rotate(&c, [1.0, 0.0, 0.0]);
        assert!(b[0].abs() < 1e-12 && (b[1] + 1.0).abs() < 1e-12 && b[2].abs() < 1e-12);
    }

    #[test]
    fn rotating_back_undoes_the_rotation() {
        let c = dcm_ned_to_body([0.2, -0.4, 2.5]);
        let v = [1.0, -2.0, 0.5];
        let back = rotate_back(&c, rotate(&c, v));
        assert!(
            back.iter().zip(v).all(|(a, b)| (a - b).abs() < 1e-12),
            "{back:?}"
        );
    }

    #[test]
    fn pitch_up_puts_down_into_body_forward_negative() {
        // Nose up by Θ: the NED down vector has a body x component −sin Θ.
        let c = dcm_ned_to_body([0.0, 0.3, 0.0]);
        let b = rotate(&c, [0.0, 0.0, 1.0]);
        assert!((b[0] + 0.3f64.sin()).abs() < 1e-12);
    }

    #[test]
    fn angles_wrap_into_minus_pi_to_pi() {
        assert_eq!(wrap_pi(0.1), 0.1);
        assert_eq!(wrap_pi(PI), PI);
        assert_eq!(wrap_pi(-PI), PI);
        assert!((wrap_pi(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_pi(-7.0) - (-7.0 + TAU)).abs() < 1e-12);
        assert!(wrap_pi(f64::NAN).is_nan());
    }

    #[test]
    fn unwrapping_removes_jumps_across_pi() {
        let mut a = [3.1, -3.1, -3.0, 3.1];
        unwrap_rad(&mut a);
        for w in a.windows(2) {
            assert!((w[1] - w[0]).abs() < 0.3, "{a:?}");
        }
    }
}

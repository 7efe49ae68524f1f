//! Frames, units and the meteorological wind: the DCM `C_I^B` of the paper's Eq. 7 (3-2-1 Euler
//! angles, NED to body FRD), knots, the direction the wind comes *from* (Eq. 3 and the contract)
//! and the wrapping of direction differences.

/// Metres per second in one knot (1 kt = 1852/3600 m/s).
pub const MPS_PER_KT: f64 = 1852.0 / 3600.0;

/// m/s to knots.
pub fn kt(mps: f64) -> f64 {
    mps / MPS_PER_KT
}

/// The DCM `C_I^B(Φ, Θ, Ψ)` of Eq. 7, rows = body axes: `v_body = C · v_ned`.
pub fn dcm_ned_to_body(euler_rad: [f64; 3]) -> [[f64; 3]; 3] {
    let [phi, theta, psi] = euler_rad;
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = psi.sin_cos();
    [
        [ct * cp, ct * sp, -st],
        [sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct],
        [cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct],
    ]
}

/// `C · v`.
pub fn rotate(c: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [
        c[0][0] * v[0] + c[0][1] * v[1] + c[0][2] * v[2],
        c[1][0] * v[0] + c[1][1] * v[1] + c[1][2] * v[2],
        c[2][0] * v[0] + c[2][1] * v[1] + c[2][2] * v[2],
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
            offset -= std::f64::consts::TAU * (d / std::f64::consts::TAU).round();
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
        let c = dcm_ned_to_body([0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        let b = rotate(&c, [1.0, 0.0, 0.0]);
        assert!(b[0].abs() < 1e-12 && (b[1] + 1.0).abs() < 1e-12 && b[2].abs() < 1e-12);
    }

    #[test]
    fn pitch_up_puts_down_into_body_forward_negative() {
        // Nose up by Θ: the NED down vector has a body x component −sin Θ.
        let c = dcm_ned_to_body([0.0, 0.3, 0.0]);
        let b = rotate(&c, [0.0, 0.0, 1.0]);
        assert!((b[0] + 0.3f64.sin()).abs() < 1e-12);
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

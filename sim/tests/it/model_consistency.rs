//! With every mismatch off the truth vehicle *is* the vehicle file: its Jacobian at the trim is
//! A and B (gravity and kinematics from the nonlinear equations), and in a whole simulated flight
//! the accelerometer reads exactly the file's linear force model at the truth state. With the
//! mismatches on it is not.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use crate::common::run;
use heliwind_shared::vehicle::{CONTROLS, STATES, Vehicle};
use heliwind_sim::truth::{self, ACT, GRAVITY_MPS2, N, TruthModel};
use heliwind_sim::{Mismatch, Sample, Scenario};

/// Numerical Jacobian of the 13-state derivative with respect to the 13 states and 4 controls,
/// in still air, at `x0`/`u0`.
fn jacobian(
    model: &TruthModel,
    x0: &[f64; STATES],
    u0: &[f64; CONTROLS],
) -> ([[f64; STATES]; STATES], [[f64; CONTROLS]; STATES]) {
    let state = |x13: &[f64; STATES], u: &[f64; CONTROLS]| {
        let mut x = [0.0; N];
        x[..STATES].copy_from_slice(x13);
        x[ACT..ACT + CONTROLS].copy_from_slice(u);
        let d = model.derivative(&x, u, &[0.0; 3], &[0.0; 3]);
        let mut out = [0.0; STATES];
        out.copy_from_slice(&d.dx[..STATES]);
        out
    };
    let mut a = [[0.0; STATES]; STATES];
    let mut b = [[0.0; CONTROLS]; STATES];
    let h = 1e-6;
    for j in 0..STATES {
        let (mut xp, mut xm) = (*x0, *x0);
        xp[j] += h;
        xm[j] -= h;
        let (fp, fm) = (state(&xp, u0), state(&xm, u0));
        for i in 0..STATES {
            a[i][j] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    for j in 0..CONTROLS {
        let (mut up, mut um) = (*u0, *u0);
        up[j] += h;
        um[j] -= h;
        let (fp, fm) = (state(x0, &up), state(x0, &um));
        for i in 0..STATES {
            b[i][j] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    (a, b)
}

fn close(j: f64, a: f64) -> bool {
    (j - a).abs() <= 1e-6 * a.abs().max(1.0)
}

/// Gravity entries handled by Eq. 9 rather than the file's A.
fn is_gravity(i: usize, j: usize) -> bool {
    matches!((i, j), (0, 7) | (1, 6) | (1, 7) | (2, 6) | (2, 7))
}

#[test]
fn the_model_consistent_truth_linearises_to_the_vehicle_file() {
    let v = Vehicle::default_r50().unwrap();
    let m = TruthModel::new(&v, &Mismatch::NONE, 0).unwrap();
    let (ja, jb) = jacobian(&m, &v.trim.state, &v.trim.controls);
    let g = GRAVITY_MPS2;
    for i in 0..STATES {
        for j in 0..STATES {
            let want = if (6..9).contains(&i) {
                // Eq. 12 at zero attitude: Φ̇ = P, Θ̇ = Q, Ψ̇ = R.
                if j == i - 3 { 1.0 } else { 0.0 }
            } else if is_gravity(i, j) {
                // Eq. 9 at zero attitude.
                match (i, j) {
                    (0, 7) => -g,
                    (1, 6) => g,
                    _ => 0.0,
                }
            } else if (6..9).contains(&j) {
                0.0
            } else {
                v.a[i][j]
            };
            assert!(
                close(ja[i][j], want),
                "A[{i}][{j}]: Jacobian {} vs {want}",
                ja[i][j]
            );
        }
        for j in 0..CONTROLS {
            assert!(
                close(jb[i][j], v.b[i][j]),
                "B[{i}][{j}]: {} vs {}",
                jb[i][j],
                v.b[i][j]
            );
        }
    }
}

#[test]
fn at_a_tilted_trim_gravity_linearises_analytically() {
    let mut v = Vehicle::default_r50().unwrap();
    let (phi, theta) = (0.1f64, -0.05f64);
    v.trim.state[6] = phi;
    v.trim.state[7] = theta;
    let m = TruthModel::new(&v, &Mismatch::NONE, 0).unwrap();
    // The trim is an equilibrium: F̄a0 = −F̄g(Φ0, Θ0).
    let mut x = [0.0; N];
    x[..STATES].copy_from_slice(&v.trim.state);
    let d = m.derivative(&x, &v.trim.controls, &[0.0; 3], &[0.0; 3]);
    assert!(
        d.dx[..6].iter().all(|v| v.abs() < 1e-12),
        "{:?}",
        &d.dx[..6]
    );
    let (ja, _) = jacobian(&m, &v.trim.state, &v.trim.controls);
    let g = GRAVITY_MPS2;
    let (sf, cf, st, ct) = (phi.sin(), phi.cos(), theta.sin(), theta.cos());
    let analytic = [
        ((0, 6), 0.0),
        ((0, 7), -g * ct),
        ((1, 6), g * cf * ct),
        ((1, 7), -g * sf * st),
        ((2, 6), -g * sf * ct),
        ((2, 7), -g * cf * st),
    ];
    for ((i, j), want) in analytic {
        assert!(close(ja[i][j], want), "∂{i}/∂{j}: {} vs {want}", ja[i][j]);
    }
    for i in 0..6 {
        for j in (0..6).chain(9..STATES) {
            assert!(
                close(ja[i][j], v.a[i][j]),
                "A[{i}][{j}] {} vs {}",
                ja[i][j],
                v.a[i][j]
            );
        }
    }
}

#[test]
fn with_a_moving_trim_the_inertial_terms_are_not_counted_twice() {
    // A trim with forward speed and yaw rate: the file's A already holds the linearised
    // −ω×V and gyroscopic terms (K); the truth removes them from the aerodynamics and adds them
    // back through the nonlinear equations, so its Jacobian is A again.
    let mut v = Vehicle::default_r50().unwrap();
    v.inertia.ixz = 0.4;
    v.trim.state[0] = 8.0;
    v.trim.state[2] = 0.3;
    v.trim.state[3] = 0.02;
    v.trim.state[5] = 0.1;
    let m = TruthModel::new(&v, &Mismatch::NONE, 0).unwrap();
    let (ja, jb) = jacobian(&m, &v.trim.state, &v.trim.controls);
    for i in 0..6 {
        for j in (0..6).chain(9..STATES) {
            assert!(
                close(ja[i][j], v.a[i][j]),
                "A[{i}][{j}] {} vs {}",
                ja[i][j],
                v.a[i][j]
            );
        }
        for j in 0..CONTROLS {
            assert!(close(jb[i][j], v.b[i][j]));
        }
    }
}

#[test]
fn the_mismatched_truth_differs_from_the_file_by_up_to_15_percent_per_derivative() {
    let v = Vehicle::default_r50().unwrap();
    let s = Scenario::by_name("paper-closed").unwrap();
    let mut mismatch = s.truth;
    mismatch.mass_ratio = None;
    let m = TruthModel::new(&v, &mismatch, 7).unwrap();
    let (ja, jb) = jacobian(&m, &v.trim.state, &v.trim.controls);
    let mut ratios = Vec::new();
    for i in (0..6).chain(9..STATES) {
        for j in (0..6).chain(9..STATES) {
            let kinematic = i >= 9 && j < 6;
            if v.a[i][j] != 0.0 && !kinematic {
                ratios.push(ja[i][j] / v.a[i][j]);
            }
        }
        for j in 0..CONTROLS {
            if v.b[i][j] != 0.0 {
                ratios.push(jb[i][j] / v.b[i][j]);
            }
        }
    }
    assert!(ratios.len() > 30);
    assert!(
        ratios
            .iter()
            .all(|r| (0.85 - 1e-6..=1.15 + 1e-6).contains(r)),
        "{ratios:?}"
    );
    assert!(ratios.iter().filter(|r| (**r - 1.0).abs() > 0.05).count() > ratios.len() / 3);
    // Another seed, other factors.
    let other = TruthModel::new(&v, &mismatch, 8).unwrap();
    let (jo, _) = jacobian(&other, &v.trim.state, &v.trim.controls);
    assert!((jo[3][10] - ja[3][10]).abs() > 1e-3);
}

#[test]
fn the_airframe_seed_fixes_the_derivative_errors_and_the_velocity_gain_scales_them() {
    let v = Vehicle::default_r50().unwrap();
    let spread = Mismatch {
        derivative_spread: 0.2,
        ..Mismatch::NONE
    };
    let rms = |m: &Mismatch, seed| TruthModel::new(&v, m, seed).unwrap().derivative_error_rms();
    assert_ne!(
        rms(&spread, 1),
        rms(&spread, 2),
        "the flight's seed picks the helicopter"
    );
    let airframe = Mismatch {
        airframe_seed: Some(7),
        ..spread
    };
    assert_eq!(rms(&airframe, 1), rms(&airframe, 2));
    assert_eq!(rms(&airframe, 1), rms(&spread, 7));
    // A velocity gain: the lateral wind's steady trim needs 1.2× the attitude change.
    let tilt = |m: &Mismatch| {
        let truth = TruthModel::new(&v, m, 0).unwrap();
        let (calm, _) = truth.hover_trim(0.0, &[0.0; 3]).unwrap();
        let (windy, _) = truth.hover_trim(0.0, &[0.0, 3.0, 0.0]).unwrap();
        windy[6] - calm[6]
    };
    let plain = tilt(&Mismatch::NONE);
    let gained = tilt(&Mismatch {
        velocity_gain: [1.0, 1.2, 1.0],
        ..Mismatch::NONE
    });
    assert!(plain.abs() > 1e-3, "{plain}");
    assert!((gained / plain - 1.2).abs() < 0.02, "{gained} vs {plain}");
}

#[test]
fn a_heavier_helicopter_hovers_at_exactly_the_collective_the_physical_mass_form_predicts() {
    let v = Vehicle::default_r50().unwrap();
    let mismatch = Mismatch {
        mass_ratio: Some(1.2),
        ..Mismatch::NONE
    };
    let m = TruthModel::new(&v, &mismatch, 0).unwrap();
    let (x, u) = m.hover_trim(0.0, &[0.0; 3]).unwrap();
    // (m·(−g) + m·Zcol·δcol)/m_c = −g  ⇒  δcol = (m_c/m − 1)·g/(−Zcol); the pedal cancels Ncol·δcol.
    let zcol = v.b[2][3];
    let dcol = 0.2 * GRAVITY_MPS2 / -zcol;
    assert!((u[3] - dcol).abs() < 1e-9, "{} vs {dcol}", u[3]);
    let dped = -v.b[5][3] * dcol / v.b[5][0];
    assert!((u[0] - dped).abs() < 1e-9, "{} vs {dped}", u[0]);
    assert!(x[6].abs() < 1e-9 && x[7].abs() < 1e-9);
}

#[test]
fn in_a_model_consistent_flight_the_accelerometer_reads_the_files_force_model() {
    // Perfect sensors, every mismatch off: at each truth instant the IMU specific force must be
    // F̄a = −F̄g0 + A[u v w rows]·[V_rel; ω; β] + B·u of the file (R-50: zero trim, IMU at the
    // CG), with V_rel from the truth wind and u the command that acted just before the instant.
    let s = Scenario::by_name("model-consistent")
        .unwrap()
        .ideal_sensors();
    let v = Vehicle::default_r50().unwrap();
    let (samples, _) = run(&s, 2, 20.0);
    let mut imu = std::collections::BTreeMap::new();
    let mut controls = std::collections::BTreeMap::new();
    let mut wind = std::collections::BTreeMap::new();
    let mut states = Vec::new();
    for sample in &samples {
        match sample {
            Sample::Imu(m) => {
                imu.insert(m.t_ns, m.accel_mps2);
            }
            Sample::Controls(m) => {
                controls.insert(m.t_ns, m.controls);
            }
            Sample::TruthWind(m) => {
                wind.insert(m.t_ns, m.wind_ned_mps);
            }
            Sample::TruthState(m) => states.push(*m),
            _ => {}
        }
    }
    let mut checked = 0;
    let mut largest_term = 0.0f64;
    for st in states.iter().skip(1) {
        let x = st.state;
        let c = truth::dcm(x[6], x[7], x[8]);
        let w_b = truth::rotate(&c, &wind[&st.t_ns]);
        let u = controls.range(..st.t_ns).next_back().unwrap().1;
        let mut xs = [0.0; STATES];
        for k in 0..3 {
            xs[k] = x[k] - w_b[k];
        }
        xs[3..].copy_from_slice(&x[3..]);
        for axis in 0..3 {
            let mut f = if axis == 2 { -GRAVITY_MPS2 } else { 0.0 };
            for j in (0..6).chain(9..STATES) {
                f += v.a[axis][j] * xs[j];
            }
            for j in 0..CONTROLS {
                f += v.b[axis][j] * u[j];
            }
            let measured = imu[&st.t_ns][axis];
            largest_term =
                largest_term.max((f - if axis == 2 { -GRAVITY_MPS2 } else { 0.0 }).abs());
            assert!(
                (measured - f).abs() < 1e-9,
                "t {} axis {axis}: IMU {measured} vs model {f}",
                st.t_ns
            );
        }
        checked += 1;
    }
    assert!(checked > 900);
    // The flight is not trivially still: the perturbation force is well above rounding.
    assert!(largest_term > 0.05, "{largest_term}");
}

#[test]
fn the_truth_controls_are_the_commands_delayed_by_the_vehicle_files_delays() {
    let mut v = Vehicle::default_r50().unwrap();
    v.delay_s = [0.02, 0.05, 0.05, 0.03];
    let s = Scenario::by_name("paper-closed")
        .unwrap()
        .model_consistent();
    let mut commands = std::collections::BTreeMap::new();
    let mut acting = Vec::new();
    let summary = heliwind_sim::simulate(&s, &v, 1, 30.0, &mut |sample| match sample {
        Sample::Controls(m) => {
            commands.insert(m.t_ns, m.controls);
        }
        Sample::TruthState(m) => acting.push((m.t_ns, m.controls)),
        _ => {}
    })
    .unwrap();
    assert!(
        summary.position_error_max_m < 1.0,
        "{}",
        summary.position_error_max_m
    );
    let mut checked = 0;
    for (t, u) in acting.iter().filter(|(t, _)| *t > 100_000_000) {
        for ch in 0..CONTROLS {
            let delay_ns = (v.delay_s[ch] * 1e9).round() as u64;
            let (_, c) = commands.range(..=t - delay_ns).next_back().unwrap();
            assert_eq!(u[ch], c[ch], "channel {ch} at {t}");
        }
        checked += 1;
    }
    assert!(checked > 1000);
    // And the delay is visible: the acting lateral cyclic is not the latest command.
    let differs = acting
        .iter()
        .filter(|(t, u)| commands.get(t).is_some_and(|c| c[1] != u[1]))
        .count();
    assert!(differs > acting.len() / 2, "{differs} of {}", acting.len());
}

#[test]
fn the_truth_gust_model_rests_in_a_sustained_wind_and_answers_a_gust_through_m_g() {
    use heliwind_shared::vehicle::Gust;
    use truth::GUST_MODEL;
    let v = Vehicle::default_r50().unwrap();
    let gust = Gust::PAPER_TABLE_3;
    let plain = TruthModel::new(&v, &Mismatch::NONE, 0).unwrap();
    let with = Mismatch {
        gust_model: Some(gust),
        ..Mismatch::NONE
    };
    let model = TruthModel::new(&v, &with, 0).unwrap();
    // A sustained wind: the same trim with and without the gust model.
    let (psi, w0) = (0.4, [-4.0, 2.0, 0.0]);
    let (xa, ua) = plain.hover_trim(psi, &w0).unwrap();
    let (xb, ub) = model.hover_trim(psi, &w0).unwrap();
    for i in 0..STATES {
        assert!((xa[i] - xb[i]).abs() < 1e-9, "trim state {i}");
    }
    for i in 0..CONTROLS {
        assert!((ua[i] - ub[i]).abs() < 1e-9, "trim control {i}");
    }
    // At that trim, the gust states at rest; then a 1 m/s gust from the north.
    let mut x = [0.0; N];
    x[..STATES].copy_from_slice(&xb);
    x[ACT..ACT + CONTROLS].copy_from_slice(&ub);
    let c = truth::dcm(x[6], x[7], x[8]);
    let wb = truth::rotate(&c, &w0);
    x[GUST_MODEL..GUST_MODEL + 4].copy_from_slice(&truth::gust_states_at_rest(&wb));
    let dw = [-1.0, 0.0, 0.0];
    let a = plain.derivative(&x, &ub, &w0, &dw);
    let b = model.derivative(&x, &ub, &w0, &dw);
    let dwb = truth::rotate(&c, &dw);
    let tau = gust.tau_s;
    let ug_dot = -dwb[0] / tau[0];
    let vg_dot = -dwb[1] / tau[1];
    let g_dot = [
        ug_dot,
        vg_dot,
        -gust.k_qg_ug * ug_dot / tau[2],
        -gust.k_rg_vg * vg_dot / tau[3],
    ];
    for k in 0..4 {
        assert!((b.dx[GUST_MODEL + k] - g_dot[k]).abs() < 1e-12, "ẋ_g[{k}]");
    }
    // R-50 hover: m_c = m, so the specific-force and angular-acceleration rows move by −M_g ẋ_g.
    for i in 0..6 {
        let m_g: f64 = (0..4).map(|k| gust.m_g[i][k] * g_dot[k]).sum();
        assert!(
            (b.dx[i] - a.dx[i] + m_g).abs() < 1e-9,
            "row {i}: {} vs {}",
            b.dx[i] - a.dx[i],
            -m_g
        );
    }
    assert!(
        (b.dx[2] - a.dx[2]).abs() > 0.01,
        "the heave row sees the gust"
    );
}

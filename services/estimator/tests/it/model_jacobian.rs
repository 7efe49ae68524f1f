//! The force and moment reconstruction is right: the quasi-nonlinear model linearised at its
//! trim gives back the identified A and B (method.md §1, "Check that must hold"), with the
//! attitude kinematics and gravity equal to the linearised Eqs. 9 and 12.

use crate::common::{numerical_jacobian, r50};
use heliwind_estimator::model::{G_MPS2, MassForm, Model, N, NX, State, idx, kinematic_jacobian};
use heliwind_shared::vehicle::Vehicle;
use nalgebra::{Matrix3, SMatrix, Vector3};

/// (row, column) of the gravity entries of A: u̇/Θ, v̇/Φ, v̇/Θ, ẇ/Φ, ẇ/Θ.
const GRAVITY: [(usize, usize); 5] = [(0, 7), (1, 6), (1, 7), (2, 6), (2, 7)];
/// Rows of the aerodynamic and flapping equations (not the attitude kinematics).
const DYNAMIC_ROWS: [usize; 10] = [0, 1, 2, 3, 4, 5, 9, 10, 11, 12];

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-6 * b.abs().max(1.0)
}

/// A vehicle in forward flight with a turn and a product of inertia, so that the kinematic
/// part K of A66 is not zero. The derivatives are the R-50's: only the trim changes.
fn forward_flight_vehicle() -> Vehicle {
    let mut v = r50();
    v.inertia.ixz = 0.4;
    v.trim.state[0] = 10.0; // U0, m/s
    v.trim.state[2] = 0.6; // W0, m/s
    v.trim.state[5] = 0.15; // R0, rad/s
    v.trim.state[6] = 0.05; // Φ0, rad
    v.trim.state[7] = -0.04; // Θ0, rad
    v.trim.state[8] = 1.0; // Ψ0, rad
    v.trim.controls = [0.1, -0.05, 0.2, 0.3];
    v
}

/// Asserts that the Jacobian of the model equals A and B outside the attitude rows and the
/// gravity entries.
fn assert_jacobian_is_a_and_b(vehicle: &Vehicle) {
    let model = Model::new(vehicle, MassForm::Physical).unwrap();
    let x0 = model.trim_state();
    let u0 = model.trim_controls();
    let (jx, ju) = numerical_jacobian(&model, &x0, &u0, 1e-5);
    for &i in &DYNAMIC_ROWS {
        for j in 0..NX {
            if GRAVITY.contains(&(i, j)) {
                continue;
            }
            assert!(
                close(jx[(i, j)], vehicle.a[i][j]),
                "dF{i}/dx{j} = {} but A = {}",
                jx[(i, j)],
                vehicle.a[i][j]
            );
        }
        for j in 0..4 {
            assert!(
                close(ju[(i, j)], vehicle.b[i][j]),
                "dF{i}/du{j} = {} but B = {}",
                ju[(i, j)],
                vehicle.b[i][j]
            );
        }
    }
    // The wind does not move by itself (Eq. 40).
    for i in idx::WIND..N {
        assert!(jx.row(i).amax() == 0.0 && ju.row(i).amax() == 0.0);
    }
}

/// Asserts the gravity entries and the Φ̇ Θ̇ Ψ̇ rows equal the analytic linearisation of
/// Eqs. 9 and 12 at the trim.
fn assert_kinematics_linearise_eqs_9_and_12(vehicle: &Vehicle) {
    let model = Model::new(vehicle, MassForm::Physical).unwrap();
    let x0 = model.trim_state();
    let (jx, _) = numerical_jacobian(&model, &x0, &model.trim_controls(), 1e-6);
    let (phi, theta) = (x0[idx::PHI], x0[idx::THETA]);
    let (q, r) = (x0[4], x0[5]);
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let g = G_MPS2;

    // Eq. 9: F̄g = g[−sΘ, sΦcΘ, cΦcΘ].
    let gravity = [
        ((0, 7), -g * ct),
        ((1, 6), g * cf * ct),
        ((1, 7), -g * sf * st),
        ((2, 6), -g * sf * ct),
        ((2, 7), -g * cf * st),
    ];
    for ((i, j), expected) in gravity {
        assert!(
            close(jx[(i, j)], expected),
            "gravity entry ({i},{j}) = {} expected {expected}",
            jx[(i, j)]
        );
    }
    // No attitude dependence besides gravity in the dynamic rows (still air).
    for &i in &DYNAMIC_ROWS {
        for j in [6, 7, 8] {
            if !GRAVITY.contains(&(i, j)) {
                assert!(jx[(i, j)].abs() < 1e-9, "({i},{j}) = {}", jx[(i, j)]);
            }
        }
    }

    // Eq. 12 and its partial derivatives.
    let qr = q * sf + r * cf;
    let dqr = q * cf - r * sf;
    let mut expected = SMatrix::<f64, 3, NX>::zeros();
    expected[(0, 3)] = 1.0;
    expected[(0, 4)] = sf * st / ct;
    expected[(0, 5)] = cf * st / ct;
    expected[(0, 6)] = dqr * st / ct;
    expected[(0, 7)] = qr / (ct * ct);
    expected[(1, 4)] = cf;
    expected[(1, 5)] = -sf;
    expected[(1, 6)] = -qr;
    expected[(2, 4)] = sf / ct;
    expected[(2, 5)] = cf / ct;
    expected[(2, 6)] = dqr / ct;
    expected[(2, 7)] = qr * st / (ct * ct);
    for i in 0..3 {
        for j in 0..NX {
            let got = jx[(idx::PHI + i, j)];
            assert!(
                close(got, expected[(i, j)]),
                "Euler-rate entry ({},{j}) = {got} expected {}",
                idx::PHI + i,
                expected[(i, j)]
            );
        }
    }
}

#[test]
fn linearised_model_at_hover_trim_gives_back_a_and_b() {
    let vehicle = r50();
    assert_eq!(vehicle.mass.base_kg, vehicle.mass.current_kg);
    let model = Model::new(&vehicle, MassForm::Physical).unwrap();
    assert_eq!(
        model.kinematic_part().amax(),
        0.0,
        "K is zero at a hover trim"
    );
    assert_jacobian_is_a_and_b(&vehicle);
}

#[test]
fn gravity_and_euler_rates_linearise_at_level_hover() {
    assert_kinematics_linearise_eqs_9_and_12(&r50());
}

#[test]
fn the_default_vehicles_gravity_entries_are_those_of_eq_9() {
    // At zero attitude the identified A carries −g (u̇/Θ) and +g (v̇/Φ) and zeros elsewhere:
    // the same numbers the nonlinear model produces, so nothing is lost by dropping them.
    let vehicle = r50();
    let model = Model::new(&vehicle, MassForm::Physical).unwrap();
    let (jx, _) = numerical_jacobian(&model, &model.trim_state(), &model.trim_controls(), 1e-6);
    for (i, j) in GRAVITY {
        assert!(close(jx[(i, j)], vehicle.a[i][j]), "({i},{j})");
    }
}

#[test]
fn gravity_and_euler_rates_linearise_at_a_banked_pitched_turning_trim() {
    let mut vehicle = r50();
    vehicle.trim.state[3] = 0.05; // P0
    vehicle.trim.state[4] = -0.1; // Q0
    vehicle.trim.state[5] = 0.3; // R0
    vehicle.trim.state[6] = 0.2; // Φ0
    vehicle.trim.state[7] = -0.3; // Θ0
    vehicle.trim.state[8] = 2.5; // Ψ0
    assert_kinematics_linearise_eqs_9_and_12(&vehicle);
    // The aerodynamic part is still A and B with K ≠ 0 (rotating trim).
    assert_jacobian_is_a_and_b(&vehicle);
}

#[test]
fn linearised_model_in_forward_flight_gives_back_a_and_b_with_kinematic_part_removed() {
    let vehicle = forward_flight_vehicle();
    let model = Model::new(&vehicle, MassForm::Physical).unwrap();
    // U0 = 10 m/s: −ω×V couples velocity and rates (∂u̇/∂q = −W0, ∂ẇ/∂q = U0 ...).
    assert!(model.kinematic_part().amax() >= 10.0);
    assert_jacobian_is_a_and_b(&vehicle);
    assert_kinematics_linearise_eqs_9_and_12(&vehicle);
}

#[test]
fn kinematic_part_is_the_jacobian_of_the_inertial_terms() {
    let vehicle = forward_flight_vehicle();
    let model = Model::new(&vehicle, MassForm::Physical).unwrap();
    let inertia = *model.inertia();
    let inertia_inv = inertia.try_inverse().unwrap();
    let inertial = |x: &[f64; 6]| {
        let v = Vector3::new(x[0], x[1], x[2]);
        let w = Vector3::new(x[3], x[4], x[5]);
        let a = -w.cross(&v);
        let b = -(inertia_inv * w.cross(&(inertia * w)));
        [a.x, a.y, a.z, b.x, b.y, b.z]
    };
    let x0: [f64; 6] = std::array::from_fn(|i| vehicle.trim.state[i]);
    let h = 1e-6;
    let k = model.kinematic_part();
    for j in 0..6 {
        let mut xp = x0;
        let mut xm = x0;
        xp[j] += h;
        xm[j] -= h;
        let (fp, fm) = (inertial(&xp), inertial(&xm));
        for i in 0..6 {
            let numeric = (fp[i] - fm[i]) / (2.0 * h);
            assert!(
                close(k[(i, j)], numeric),
                "K({i},{j}) = {} vs {numeric}",
                k[(i, j)]
            );
        }
    }
    let same = kinematic_jacobian(
        &inertia,
        &inertia_inv,
        &Vector3::new(x0[0], x0[1], x0[2]),
        &Vector3::new(x0[3], x0[4], x0[5]),
    );
    assert_eq!(&same, k);
}

#[test]
fn wind_enters_through_the_gust_matrix() {
    // The paper: the gust matrix G is the first three columns of A with a negative sign. At a
    // level, north-facing hover C = I, so ∂F/∂W = −A[:, u v w] in every dynamic row.
    let vehicle = r50();
    let model = Model::new(&vehicle, MassForm::Physical).unwrap();
    let (jx, _) = numerical_jacobian(&model, &model.trim_state(), &model.trim_controls(), 1e-5);
    for &i in &DYNAMIC_ROWS {
        for k in 0..3 {
            let expected = -vehicle.a[i][k];
            assert!(close(jx[(i, idx::WIND + k)], expected), "({i}, W{k})");
        }
    }
    // Heading east (Ψ = 90°): a north wind is a wind from the left in body axes.
    let mut x = model.trim_state();
    x[idx::PSI] = std::f64::consts::FRAC_PI_2;
    let (jx, _) = numerical_jacobian(&model, &x, &model.trim_controls(), 1e-5);
    let c = Matrix3::new(0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    for &i in &DYNAMIC_ROWS {
        for k in 0..3 {
            let expected: f64 = -(0..3).map(|l| vehicle.a[i][l] * c[(l, k)]).sum::<f64>();
            assert!(
                close(jx[(i, idx::WIND + k)], expected),
                "heading east ({i}, W{k})"
            );
        }
    }
}

#[test]
fn state_dimension_is_the_paper_augmented_state() {
    assert_eq!(N, 16);
    let x = State::zeros();
    assert_eq!(x.len(), NX + 3);
}

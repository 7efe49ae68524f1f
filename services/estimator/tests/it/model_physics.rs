//! Physics of the quasi-nonlinear model: equilibria, the current-mass forms of Eq. 18, sign
//! conventions, the accelerometer with its lever arm, the Pitot and the INS velocity.

use std::f64::consts::{FRAC_PI_2, PI};

use crate::common::r50;
use heliwind_estimator::model::{
    Control, G_MPS2, MassForm, Model, ModelError, State, dcm_inertial_to_body, idx, wrap_pi, zidx,
};
use heliwind_shared::vehicle::{Trim, Vehicle};
use nalgebra::Vector3;

const COL: usize = 3;
const PED: usize = 0;

fn heavy(factor: f64) -> Vehicle {
    let mut v = r50();
    v.mass.current_kg = v.mass.base_kg * factor;
    v
}

/// The collective and pedal change that makes the linear model's heave force carry the extra
/// weight of a helicopter `factor` times heavier, with the yaw moment of the collective
/// cancelled by the pedal (Zcol·Δcol = −(factor − 1)·g, Nped·Δped + Ncol·Δcol = 0).
fn heavy_hover_controls(v: &Vehicle, factor: f64) -> Control {
    let z_col = v.b[2][COL];
    let d_col = -(factor - 1.0) * G_MPS2 / z_col;
    let d_ped = -v.b[5][COL] * d_col / v.b[5][PED];
    let mut u = Control::from_column_slice(&v.trim.controls);
    u[COL] += d_col;
    u[PED] += d_ped;
    u
}

#[test]
fn level_hover_in_still_air_at_trim_is_an_equilibrium() {
    let model = Model::new(&r50(), MassForm::Physical).unwrap();
    let xdot = model.derivative(&model.trim_state(), &model.trim_controls());
    assert_eq!(xdot, State::zeros(), "{xdot}");
    let next = model.step(&model.trim_state(), &model.trim_controls(), 0.005);
    assert_eq!(next, model.trim_state());
}

#[test]
fn a_turning_forward_flight_trim_is_an_equilibrium_of_the_body_equations() {
    let mut v = r50();
    v.inertia.ixz = 0.4;
    v.trim.state[0] = 10.0;
    v.trim.state[5] = 0.2;
    v.trim.state[6] = 0.2;
    v.trim.state[7] = 0.03;
    let model = Model::new(&v, MassForm::Physical).unwrap();
    let xdot = model.derivative(&model.trim_state(), &model.trim_controls());
    for i in (0..6).chain(idx::FLAP..16) {
        assert!(xdot[i].abs() < 1e-12, "row {i}: {}", xdot[i]);
    }
    // Only the heading moves: a steady turn.
    assert!(xdot[idx::PSI] > 0.1);
}

#[test]
fn a_heavier_helicopter_at_the_base_trim_controls_sinks() {
    // Physical form: the rotor does not lift more at the same collective, so the extra 20 %
    // weight is not carried: ẇ = (1 − m/m_c)·g downwards.
    let model = Model::new(&heavy(1.2), MassForm::Physical).unwrap();
    let xdot = model.derivative(&model.trim_state(), &model.trim_controls());
    let expected = (1.0 - 1.0 / 1.2) * G_MPS2;
    assert!((xdot[2] - expected).abs() < 1e-12, "ẇ = {}", xdot[2]);
    assert!(xdot[0].abs() < 1e-12 && xdot[1].abs() < 1e-12);
    let out = model.outputs(&model.trim_state(), &model.trim_controls());
    assert!((out.force_mps2.z + G_MPS2 / 1.2).abs() < 1e-12);
}

#[test]
fn a_heavier_helicopter_balances_when_the_collective_carries_the_extra_weight() {
    let v = heavy(1.2);
    let model = Model::new(&v, MassForm::Physical).unwrap();
    let u = heavy_hover_controls(&v, 1.2);
    assert!(u[COL] > 0.1, "needs more collective: {}", u[COL]);
    let xdot = model.derivative(&model.trim_state(), &u);
    assert!(xdot.amax() < 1e-12, "{xdot}");
    let out = model.outputs(&model.trim_state(), &u);
    assert!((out.force_mps2.z + G_MPS2).abs() < 1e-12);
}

#[test]
fn the_paper_form_with_the_base_trim_sees_a_spurious_force_of_one_minus_m_over_mc_g() {
    let v = heavy(1.2);
    let physical = Model::new(&v, MassForm::Physical).unwrap();
    let paper = Model::new(&v, MassForm::Paper).unwrap();
    let spurious = (1.0 - 1.0 / 1.2) * G_MPS2;
    let x = physical.trim_state();
    for u in [physical.trim_controls(), heavy_hover_controls(&v, 1.2)] {
        let f_phys = physical.outputs(&x, &u).force_mps2;
        let f_paper = paper.outputs(&x, &u).force_mps2;
        // Upwards (−z) along the trim gravity direction, at every control.
        let diff = f_paper - f_phys;
        assert!(
            (diff - Vector3::new(0.0, 0.0, -spurious)).amax() < 1e-12,
            "{diff}"
        );
    }
    // At the real hover of the heavy helicopter the paper form predicts a climb.
    let xdot = paper.derivative(&x, &heavy_hover_controls(&v, 1.2));
    assert!((xdot[2] + spurious).abs() < 1e-12, "ẇ = {}", xdot[2]);
    // With m_c = m both forms agree.
    let base = r50();
    let a = Model::new(&base, MassForm::Physical).unwrap();
    let b = Model::new(&base, MassForm::Paper).unwrap();
    let u = Control::new(0.1, -0.2, 0.3, 0.05);
    let mut x = a.trim_state();
    x[0] = 1.0;
    x[idx::WIND] = -3.0;
    assert!((a.derivative(&x, &u) - b.derivative(&x, &u)).amax() < 1e-12);
}

#[test]
fn the_paper_form_uses_the_current_mass_trim_when_the_file_has_one() {
    let mut v = heavy(1.2);
    let hover = heavy_hover_controls(&v, 1.2);
    // A current-mass trim identified at the heavy hover, with the same derivatives: in that
    // trim the paper form's F̄a = ΔFa/m_c − F̄g0 balances gravity exactly.
    v.trim_current = Some(Trim {
        state: v.trim.state,
        controls: [hover[0], hover[1], hover[2], hover[3]],
    });
    let paper = Model::new(&v, MassForm::Paper).unwrap();
    assert_eq!(paper.trim_controls(), hover);
    let xdot = paper.derivative(&paper.trim_state(), &hover);
    assert!(xdot.amax() < 1e-12, "{xdot}");
    // The physical form ignores it.
    let physical = Model::new(&v, MassForm::Physical).unwrap();
    assert_eq!(physical.trim_controls(), Control::zeros());
}

#[test]
fn pitch_up_is_positive() {
    let model = Model::new(&r50(), MassForm::Physical).unwrap();
    let mut x = model.trim_state();
    x[4] = 0.2; // Q: nose-up rate
    let next = model.step(&x, &model.trim_controls(), 0.01);
    assert!(next[idx::THETA] > 0.0);
    // Nose up: body x points above the horizon (negative down component) and gravity pulls
    // backwards along body x.
    let c = dcm_inertial_to_body(0.0, 0.3, 0.0);
    let nose_ned = c.transpose() * Vector3::new(1.0, 0.0, 0.0);
    assert!(nose_ned.z < 0.0);
    let mut x = model.trim_state();
    x[idx::THETA] = 0.3;
    let xdot = model.derivative(&x, &model.trim_controls());
    assert!((xdot[0] + G_MPS2 * 0.3f64.sin()).abs() < 1e-12);
}

#[test]
fn roll_right_is_positive_and_slides_right() {
    let model = Model::new(&r50(), MassForm::Physical).unwrap();
    let mut x = model.trim_state();
    x[idx::PHI] = 0.1;
    let xdot = model.derivative(&x, &model.trim_controls());
    assert!(
        xdot[1] > 0.0,
        "a right bank accelerates to the right: {}",
        xdot[1]
    );
}

#[test]
fn the_accelerometer_reads_minus_g_at_hover() {
    let model = Model::new(&r50(), MassForm::Physical).unwrap();
    let z = model.observe(&model.trim_state(), &model.trim_controls());
    let a = z.fixed_rows::<3>(zidx::ACCEL);
    assert!((a - Vector3::new(0.0, 0.0, -G_MPS2)).amax() < 1e-12, "{a}");
    // Heading does not change what a level hover reads.
    let mut x = model.trim_state();
    x[idx::PSI] = 2.0;
    let z = model.observe(&x, &model.trim_controls());
    assert!((z.fixed_rows::<3>(zidx::ACCEL) - Vector3::new(0.0, 0.0, -G_MPS2)).amax() < 1e-12);
}

#[test]
fn a_pure_yaw_rate_with_an_imu_ahead_of_the_cg_reads_the_centripetal_acceleration() {
    let mut v = r50();
    v.imu_offset_m = [0.5, 0.0, 0.0];
    let model = Model::new(&v, MassForm::Physical).unwrap();
    let centred = Model::new(&r50(), MassForm::Physical).unwrap();
    let mut x = model.trim_state();
    let r = 1.5;
    x[5] = r;
    let u = model.trim_controls();
    let z = model.observe(&x, &u);
    let z0 = centred.observe(&x, &u);
    let r_dot = model.derivative(&x, &u)[5];
    let d = z.fixed_rows::<3>(zidx::ACCEL) - z0.fixed_rows::<3>(zidx::ACCEL);
    // ω×(ω×r_a) = −R²·x_a along x (towards the axis); ω̇×r_a = Ṙ·x_a along y.
    assert!((d.x + r * r * 0.5).abs() < 1e-12, "{d}");
    assert!((d.y - r_dot * 0.5).abs() < 1e-12, "{d}");
    assert!(d.z.abs() < 1e-12);
    assert!(r_dot < 0.0, "the yaw damping Nr opposes the rate");
}

#[test]
fn a_wind_from_the_north_is_read_by_the_pitot_when_facing_north() {
    let model = Model::new(&r50(), MassForm::Physical).unwrap();
    let mut x = model.trim_state();
    x[idx::WIND] = -5.0; // the air moves south: a wind from the north
    let z = model.observe(&x, &model.trim_controls());
    assert!((z[zidx::PITOT] - 5.0).abs() < 1e-12);
    let out = model.outputs(&x, &model.trim_controls());
    assert!((out.air_velocity_body_mps - Vector3::new(5.0, 0.0, 0.0)).amax() < 1e-12);
    assert!((out.wind_body_mps - Vector3::new(-5.0, 0.0, 0.0)).amax() < 1e-12);
    // Facing south, the same wind blows from behind.
    x[idx::PSI] = PI;
    let z = model.observe(&x, &model.trim_controls());
    assert!((z[zidx::PITOT] + 5.0).abs() < 1e-12);
    // The headwind pushes the helicopter back: Xu < 0 acting on V_rel.
    x[idx::PSI] = 0.0;
    let xdot = model.derivative(&x, &model.trim_controls());
    assert!(xdot[0] < 0.0);
}

#[test]
fn the_ins_velocity_is_the_body_velocity_in_ned() {
    let model = Model::new(&r50(), MassForm::Physical).unwrap();
    let mut x = model.trim_state();
    x[0] = 2.0;
    x[idx::PSI] = FRAC_PI_2;
    let z = model.observe(&x, &model.trim_controls());
    let v = z.fixed_rows::<3>(zidx::VEL);
    assert!((v - Vector3::new(0.0, 2.0, 0.0)).amax() < 1e-12, "{v}");
    assert_eq!(z[zidx::THETA], x[idx::THETA]);
    assert_eq!(z[zidx::PHI], x[idx::PHI]);
    assert_eq!(z[zidx::PSI], x[idx::PSI]);
}

#[test]
fn the_dcm_is_a_rotation_matching_eq_7() {
    let c = dcm_inertial_to_body(0.3, -0.2, 2.0);
    assert!((c * c.transpose() - nalgebra::Matrix3::identity()).amax() < 1e-14);
    assert!((c.determinant() - 1.0).abs() < 1e-14);
    // 3-2-1: yaw then pitch then roll.
    let rx = |a: f64| {
        nalgebra::Matrix3::new(1.0, 0.0, 0.0, 0.0, a.cos(), a.sin(), 0.0, -a.sin(), a.cos())
    };
    let ry = |a: f64| {
        nalgebra::Matrix3::new(a.cos(), 0.0, -a.sin(), 0.0, 1.0, 0.0, a.sin(), 0.0, a.cos())
    };
    let rz = |a: f64| {
        nalgebra::Matrix3::new(a.cos(), a.sin(), 0.0, -a.sin(), a.cos(), 0.0, 0.0, 0.0, 1.0)
    };
    assert!((c - rx(0.3) * ry(-0.2) * rz(2.0)).amax() < 1e-14);
}

#[test]
fn a_step_keeps_yaw_in_minus_pi_to_pi() {
    let model = Model::new(&r50(), MassForm::Physical).unwrap();
    let mut x = model.trim_state();
    x[idx::PSI] = PI - 0.001;
    x[5] = 1.0;
    let next = model.step(&x, &model.trim_controls(), 0.01);
    assert!(next[idx::PSI] < 0.0 && next[idx::PSI] > -PI);
    assert!((wrap_pi(next[idx::PSI] - (PI - 0.001)) - 0.01).abs() < 1e-3);
    assert_eq!(wrap_pi(-PI), PI);
    assert_eq!(wrap_pi(3.0 * PI), PI);
    assert!((wrap_pi(-3.5 * PI) - 0.5 * PI).abs() < 1e-12);
}

#[test]
fn rk4_converges_at_fourth_order() {
    let model = Model::new(&r50(), MassForm::Physical).unwrap();
    let mut x0 = model.trim_state();
    x0[0] = 1.0;
    x0[4] = 0.3;
    x0[idx::FLAP + 1] = 0.01;
    x0[idx::WIND + 1] = 4.0;
    let u = Control::new(0.05, 0.02, -0.03, 0.1);
    let run = |dt: f64, n: usize| (0..n).fold(x0, |x, _| model.step(&x, &u, dt));
    let reference = run(0.0005, 400);
    let coarse = (run(0.02, 10) - reference).amax();
    let fine = (run(0.01, 20) - reference).amax();
    let order = (coarse / fine).log2();
    assert!(
        order > 3.5,
        "observed order {order} (errors {coarse}, {fine})"
    );
}

#[test]
fn the_model_does_not_produce_infinities_at_ninety_degrees_pitch() {
    let model = Model::new(&r50(), MassForm::Physical).unwrap();
    let mut x = model.trim_state();
    x[idx::THETA] = FRAC_PI_2;
    x[4] = 0.1;
    x[5] = 0.1;
    let xdot = model.derivative(&x, &model.trim_controls());
    assert!(xdot.iter().all(|v| v.is_finite()));
}

#[test]
fn construction_rejects_a_singular_inertia_and_bad_masses() {
    let mut v = r50();
    v.inertia.ix = 2.0;
    v.inertia.iz = 2.0;
    v.inertia.ixz = 2.0;
    assert!(matches!(
        Model::new(&v, MassForm::Physical),
        Err(ModelError::SingularInertia { .. })
    ));
    let mut v = r50();
    v.mass.current_kg = 0.0;
    assert!(matches!(
        Model::new(&v, MassForm::Physical),
        Err(ModelError::BadMass {
            key: "mass.current_kg",
            ..
        })
    ));
    let mut v = r50();
    v.a[3][10] = f64::NAN;
    assert!(matches!(
        Model::new(&v, MassForm::Physical),
        Err(ModelError::NonFinite { key: "linear.a" })
    ));
    let mut v = r50();
    v.imu_offset_m[1] = f64::INFINITY;
    let err = Model::new(&v, MassForm::Physical).unwrap_err();
    assert!(err.to_string().contains("imu.offset_m"), "{err}");
}

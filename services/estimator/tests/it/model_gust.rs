//! The dynamic gust model (method.md §7, Eqs. 46–53): inert without a `[gust]` table, no
//! change to the response to a sustained wind, and the gust states reaching the force and
//! moment rows through M_g, A_q and A_r as Eqs. 48–50 say.

use crate::common::r50;
use heliwind_estimator::config::EstimatorConfig;
use heliwind_estimator::filter::{AnyFilter, FilterError, WindFilter};
use heliwind_estimator::model::{
    Control, GustState, MassForm, Model, N, N_GUST, NG, State, dcm_inertial_to_body, idx,
};
use heliwind_shared::vehicle::{Gust, Vehicle};
use nalgebra::Vector3;

fn gusty() -> Vehicle {
    let mut v = r50();
    v.gust = Some(Gust::PAPER_TABLE_3);
    v
}

/// A hover state at heading 30° in a wind of (−3, 2, 0.5) m/s NED, off trim in every state.
fn windy_state(model: &Model) -> State {
    let mut x = model.trim_state();
    for (i, d) in [
        0.3, -0.2, 0.1, 0.05, -0.04, 0.03, 0.02, -0.01, 0.52, 0.01, -0.02, 0.015, 0.0,
    ]
    .iter()
    .enumerate()
    {
        x[i] += d;
    }
    x[idx::WIND] = -3.0;
    x[idx::WIND + 1] = 2.0;
    x[idx::WIND + 2] = 0.5;
    x
}

fn with_gust(x: &State, g: [f64; NG]) -> GustState {
    GustState::from_fn(|i, _| if i < N { x[i] } else { g[i - N] })
}

fn wind_body(x: &State) -> Vector3<f64> {
    dcm_inertial_to_body(x[idx::PHI], x[idx::THETA], x[idx::PSI])
        * Vector3::new(x[idx::WIND], x[idx::WIND + 1], x[idx::WIND + 2])
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

#[test]
fn without_a_gust_table_the_gust_states_are_inert() {
    let model = Model::new(&r50(), MassForm::Physical).unwrap();
    assert_eq!(model.gust_states(), 0);
    let x = windy_state(&model);
    let u = model.trim_controls();
    let xg = with_gust(&x, [1.0, -2.0, 0.3, -0.4]);
    let d = model.derivative_gust(&xg, &u);
    assert_eq!(d.fixed_rows::<N>(0).into_owned(), model.derivative(&x, &u));
    assert_eq!(d.fixed_rows::<NG>(N).amax(), 0.0);
    assert_eq!(model.observe_gust(&xg, &u), model.observe(&x, &u));
    let step = model.step_gust(&xg, &u, 0.01);
    assert_eq!(
        step.fixed_rows::<N>(0).into_owned(),
        model.step(&x, &u, 0.01)
    );
}

#[test]
fn a_sustained_wind_settles_the_gust_states_at_minus_the_body_wind_and_changes_nothing() {
    // Eq. 46 in steady state: u_g = −U_w, v_g = −V_w, and then q_g = r_g = 0.
    let paper = Model::new(&r50(), MassForm::Physical).unwrap();
    let model = Model::new(&gusty(), MassForm::Physical).unwrap();
    assert_eq!(model.gust_states(), NG);
    let x = windy_state(&model);
    let u = model.trim_controls();
    let w = wind_body(&x);
    let xg = with_gust(&x, [-w.x, -w.y, 0.0, 0.0]);
    let d = model.derivative_gust(&xg, &u);
    assert!(d.fixed_rows::<NG>(N).amax() < 1e-12, "{d}");
    let expected = paper.derivative(&x, &u);
    for i in 0..N {
        assert!(
            close(d[i], expected[i]),
            "row {i}: {} vs {}",
            d[i],
            expected[i]
        );
    }
    assert_eq!(model.observe_gust(&xg, &u)[9], paper.observe(&x, &u)[9]);
}

#[test]
fn the_gust_states_reach_the_force_moment_and_flapping_rows_as_eqs_48_to_50() {
    let vehicle = gusty();
    let gust = Gust::PAPER_TABLE_3;
    let paper = Model::new(&r50(), MassForm::Physical).unwrap();
    let model = Model::new(&vehicle, MassForm::Physical).unwrap();
    let x = windy_state(&model);
    let u = model.trim_controls();
    let w = wind_body(&x);
    let g = [0.4, -0.7, 0.05, -0.08];
    let d = model.derivative_gust(&with_gust(&x, g), &u);

    // Eqs. 46–47 with M's lower block (Eq. 49): τ ẋ_g = −x_g − …
    let tau = gust.tau_s;
    let ug_dot = (-g[0] - w.x) / tau[0];
    let vg_dot = (-g[1] - w.y) / tau[1];
    let g_dot = [
        ug_dot,
        vg_dot,
        (-g[2] - gust.k_qg_ug * ug_dot) / tau[2],
        (-g[3] - gust.k_rg_vg * vg_dot) / tau[3],
    ];
    for k in 0..NG {
        assert!(close(d[N + k], g_dot[k]), "ẋ_g[{k}]");
    }
    // Top rows: ẋ = (the paper's) + A_q q_g + A_r r_g − M_g ẋ_g, at a hover trim (K = 0,
    // m_c = m) directly in the specific-force and angular-acceleration rows.
    let base = paper.derivative(&x, &u);
    let a = &vehicle.a;
    for i in 0..6 {
        let m_g: f64 = (0..NG).map(|k| gust.m_g[i][k] * g_dot[k]).sum();
        let expected = base[i] + a[i][4] * g[2] + a[i][5] * g[3] - m_g;
        assert!(close(d[i], expected), "row {i}: {} vs {expected}", d[i]);
    }
    for i in 6..9 {
        assert_eq!(
            d[i], base[i],
            "attitude row {i} (Eq. 12) does not see the gust states"
        );
    }
    for i in idx::FLAP..idx::FLAP + 4 {
        let expected = base[i] + a[i][4] * g[2] + a[i][5] * g[3];
        assert!(close(d[i], expected), "flapping row {i}");
    }
    // The accelerometer sees the gust states' force; the Pitot does not (Eq. 44).
    let z = model.observe_gust(&with_gust(&x, g), &u);
    let z0 = paper.observe(&x, &u);
    assert!((z[3] - z0[3]).abs() > 1e-3, "a_x {} vs {}", z[3], z0[3]);
    assert_eq!(z[9], z0[9]);
}

#[test]
fn the_filter_carries_the_gust_states_when_the_vehicle_has_them() {
    let config = EstimatorConfig::builtin().unwrap().filter;
    let err = WindFilter::new(&gusty(), &config).unwrap_err();
    assert!(
        matches!(
            err,
            FilterError::StateCount {
                wanted: N_GUST,
                have: N
            }
        ),
        "{err}"
    );
    let filter = AnyFilter::new(&gusty(), &config).unwrap();
    assert!(matches!(filter, AnyFilter::Gust(_)));
    assert_eq!(filter.states(), N_GUST);
    assert_eq!(filter.gust_states(), Some([0.0; NG]));
    let paper = AnyFilter::new(&r50(), &config).unwrap();
    assert_eq!(paper.states(), N);
    assert_eq!(paper.gust_states(), None);
}

#[test]
fn a_step_in_the_wind_drives_u_g_to_minus_the_wind_with_its_time_constant() {
    let model = Model::new(&gusty(), MassForm::Physical).unwrap();
    let mut x = model.trim_state();
    x[idx::WIND] = -4.0; // a 4 m/s north wind at a north-facing hover: U_w = −4
    let mut xg = with_gust(&x, [0.0; NG]);
    // Held at the trim body state: only the gust states and the wind move.
    let tau = Gust::PAPER_TABLE_3.tau_s[0];
    let dt = 0.001;
    let u: Control = model.trim_controls();
    for _ in 0..(tau / dt).round() as usize {
        let next = model.step_gust(&xg, &u, dt);
        xg.fixed_rows_mut::<NG>(N)
            .copy_from(&next.fixed_rows::<NG>(N));
    }
    let expected = 4.0 * (1.0 - (-1.0f64).exp());
    assert!(
        (xg[idx::GUST] - expected).abs() < 1e-3,
        "u_g(τ) = {}",
        xg[idx::GUST]
    );
}

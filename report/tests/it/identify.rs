//! `heliwind identify` on simulated flights whose truth has a known gust model: what it
//! recovers, what it says it cannot, and its errors on files that lack what it needs.

use heliwind_report::identify::{self, Identification, IdentifyError};
use heliwind_shared::vehicle::{Gust, Vehicle};
use heliwind_sim::{Mismatch, Scenario};

/// An open-loop flight of `minutes` whose truth is the vehicle file with `gust` as its gust
/// model (every other model error off, the sensors as in the scenario).
fn flight(
    seed: u64,
    minutes: f64,
    gust: Option<Gust>,
    dir: &std::path::Path,
) -> std::path::PathBuf {
    let mut s = Scenario::by_name("gust-open").unwrap();
    s.truth = Mismatch {
        gust_model: gust,
        ..Mismatch::NONE
    };
    let path = dir.join(format!("gust-{seed}.mcap"));
    heliwind_sim::write_capture(
        &s,
        &Vehicle::default_r50().unwrap(),
        seed,
        minutes * 60.0,
        &path,
    )
    .unwrap();
    path
}

fn run(seed: u64, gust: Option<Gust>) -> Identification {
    let dir = tempfile::tempdir().unwrap();
    let path = flight(seed, 6.0, gust, dir.path());
    let id = identify::identify(&path, &Vehicle::default_r50().unwrap()).unwrap();
    for line in id.lines() {
        println!("seed {seed}: {line}");
    }
    id
}

fn value(id: &Identification, name: &str) -> (f64, bool) {
    let p = id.parameters.iter().find(|p| p.name == name).unwrap();
    (p.value, p.identified)
}

fn within(value: f64, truth: f64, fraction: f64) -> bool {
    (value - truth).abs() <= fraction * truth.abs()
}

#[test]
fn the_truths_gust_model_is_recovered_on_three_seeds() {
    let truth = Gust::PAPER_TABLE_3;
    for seed in 1..=3 {
        let id = run(seed, Some(truth));
        let tau = id.gust.tau_s;
        // The pairs (τ_ug, τ_qg) and (τ_vg, τ_rg) enter q_g and r_g symmetrically; only the
        // small direct M_g terms of u̇_g, v̇_g tell them apart. Their sum and product are what
        // the data fix.
        for (a, b) in [(0, 2), (1, 3)] {
            let (t_sum, t_product) = (
                truth.tau_s[a] + truth.tau_s[b],
                truth.tau_s[a] * truth.tau_s[b],
            );
            assert!(
                within(tau[a] + tau[b], t_sum, 0.1),
                "seed {seed}: τ[{a}] + τ[{b}] = {}",
                tau[a] + tau[b]
            );
            assert!(
                within(tau[a] * tau[b], t_product, 0.1),
                "seed {seed}: τ[{a}]·τ[{b}] = {}",
                tau[a] * tau[b]
            );
            for i in [a, b] {
                assert!(
                    within(tau[i], truth.tau_s[i], 0.25),
                    "seed {seed}: τ[{i}] = {}",
                    tau[i]
                );
            }
        }
        let (kq, kq_identified) = value(&id, "k_qg_ug");
        assert!(
            kq_identified && within(kq, truth.k_qg_ug, 0.1),
            "seed {seed}: k_qg_ug {kq}"
        );
        // k_rg_vg within 20 %, or the tool says the data do not identify it.
        let (kr, kr_identified) = value(&id, "k_rg_vg");
        assert!(
            !kr_identified || within(kr, truth.k_rg_vg, 0.2),
            "seed {seed}: k_rg_vg {kr} reported as identified"
        );
        // The model fits every response it was given (Tischler: below 100 is a good fit).
        assert!(
            id.average_cost < 20.0,
            "seed {seed}: average cost {}",
            id.average_cost
        );
        assert!(id.responses.iter().all(|r| r.cost < 100.0), "seed {seed}");
        if seed == 1 {
            responses_are_drawn(&id);
        }
    }
}

/// `heliwind identify --plots`: one figure per wind component with fitted responses.
fn responses_are_drawn(id: &Identification) {
    let dir = tempfile::tempdir().unwrap();
    let written = heliwind_report::plot::draw_identification(
        id,
        dir.path(),
        heliwind_report::PlotFormat::Png,
    )
    .unwrap();
    let inputs: std::collections::BTreeSet<&str> = id.responses.iter().map(|r| r.input).collect();
    assert_eq!(written.len(), inputs.len(), "{written:?}");
    for name in &written {
        let bytes = std::fs::read(dir.path().join(name)).unwrap();
        assert!(bytes.len() > 10_000, "{name}: {} bytes", bytes.len());
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{name}");
    }
}

#[test]
fn a_helicopter_without_gust_dynamics_is_not_given_identified_time_constants() {
    // The truth answers gusts as airspeed: the fit finds nothing the model lacks (a low cost)
    // and must not claim time constants it cannot see.
    let id = run(5, None);
    assert!(id.average_cost < 20.0, "average cost {}", id.average_cost);
    for p in &id.parameters {
        if p.name.starts_with("tau") {
            assert!(
                !p.identified,
                "{} = {} reported as identified",
                p.name, p.value
            );
        }
    }
}

/// A capture of `gust-open` (its truth the vehicle file with the paper's gust model) with the
/// topics `keep` accepts, plus `extra` written after them.
fn capture_of(
    path: &std::path::Path,
    seed: u64,
    seconds: f64,
    keep: impl Fn(&str) -> bool,
    extra: &[(&str, heliwind_shared::messages::Anemometer)],
) {
    use heliwind_shared::capture::CaptureWriter;
    let mut s = Scenario::by_name("gust-open").unwrap();
    s.truth = Mismatch {
        gust_model: Some(Gust::PAPER_TABLE_3),
        ..Mismatch::NONE
    };
    let mut writer = CaptureWriter::create(path).unwrap();
    heliwind_sim::simulate(
        &s,
        &Vehicle::default_r50().unwrap(),
        seed,
        seconds,
        &mut |sample| {
            if keep(sample.topic()) {
                sample
                    .message()
                    .write_to(&mut writer, sample.topic(), sample.t_ns())
                    .unwrap();
            }
        },
    )
    .unwrap();
    for (topic, m) in extra {
        writer.write(topic, m).unwrap();
    }
    writer.finish().unwrap();
}

/// What a flight test has: no truth topics (the IMU, INS, controls, Pitot and the ground
/// anemometer upwind).
fn without_truth(topic: &str) -> bool {
    !topic.starts_with("/truth/")
}

#[test]
fn without_the_truth_the_anemometer_upwind_is_the_reference_once_its_lag_is_found() {
    use heliwind_report::identify::WindReference;
    let truth = Gust::PAPER_TABLE_3;
    let dir = tempfile::tempdir().unwrap();
    for seed in 1..=3 {
        let path = dir.path().join(format!("anemometer-{seed}.mcap"));
        capture_of(&path, seed, 360.0, without_truth, &[]);
        let id = identify::identify(&path, &Vehicle::default_r50().unwrap()).unwrap();
        for line in id.lines() {
            println!("anemometer, seed {seed}: {line}");
        }
        // The anemometer stands 5 m upwind and the eddies travel at the 10 kt mean wind.
        let WindReference::Anemometer { lag_s, correlation } = id.reference else {
            panic!("seed {seed}: {:?}", id.reference);
        };
        let expected_s = 5.0 / (10.0 * 1852.0 / 3600.0);
        assert!(
            (lag_s - expected_s).abs() < 0.03,
            "seed {seed}: lag {lag_s} s"
        );
        assert!(correlation > 0.9, "seed {seed}: correlation {correlation}");
        // Less than against the truth at the CG (the anemometer's noise and resolution, its
        // 32 Hz): the gain k_qg^ug within 10 %, the sums of the time-constant pairs within
        // 15 % (against the truth: 10 %).
        let k = value(&id, "k_qg_ug").0;
        assert!(within(k, truth.k_qg_ug, 0.1), "seed {seed}: k_qg_ug {k}");
        for (a, b) in [(0, 2), (1, 3)] {
            let tau = id.gust.tau_s;
            assert!(
                within(tau[a] + tau[b], truth.tau_s[a] + truth.tau_s[b], 0.15),
                "seed {seed}: τ[{a}] + τ[{b}] = {}",
                tau[a] + tau[b]
            );
        }
        assert!(
            id.average_cost < 12.0,
            "seed {seed}: average cost {}",
            id.average_cost
        );
    }
}

#[test]
fn an_anemometer_that_does_not_see_the_helicopters_wind_is_refused() {
    use heliwind_shared::messages::Anemometer;
    // The anemometer's record of another flight (another seed: other turbulence) with this
    // flight's IMU, INS, controls and Pitot: no lag makes it the wind at the helicopter.
    let dir = tempfile::tempdir().unwrap();
    let vehicle = Vehicle::default_r50().unwrap();
    let mut other: Vec<(&str, Anemometer)> = Vec::new();
    let s = Scenario::by_name("gust-open").unwrap();
    heliwind_sim::simulate(&s, &vehicle, 2, 60.0, &mut |sample| {
        if let heliwind_sim::Sample::Anemometer(m) = sample {
            other.push(("/reference/anemometer", m));
        }
    })
    .unwrap();
    let path = dir.path().join("other-anemometer.mcap");
    let keep = |topic: &str| without_truth(topic) && topic != "/reference/anemometer";
    capture_of(&path, 1, 60.0, keep, &other);
    let err = identify::identify(&path, &vehicle).unwrap_err();
    assert!(matches!(err, IdentifyError::Data { .. }), "{err}");
    assert!(err.to_string().contains("lag is not known"), "{err}");
    assert!(err.to_string().contains("other-anemometer.mcap"), "{err}");
}

#[test]
fn an_anemometer_without_the_pitot_is_refused_naming_the_pitots_topic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no-pitot.mcap");
    capture_of(
        &path,
        1,
        30.0,
        |t| without_truth(t) && t != "/sensors/air",
        &[],
    );
    let err = identify::identify(&path, &Vehicle::default_r50().unwrap()).unwrap_err();
    assert!(matches!(err, IdentifyError::Data { .. }), "{err}");
    for needed in ["/sensors/air", "/truth/wind", "no-pitot.mcap"] {
        assert!(err.to_string().contains(needed), "{err}");
    }
}

#[test]
fn a_capture_without_a_wind_reference_is_refused_naming_the_topic() {
    use heliwind_shared::capture::CaptureWriter;
    use heliwind_sim::Sample;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no-wind.mcap");
    let mut writer = CaptureWriter::create(&path).unwrap();
    let s = Scenario::by_name("gust-open").unwrap();
    heliwind_sim::simulate(
        &s,
        &Vehicle::default_r50().unwrap(),
        1,
        30.0,
        &mut |sample| match sample {
            Sample::Imu(m) => writer.write("/sensors/imu", &m).unwrap(),
            Sample::Ins(m) => writer.write("/sensors/ins", &m).unwrap(),
            Sample::Controls(m) => writer.write("/fcs/controls", &m).unwrap(),
            _ => {}
        },
    )
    .unwrap();
    writer.finish().unwrap();
    let err = identify::identify(&path, &Vehicle::default_r50().unwrap()).unwrap_err();
    assert!(matches!(err, IdentifyError::Data { .. }), "{err}");
    assert!(err.to_string().contains("/truth/wind"), "{err}");
    assert!(err.to_string().contains("no-wind.mcap"), "{err}");
}

#[test]
fn the_gust_table_of_a_vehicle_file_is_replaced_and_reads_back() {
    let text = heliwind_shared::vehicle::DEFAULT_VEHICLE_TOML;
    let once = identify::with_gust_table(text, &Gust::PAPER_TABLE_3);
    let mut other = Gust::PAPER_TABLE_3;
    other.tau_s[0] = 0.5;
    other.m_g[2][2] = -0.25;
    let twice = identify::with_gust_table(&once, &other);
    assert_eq!(twice.matches("[gust]").count(), 1, "{twice}");
    let v = Vehicle::from_toml_str(&twice, "v.toml").unwrap();
    assert_eq!(v.gust, Some(other));
    let base = Vehicle::from_toml_str(text, "v.toml").unwrap();
    assert_eq!((v.a, v.b, v.mass), (base.a, base.b, base.mass));
}

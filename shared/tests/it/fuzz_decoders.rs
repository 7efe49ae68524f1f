//! Fuzzing, on stable Rust, of the decoders that read other people's data: the MCAP capture
//! reader, the JSON messages, the vehicle file and the TOML configuration loader.
//!
//! Property-based (proptest): arbitrary bytes, and structure-aware mutations of the committed
//! seeds in `tests/corpus/` (bit flips, overwritten, inserted, deleted and duplicated ranges,
//! truncation; for TOML, a key set to a hostile value; for JSON, a field removed or retyped).
//! Every case must hold:
//! - no panic (a panic fails the case);
//! - no hang (nextest ends a test after 5 minutes);
//! - no allocation beyond the input's size times a constant: a counting allocator tracks the
//!   peak of live bytes allocated on the decoding thread, held to `ALLOC_FACTOR × len + ALLOC_BASE`;
//! - an error that names the file (and, where it is about one, the topic or the key).
//!
//! The case count is bounded for CI (`FUZZ_CASES`, default 256 per property, a few seconds in
//! all); `scripts/fuzz.sh` runs the same properties longer.

use std::io::Cursor;
use std::path::PathBuf;

use heliwind_shared::capture::{AnyMessage, CaptureError, CaptureWriter, read_capture_bytes};
use heliwind_shared::config::{ConfigError, parse_document};
use heliwind_shared::messages::{
    Air, Anemometer, Controls, EstimatorState, Health, Imu, Ins, Message, NotchStatus, Progress,
    RotorSpeed, TruthState, TruthWind, WindEstimate, WindReport,
};
use heliwind_shared::topics;
use heliwind_shared::vehicle::Vehicle;
use proptest::prelude::*;

use heliwind_testkit::peak_allocation;

/// Counts live bytes per thread and their peak, so that the bound holds for the decoding
/// thread alone while other tests run in parallel.
#[global_allocator]
static ALLOCATOR: heliwind_testkit::Counting = heliwind_testkit::Counting;

/// A decoder may hold this many bytes per input byte: a decoded message (its topic and the
/// largest payload, about 450 bytes) per JSON message of at least ~60 bytes, with zstd's
/// expansion bounded by the reader (`capture::MAX_EXPANSION`).
const ALLOC_FACTOR: usize = 8 * heliwind_shared::capture::MAX_EXPANSION as usize;
/// Fixed overhead of a decode (decoder state, zstd's window and tables), bytes.
const ALLOC_BASE: usize = 16 << 20;

fn cases() -> u32 {
    std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256)
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: cases(),
        // A failure is reported with its minimal input; no files are written into the tree.
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

fn corpus_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/corpus")
        .join(name)
}

fn seed(name: &str) -> Vec<u8> {
    let path = corpus_path(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The capture seed is the first this many ns of every topic of the pipeline tests' capture.
const SEED_SPAN_NS: u64 = 100_000_000;

/// The pipeline tests' capture (`tests/data/paper-closed-30s.mcap` of the workspace).
fn test_capture() -> Vec<u8> {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/data/paper-closed-30s.mcap");
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The seeds as cut from the test capture: `capture.mcap` (its first [`SEED_SPAN_NS`]) and
/// `messages.jsonl` (per schema, `SCHEMA JSON` of the capture's first message of it, or of the
/// type's default value where the capture has none).
fn cut_seeds() -> (Vec<u8>, String) {
    let source = test_capture();
    let (capture, problem) = read_capture_bytes(&source, "paper-closed-30s.mcap").unwrap();
    assert!(problem.is_none(), "{problem:?}");
    let t0 = capture.records.iter().map(|r| r.log_time).min().unwrap();
    let mut w = CaptureWriter::new(Cursor::new(Vec::new()), "capture.mcap").unwrap();
    for r in capture
        .records
        .iter()
        .filter(|r| r.log_time < t0 + SEED_SPAN_NS)
    {
        r.message
            .write_to(&mut w, &r.topic, r.publish_time)
            .unwrap();
    }
    let mcap = w.finish().unwrap().into_inner();

    let mut first: std::collections::BTreeMap<String, String> = Default::default();
    for m in mcap::MessageStream::new(&source).unwrap() {
        let m = m.unwrap();
        if let Some(schema) = &m.channel.schema {
            first
                .entry(schema.name.clone())
                .or_insert_with(|| String::from_utf8(m.data.to_vec()).unwrap());
        }
    }
    fn default_json<T: Message>() -> (&'static str, String) {
        (
            T::SCHEMA_NAME,
            serde_json::to_string(&T::default()).unwrap(),
        )
    }
    let defaults = [
        default_json::<Imu>(),
        default_json::<Ins>(),
        default_json::<Air>(),
        default_json::<Controls>(),
        default_json::<RotorSpeed>(),
        default_json::<Anemometer>(),
        default_json::<TruthWind>(),
        default_json::<TruthState>(),
        default_json::<WindEstimate>(),
        default_json::<EstimatorState>(),
        default_json::<WindReport>(),
        default_json::<Health>(),
        default_json::<Progress>(),
        default_json::<NotchStatus>(),
    ];
    let mut lines = String::new();
    for schema in schemas() {
        let json = first.get(schema).cloned().unwrap_or_else(|| {
            let (_, json) = defaults
                .iter()
                .find(|(s, _)| *s == schema)
                .unwrap_or_else(|| panic!("no default for {schema}"));
            json.clone()
        });
        lines.push_str(&format!("{schema} {json}\n"));
    }
    (mcap, lines)
}

/// A byte-level mutation; positions are taken modulo the input's length.
#[derive(Debug, Clone)]
enum Mutation {
    Flip { at: usize, bit: u8 },
    Overwrite { at: usize, bytes: Vec<u8> },
    Insert { at: usize, bytes: Vec<u8> },
    Delete { at: usize, len: usize },
    Duplicate { from: usize, len: usize, to: usize },
    Truncate { at: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let bytes = proptest::collection::vec(any::<u8>(), 1..64);
    prop_oneof![
        4 => (any::<usize>(), 0u8..8).prop_map(|(at, bit)| Mutation::Flip { at, bit }),
        2 => (any::<usize>(), bytes.clone()).prop_map(|(at, bytes)| Mutation::Overwrite { at, bytes }),
        2 => (any::<usize>(), bytes).prop_map(|(at, bytes)| Mutation::Insert { at, bytes }),
        1 => (any::<usize>(), 1usize..512).prop_map(|(at, len)| Mutation::Delete { at, len }),
        1 => (any::<usize>(), 1usize..512, any::<usize>())
            .prop_map(|(from, len, to)| Mutation::Duplicate { from, len, to }),
        1 => any::<usize>().prop_map(|at| Mutation::Truncate { at }),
    ]
}

fn apply(mut data: Vec<u8>, mutations: &[Mutation]) -> Vec<u8> {
    for m in mutations {
        if data.is_empty() {
            break;
        }
        let n = data.len();
        match m {
            Mutation::Flip { at, bit } => data[at % n] ^= 1 << bit,
            Mutation::Overwrite { at, bytes } => {
                let at = at % n;
                let end = (at + bytes.len()).min(n);
                data[at..end].copy_from_slice(&bytes[..end - at]);
            }
            Mutation::Insert { at, bytes } => {
                let at = at % (n + 1);
                data.splice(at..at, bytes.iter().copied());
            }
            Mutation::Delete { at, len } => {
                let at = at % n;
                data.drain(at..(at + len).min(n));
            }
            Mutation::Duplicate { from, len, to } => {
                let from = from % n;
                let chunk = data[from..(from + len).min(n)].to_vec();
                let to = to % (n + 1);
                data.splice(to..to, chunk);
            }
            Mutation::Truncate { at } => data.truncate(at % n),
        }
    }
    data
}

/// The capture reader on `bytes`: bounded, and every error names the file.
fn check_capture(bytes: &[u8]) {
    const FILE: &str = "fuzzed.mcap";
    let (result, peak) = peak_allocation(|| read_capture_bytes(bytes, FILE));
    let bound = ALLOC_FACTOR * bytes.len() + ALLOC_BASE;
    assert!(
        peak <= bound,
        "reading {} bytes allocated {peak} bytes (bound {bound})",
        bytes.len()
    );
    let problem = match result {
        Ok((_, problem)) => problem,
        Err(e) => Some(e),
    };
    if let Some(e) = problem {
        let text = e.to_string();
        assert!(
            text.starts_with(FILE),
            "the error must name the file: {text}"
        );
        if let CaptureError::Decode { topic, .. } | CaptureError::WrongSchema { topic, .. } = &e {
            assert!(text.contains(topic.as_str()), "{text}");
        }
    }
}

/// The vehicle loader on `text`: no panic, bounded, the error names the file and (when it is
/// about a value) the key.
fn check_vehicle(text: &str) {
    const FILE: &str = "fuzzed-vehicle.toml";
    let (result, peak) = peak_allocation(|| Vehicle::from_toml_str(text, FILE));
    let bound = 64 * text.len() + (1 << 20);
    assert!(
        peak <= bound,
        "{} bytes of TOML allocated {peak}",
        text.len()
    );
    if let Err(e) = result {
        let msg = e.to_string();
        assert!(msg.starts_with(FILE), "{msg}");
        match &e {
            ConfigError::Parse { key, .. } | ConfigError::Invalid { key, .. } => {
                assert!(msg.contains(&format!("key `{key}`")), "{msg}");
            }
            ConfigError::Syntax { line, column, .. } => {
                assert!(*line >= 1 && *line <= text.lines().count() + 1, "{msg}");
                assert!(*column >= 1, "{msg}");
            }
            ConfigError::Io { .. } | ConfigError::TooLarge { .. } => {
                panic!("no file was read: {msg}")
            }
        }
    }
}

/// The configuration parser on `text`: a syntax error gives a line inside the file.
fn check_config(text: &str) {
    const FILE: &str = "fuzzed-pipeline.toml";
    let (result, peak) = peak_allocation(|| parse_document(text, FILE));
    let bound = 64 * text.len() + (1 << 20);
    assert!(
        peak <= bound,
        "{} bytes of TOML allocated {peak}",
        text.len()
    );
    if let Err(e) = result {
        let msg = e.to_string();
        assert!(msg.starts_with(FILE), "{msg}");
        if let ConfigError::Syntax { line, .. } = e {
            assert!(line >= 1 && line <= text.lines().count() + 1, "{msg}");
        }
    }
}

/// Every schema the reader decodes.
fn schemas() -> Vec<&'static str> {
    let mut s: Vec<&str> = topics::ALL.iter().map(|t| t.schema).collect();
    s.sort_unstable();
    s.dedup();
    s
}

/// A valid JSON message of each schema, from the corpus.
fn json_seeds() -> Vec<(&'static str, serde_json::Value)> {
    let lines = String::from_utf8(seed("messages.jsonl")).unwrap();
    let seeds: Vec<(&str, serde_json::Value)> = schemas()
        .into_iter()
        .map(|schema| {
            let line = lines
                .lines()
                .find(|l| l.starts_with(&format!("{schema} ")))
                .unwrap_or_else(|| panic!("messages.jsonl has no {schema}"));
            let json = serde_json::from_str(&line[schema.len() + 1..]).unwrap();
            (schema, json)
        })
        .collect();
    for (schema, json) in &seeds {
        let bytes = serde_json::to_vec(json).unwrap();
        assert!(
            matches!(AnyMessage::decode(schema, &bytes), Some(Ok(_))),
            "the seed of {schema} must decode"
        );
    }
    seeds
}

/// A hostile TOML value.
fn toml_value() -> impl Strategy<Value = toml::Value> {
    prop_oneof![
        any::<f64>().prop_map(toml::Value::Float),
        prop_oneof![
            Just(1e9),
            Just(-1e9),
            Just(1e308),
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(0.0),
            Just(-0.0)
        ]
        .prop_map(toml::Value::Float),
        any::<i64>().prop_map(toml::Value::Integer),
        ".{0,300}".prop_map(toml::Value::String),
        any::<bool>().prop_map(toml::Value::Boolean),
        proptest::collection::vec(any::<f64>().prop_map(toml::Value::Float), 0..20)
            .prop_map(toml::Value::Array),
        Just(toml::Value::Table(toml::Table::new())),
    ]
}

/// Sets the `pick`-th leaf (or table) of `table` to `value`, or removes it.
fn edit_leaf(table: &mut toml::Table, pick: usize, value: Option<toml::Value>) {
    fn leaves(t: &toml::Table, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
        for (k, v) in t {
            prefix.push(k.clone());
            out.push(prefix.clone());
            if let toml::Value::Table(inner) = v {
                leaves(inner, prefix, out);
            }
            prefix.pop();
        }
    }
    let mut all = Vec::new();
    leaves(table, &mut Vec::new(), &mut all);
    if all.is_empty() {
        return;
    }
    let path = &all[pick % all.len()];
    let mut t = table;
    for k in &path[..path.len() - 1] {
        let Some(toml::Value::Table(inner)) = t.get_mut(k) else {
            return;
        };
        t = inner;
    }
    let last = &path[path.len() - 1];
    match value {
        Some(v) => {
            t.insert(last.clone(), v);
        }
        None => {
            t.remove(last);
        }
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn the_capture_reader_survives_arbitrary_bytes(
        bytes in proptest::collection::vec(any::<u8>(), 0..4096),
        magic in any::<bool>(),
    ) {
        // Half the cases start with the MCAP magic, so that they reach the record parser.
        let bytes = if magic { [mcap::MAGIC, &bytes].concat() } else { bytes };
        check_capture(&bytes);
    }

    #[test]
    fn the_capture_reader_survives_mutated_captures(
        mutations in proptest::collection::vec(mutation(), 1..6),
    ) {
        check_capture(&apply(seed("capture.mcap"), &mutations));
    }

    #[test]
    fn json_messages_decode_or_fail_naming_the_field(
        which in any::<usize>(),
        field in any::<usize>(),
        action in 0u8..3,
        value in prop_oneof![
            Just(serde_json::Value::Null),
            Just(serde_json::json!("text")),
            Just(serde_json::json!(1e308)),
            Just(serde_json::json!(-1)),
            Just(serde_json::json!([1, 2])),
            Just(serde_json::json!({})),
        ],
        mutations in proptest::collection::vec(mutation(), 0..4),
    ) {
        let seeds = json_seeds();
        let (schema, json) = &seeds[which % seeds.len()];
        let mut json = json.clone();
        let object = json.as_object_mut().unwrap();
        let key = object.keys().nth(field % object.len()).unwrap().clone();
        match action {
            0 => {
                object.remove(&key);
            }
            1 => {
                object.insert(key.clone(), value);
            }
            _ => {}
        }
        let bytes = apply(serde_json::to_vec(&json).unwrap(), &mutations);
        let (decoded, peak) = peak_allocation(|| AnyMessage::decode(schema, &bytes));
        prop_assert!(peak <= 64 * bytes.len() + (64 << 10), "{peak} bytes for {}", bytes.len());
        let decoded = decoded.unwrap();
        // `seq`, `ingest_ns`, a report's `flags` and the health's `status` may be absent
        // (`#[serde(default)]`); any other missing field is named.
        let optional = key == "seq"
            || key == "ingest_ns"
            || (*schema == WindReport::SCHEMA_NAME && key == "flags")
            || (*schema == Health::SCHEMA_NAME && key == "status");
        if action == 0 && mutations.is_empty() && !optional {
            let err = decoded.expect_err("a message lacking a field must be rejected");
            prop_assert!(err.to_string().contains(&key), "{err} does not name `{key}`");
        }
    }

    #[test]
    fn json_messages_survive_arbitrary_bytes(
        which in any::<usize>(),
        bytes in proptest::collection::vec(any::<u8>(), 0..512),
    ) {
        let schemas = schemas();
        let schema = schemas[which % schemas.len()];
        let (decoded, peak) = peak_allocation(|| AnyMessage::decode(schema, &bytes));
        prop_assert!(peak <= 64 * bytes.len() + (64 << 10));
        prop_assert!(decoded.is_some());
    }

    #[test]
    fn the_vehicle_loader_survives_hostile_values(
        pick in any::<usize>(),
        value in proptest::option::weighted(0.9, toml_value()),
    ) {
        let text = String::from_utf8(seed("vehicle.toml")).unwrap();
        let mut table: toml::Table = text.parse().unwrap();
        edit_leaf(&mut table, pick, value);
        check_vehicle(&toml::to_string(&table).unwrap());
    }

    #[test]
    fn the_vehicle_loader_survives_mutated_text(
        mutations in proptest::collection::vec(mutation(), 1..6),
    ) {
        let bytes = apply(seed("vehicle.toml"), &mutations);
        check_vehicle(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn the_config_parser_survives_mutated_and_arbitrary_text(
        mutations in proptest::collection::vec(mutation(), 1..6),
        arbitrary in ".{0,400}",
    ) {
        let bytes = apply(seed("pipeline.toml"), &mutations);
        check_config(&String::from_utf8_lossy(&bytes));
        check_config(&arbitrary);
    }
}

/// The committed seeds are the ones cut from the test capture (compared message by message, not
/// byte by byte: the writer's library version is in the file). `HELIWIND_WRITE_CORPUS=1`
/// rewrites them instead.
#[test]
fn the_corpus_is_cut_from_the_test_capture() {
    let (mcap, lines) = cut_seeds();
    if std::env::var_os("HELIWIND_WRITE_CORPUS").is_some() {
        std::fs::write(corpus_path("capture.mcap"), &mcap).unwrap();
        std::fs::write(corpus_path("messages.jsonl"), &lines).unwrap();
    }
    let (cut, _) = read_capture_bytes(&mcap, "cut").unwrap();
    let (committed, _) = read_capture_bytes(&seed("capture.mcap"), "capture.mcap").unwrap();
    assert!(cut.records.len() > 20, "{} records", cut.records.len());
    assert_eq!(
        committed, cut,
        "tests/corpus/capture.mcap is stale: HELIWIND_WRITE_CORPUS=1"
    );
    assert_eq!(
        String::from_utf8(seed("messages.jsonl")).unwrap(),
        lines,
        "tests/corpus/messages.jsonl is stale: HELIWIND_WRITE_CORPUS=1"
    );
}

#[test]
fn the_seeds_are_valid_inputs() {
    let (capture, problem) = read_capture_bytes(&seed("capture.mcap"), "capture.mcap").unwrap();
    assert!(problem.is_none(), "{problem:?}");
    capture.require_raw_inputs("capture.mcap").unwrap();
    Vehicle::from_toml_str(
        &String::from_utf8(seed("vehicle.toml")).unwrap(),
        "vehicle.toml",
    )
    .unwrap();
    parse_document(
        &String::from_utf8(seed("pipeline.toml")).unwrap(),
        "pipeline.toml",
    )
    .unwrap();
    assert_eq!(json_seeds().len(), schemas().len());
}

#[test]
fn the_allocation_counter_sees_an_allocation() {
    let (v, peak) = peak_allocation(|| vec![0u8; 1 << 20]);
    assert_eq!(v.len(), 1 << 20);
    assert!(peak >= 1 << 20, "{peak}");
}

/// Every schema of the topic table is a message type the reader decodes.
#[test]
fn every_schema_of_the_topic_table_is_a_message_type() {
    for schema in schemas() {
        assert!(
            AnyMessage::decode(schema, b"{}").is_some(),
            "{schema} is not decoded"
        );
    }
    assert!(schemas().contains(&Imu::SCHEMA_NAME));
}

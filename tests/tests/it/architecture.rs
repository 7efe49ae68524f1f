//! The architecture holds (docs/architecture.md): which crate may depend on which, and one
//! owner for every topic name — the topic table in `shared/src/topics.rs`.

use std::path::{Path, PathBuf};

use heliwind_shared::topics;
use heliwind_tests::project_root;

/// The workspace members, by directory, from the root manifest.
fn members() -> Vec<PathBuf> {
    let root = project_root();
    let manifest: toml::Table = std::fs::read_to_string(root.join("Cargo.toml"))
        .unwrap()
        .parse()
        .unwrap();
    manifest["workspace"]["members"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| root.join(m.as_str().unwrap()))
        .collect()
}

/// A member's package name and the heliwind crates in one of its dependency tables.
fn heliwind_deps(dir: &Path, table: &str) -> (String, Vec<String>) {
    let manifest: toml::Table = std::fs::read_to_string(dir.join("Cargo.toml"))
        .unwrap()
        .parse()
        .unwrap();
    let name = manifest["package"]["name"].as_str().unwrap().to_owned();
    let deps = manifest
        .get(table)
        .and_then(|t| t.as_table())
        .map(|t| {
            t.keys()
                .filter(|k| k.starts_with("heliwind"))
                .cloned()
                .collect()
        })
        .unwrap_or_default();
    (name, deps)
}

#[test]
fn every_crate_depends_only_on_what_the_architecture_allows() {
    let members = members();
    assert_eq!(members.len(), 13, "{members:?}");
    for dir in &members {
        let (name, deps) = heliwind_deps(dir, "dependencies");
        let allowed: &[&str] = match name.as_str() {
            "heliwind-shared" => &[],
            // The seven service libraries, sim and report: shared only. Services talk over
            // topics.
            "heliwind-sensor-bridge"
            | "heliwind-notch-filter"
            | "heliwind-estimator"
            | "heliwind-wind-stats"
            | "heliwind-logger"
            | "heliwind-downlink"
            | "heliwind-foxglove"
            | "heliwind-sim"
            | "heliwind-report" => &["heliwind-shared"],
            "heliwind-tests" => &["heliwind-shared", "heliwind-sim"],
            // What tests share; never a normal dependency of anything (checked below).
            "heliwind-testkit" => &[],
            // The command may use everything; nothing uses it.
            "heliwind" => continue,
            other => panic!("{other}: a crate docs/architecture.md does not place"),
        };
        for d in &deps {
            assert!(
                allowed.contains(&d.as_str()),
                "{name} depends on {d}: docs/architecture.md allows only {allowed:?}"
            );
        }
        assert!(
            !deps.iter().any(|d| d == "heliwind-testkit"),
            "{name} depends on heliwind-testkit outside its dev-dependencies"
        );
        let (_, dev) = heliwind_deps(dir, "dev-dependencies");
        assert!(
            !deps.iter().chain(&dev).any(|d| d == "heliwind"),
            "{name} depends on the command crate"
        );
    }
}

/// Every `.rs` file under `dir`, recursively.
fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let path = e.path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|x| x == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn no_topic_name_is_written_outside_the_topic_table() {
    let table = project_root().join("shared/src/topics.rs");
    let mut files = Vec::new();
    for dir in members() {
        sources(&dir.join("src"), &mut files);
    }
    assert!(files.len() > 50, "{} sources", files.len());
    let mut names: Vec<String> = topics::ALL
        .iter()
        .map(|s| format!("\"{}\"", s.name))
        .collect();
    names.push(format!("\"{}", topics::HEALTH_PREFIX));
    let mut found = Vec::new();
    for file in files.iter().filter(|f| **f != table) {
        let text = std::fs::read_to_string(file).unwrap();
        // The unit tests at the end of a file may spell a topic out: they check the table.
        let code = text.split("#[cfg(test)]").next().unwrap_or_default();
        for (i, line) in code.lines().enumerate() {
            if let Some(n) = names.iter().find(|n| line.contains(n.as_str())) {
                found.push(format!("{}:{}: {n}", file.display(), i + 1));
            }
        }
    }
    assert!(
        found.is_empty(),
        "topic names outside shared/src/topics.rs (use topics::X.name()):\n{}",
        found.join("\n")
    );
}

#[test]
fn every_service_main_is_an_adapter_of_at_most_80_lines() {
    // Parse, load the configuration, build the stage, open the ports, run: the rest lives in
    // the service's library (testable) or in the runtime (shared/src/service.rs).
    let mut mains = Vec::new();
    for dir in members()
        .iter()
        .filter(|d| d.parent().is_some_and(|p| p.ends_with("services")))
    {
        let main = dir.join("src/main.rs");
        let lines = std::fs::read_to_string(&main).unwrap().lines().count();
        mains.push((main, lines));
    }
    assert_eq!(mains.len(), topics::SERVICES.len(), "{mains:?}");
    let long: Vec<_> = mains.iter().filter(|(_, n)| *n > 80).collect();
    assert!(long.is_empty(), "service mains over 80 lines: {long:?}");
}

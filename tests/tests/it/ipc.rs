//! Two real processes exchange every message type through `heliwind_shared::ipc`, woken by
//! events, in an isolated namespace; and a SIGKILLed publisher is replaced without restarting
//! the subscriber.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use heliwind_tests::{Proc, unique_namespace};

fn probe() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_ipc_probe"))
}

fn parse(lines: &[String]) -> BTreeMap<String, Vec<(u64, u64)>> {
    let mut out: BTreeMap<String, Vec<(u64, u64)>> = BTreeMap::new();
    for l in lines {
        let mut it = l.split_whitespace();
        if let (Some(topic), Some(t), Some(seq)) = (it.next(), it.next(), it.next()) {
            out.entry(topic.to_owned())
                .or_default()
                .push((t.parse().unwrap(), seq.parse().unwrap()));
        }
    }
    out
}

#[test]
fn every_message_type_crosses_processes_in_order() {
    let ns = unique_namespace("xchg");
    let mut sub = Proc::start(&probe(), &["sub", &ns, "200"]).unwrap();
    let mut publisher = Proc::start(&probe(), &["pub", &ns, "200", "200"]).unwrap();
    assert_eq!(publisher.wait_timeout(Duration::from_secs(30)), Ok(Some(0)));
    let lines = sub.collect_until(Duration::from_secs(20), |l| l.len() >= 13 * 200);
    assert_eq!(sub.wait_timeout(Duration::from_secs(10)), Ok(Some(0)));
    let by_topic = parse(&lines);
    assert_eq!(by_topic.len(), 13, "{:?}", by_topic.keys());
    for (topic, samples) in &by_topic {
        assert_eq!(samples.len(), 200, "{topic}");
        for (i, (t, seq)) in samples.iter().enumerate() {
            assert_eq!(
                (*t, *seq),
                (1000 + i as u64, i as u64),
                "{topic} sample {i}"
            );
        }
    }
}

#[test]
fn a_subscriber_survives_a_killed_publisher_and_hears_its_successor() {
    let ns = unique_namespace("kill");
    // The subscriber waits for 1500 samples per topic; the first publisher is killed long
    // before it could send them, the second sends them all.
    let mut sub = Proc::start(&probe(), &["sub", &ns, "1500"]).unwrap();
    let first = Proc::start(&probe(), &["pub", &ns, "100000", "2000"]).unwrap();
    let early = sub.collect_until(Duration::from_secs(20), |l| l.len() >= 13 * 20);
    assert!(
        early.len() >= 13 * 20,
        "first publisher delivered {} samples",
        early.len()
    );
    first.signal(libc::SIGKILL);
    drop(first);
    let mut second = Proc::start(&probe(), &["pub", &ns, "1500", "200"]).unwrap();
    let late = sub.collect_until(Duration::from_secs(30), |l| l.len() >= 13 * 1500);
    assert_eq!(second.wait_timeout(Duration::from_secs(30)), Ok(Some(0)));
    assert_eq!(sub.wait_timeout(Duration::from_secs(10)), Ok(Some(0)));
    let by_topic = parse(&late);
    for (topic, samples) in &by_topic {
        // The successor numbers from 0 again: the subscriber saw it without being restarted.
        assert!(
            samples.iter().any(|(_, seq)| *seq == 0),
            "{topic}: no sample of the new publisher"
        );
        let last = samples.last().unwrap();
        assert_eq!(last.1, 1499, "{topic}");
    }
}

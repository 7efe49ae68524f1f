//! `heliwind record`: the live view's stream, written on the watching side as a contract log.
//!
//! A ground station that watches a pipeline over the network (`heliwind run --live`) keeps what
//! it saw: every channel with a heliwind schema is subscribed and each message is written as
//! the contract's message on its topic (`log_time` = `t_ns`; `publish_time` = the server's
//! stamp, its realtime clock). `heliwind report` reads the file like any log. Messages the live
//! view dropped for a slow connection show as gaps in a topic's `seq` and make the command fail
//! after the file is complete, as does a message that does not decode.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use heliwind_shared::capture::{AnyMessage, CaptureWriter};
use heliwind_shared::cli::{BadInput, check_output_file};
use heliwind_shared::ipc;
use heliwind_shared::live::{Event, LiveClient};

/// `heliwind record`.
#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    /// The live view to watch (`heliwind run --live PORT` serves `ws://HOST:PORT`).
    #[arg(default_value = "ws://127.0.0.1:8765")]
    pub url: String,
    /// Where to write the log.
    #[arg(long)]
    pub out: PathBuf,
    /// Stop after this many seconds (without it: at Ctrl-C, SIGTERM or when the server closes).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Record only this topic (repeat for more; every topic with a heliwind schema when absent).
    #[arg(long = "topic", value_name = "TOPIC")]
    pub topics: Vec<String>,
    /// How long to keep trying to connect (s).
    #[arg(long, default_value_t = 10.0)]
    pub connect_timeout: f64,
}

/// What one topic brought.
#[derive(Debug, Default)]
struct Tally {
    written: u64,
    /// Messages missing between two received ones (gaps in `seq`).
    missed: u64,
    undecodable: u64,
    last_seq: Option<u64>,
}

pub fn record(a: RecordArgs) -> anyhow::Result<()> {
    check_output_file(&a.out)?;
    let seconds = |name: &str, s: f64| {
        if s.is_finite() && s > 0.0 {
            Ok(Duration::from_secs_f64(s))
        } else {
            Err(BadInput(format!("--{name} must be positive, got {s}")))
        }
    };
    let stop_after = a.seconds.map(|s| seconds("seconds", s)).transpose()?;
    let connect_for = seconds("connect-timeout", a.connect_timeout)?;
    ipc::signals::install().context("installing the signal handler")?;
    ipc::signals::started();

    let mut client = LiveClient::connect(&a.url, Instant::now() + connect_for)?;
    let started = Instant::now();
    let mut writer = CaptureWriter::create(&a.out)?;
    writer.metadata(
        "heliwind.record",
        BTreeMap::from([
            ("source".to_owned(), a.url.clone()),
            ("version".to_owned(), env!("CARGO_PKG_VERSION").to_owned()),
            ("started_utc_ns".to_owned(), ipc::realtime_ns().to_string()),
        ]),
    )?;
    let mut tallies: BTreeMap<String, Tally> = BTreeMap::new();
    let mut last_flush = Instant::now();
    let closed = loop {
        if ipc::signals::stop_requested() || stop_after.is_some_and(|d| started.elapsed() >= d) {
            break false;
        }
        match client.poll()? {
            None => {}
            Some(Event::Closed) => break true,
            Some(Event::Advertised(channels)) => {
                let wanted: Vec<u32> = channels
                    .iter()
                    .filter(|c| a.topics.is_empty() || a.topics.contains(&c.topic))
                    .filter(|c| {
                        let known = c.encoding == "json"
                            && AnyMessage::schema_json(&c.schema_name).is_some();
                        if !known {
                            tracing::warn!(
                                "not recording {}: schema {} ({}) is not a heliwind schema",
                                c.topic,
                                c.schema_name,
                                c.encoding
                            );
                        }
                        known
                    })
                    .map(|c| c.id)
                    .collect();
                if !wanted.is_empty() {
                    client.subscribe(&wanted)?;
                }
            }
            Some(Event::Message {
                channel,
                log_time_ns,
                payload,
            }) => {
                let Some(channel) = client.channel(channel) else {
                    anyhow::bail!(
                        "{}: a message on channel {channel}, never advertised",
                        a.url
                    );
                };
                let tally = tallies.entry(channel.topic.clone()).or_default();
                match AnyMessage::decode(&channel.schema_name, &payload) {
                    Some(Ok(message)) => {
                        let seq = message.seq();
                        if let Some(last) = tally.last_seq {
                            tally.missed += seq.saturating_sub(last + 1);
                        }
                        tally.last_seq = Some(seq);
                        message.write_to(&mut writer, &channel.topic, log_time_ns)?;
                        tally.written += 1;
                    }
                    Some(Err(e)) => {
                        tracing::error!("{} on {}: {e}", channel.schema_name, channel.topic);
                        tally.undecodable += 1;
                    }
                    None => anyhow::bail!(
                        "{}: {} came with schema {}, which is not a heliwind schema",
                        a.url,
                        channel.topic,
                        channel.schema_name
                    ),
                }
            }
        }
        // A closed chunk survives a crash of the recorder.
        if last_flush.elapsed() >= Duration::from_secs(1) {
            writer.flush()?;
            last_flush = Instant::now();
        }
    };
    writer.finish()?;

    let written: u64 = tallies.values().map(|t| t.written).sum();
    let why = if closed {
        "the server closed"
    } else {
        "stopped"
    };
    println!(
        "recorded {written} messages on {} topics from {} into {} ({why}, {:.1} s)",
        tallies.len(),
        a.url,
        a.out.display(),
        started.elapsed().as_secs_f64()
    );
    for (topic, t) in &tallies {
        println!("  {topic:<24} {:>8}", t.written);
    }
    let lost: Vec<String> = tallies
        .iter()
        .filter(|(_, t)| t.missed + t.undecodable > 0)
        .map(|(topic, t)| {
            format!(
                "{topic}: {} missing from the stream, {} undecodable",
                t.missed, t.undecodable
            )
        })
        .collect();
    if !lost.is_empty() {
        anyhow::bail!(
            "{} is complete but lacks messages the live view published: {}",
            a.out.display(),
            lost.join("; ")
        );
    }
    if written == 0 {
        anyhow::bail!("{}: no message arrived from {}", a.out.display(), a.url);
    }
    Ok(())
}

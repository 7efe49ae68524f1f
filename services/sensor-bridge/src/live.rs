//! `--mavlink`: the live source. A reader thread blocks on the link and hands each decoded
//! message through a bounded queue to the main loop, which maps it ([`Mapper`]), validates it
//! and publishes it; the main loop also says when the link goes silent, sends a HEARTBEAT once a
//! second (a `udpout`/`tcp` peer learns where to send from it) and publishes health.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError, SyncSender};
use std::time::{Duration, Instant};

use anyhow::{Context as _, bail};
use heliwind_shared::capture::AnyMessage;
use heliwind_shared::cli::ServiceArgs;
use heliwind_shared::ipc;
use heliwind_shared::messages::health_status;
use heliwind_shared::service::Service;
use heliwind_shared::vehicle::Vehicle;
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::error::MessageReadError;
use mavlink::{MavConnection, MavHeader};

use crate::mavlink::{LinkStats, Mapper, Reorder};
use crate::outlet::Outlet;
use crate::ports::Ports;
use crate::source::{self, REPUBLISHED};

/// Messages in flight between the reader thread and the main loop (seconds of a fast link).
const QUEUE: usize = 4096;
/// This component's identity on the link: an onboard computer of system 1.
const SYSTEM_ID: u8 = 1;
const COMPONENT_ID: u8 = 191;

/// What the reader thread hands over. The queue's slots are allocated once, each the size of
/// the largest message: boxing the message would allocate per packet.
#[allow(clippy::large_enum_variant)]
enum Received {
    Message(MavHeader, MavMessage),
    /// A frame that did not decode (bad checksum, unknown message, truncated).
    Undecodable,
    /// The link failed for good (a TCP peer that closed, a serial device that went away).
    Failed(String),
}

type Link = Arc<mavlink::Connection<MavMessage>>;

/// What the live source needs to know.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// The link: `udpin:ADDR:PORT`, `udpout:HOST:PORT`, `tcp:HOST:PORT`, `tcpin:ADDR:PORT`,
    /// `serial:DEVICE:BAUD`.
    pub connection: String,
    /// The vehicle file (its `[mavlink]` table, its air density); the built-in R-50 without.
    pub vehicle: Option<PathBuf>,
    /// The link is reported silent after this long without a packet.
    pub silence: Duration,
    /// Each sample is held this long (vehicle time) to put late ones back in order, ns.
    pub reorder_ns: u64,
    /// Position of the INS velocity reference point relative to the CG, body FRD, m.
    pub ins_offset_m: [f64; 3],
}

/// Reads the autopilot's MAVLink stream into the pipeline until SIGTERM/SIGINT, as
/// sensor-bridge of `service_args`' namespace; returns the run summary (JSON): the link's
/// counts, what was published and rejected.
///
/// # Errors
/// A bad vehicle file or connection, a link that cannot be opened or fails for good, IPC.
pub fn run(opts: &LiveOptions, service_args: &ServiceArgs) -> anyhow::Result<serde_json::Value> {
    let connection = opts.connection.as_str();
    let vehicle = Vehicle::load_or_default(opts.vehicle.as_deref())?;
    let offset = opts.ins_offset_m;
    if vehicle.mavlink.is_none() {
        tracing::warn!(
            "the vehicle file has no [mavlink] table: no controls are taken from MAVLink (/fcs/controls must come from another publisher)"
        );
    }
    let address = heliwind_shared::mavlink::connection_address("--mavlink", connection)?;
    let link: Link = Arc::new(
        mavlink::connect::<MavMessage>(&address)
            .with_context(|| format!("opening the MAVLink link {connection}"))?,
    );
    let mut service = Service::open("sensor-bridge", service_args)?;
    let ports = Ports::open(service.ctx())?;
    ipc::signals::started();
    let (tx, rx) = mpsc::sync_channel(QUEUE);
    let overflowed = Arc::new(AtomicU64::new(0));
    spawn_reader(Arc::clone(&link), tx, Arc::clone(&overflowed))?;
    tracing::info!(%connection, "reading the autopilot's MAVLink stream");

    let mut mapper = Mapper::new(vehicle.mavlink.clone(), vehicle.air_density_kgpm3);
    let mut reorder = Reorder::new(opts.reorder_ns);
    let mut outlet = Outlet::new(ports);
    let silence = opts.silence;
    // With no packet for four hold spans (at least 100 ms), what is held goes out: the link
    // paused. Shorter, a scheduling hiccup of the sender would let a late sample out of order.
    let hold = Duration::from_nanos(4 * opts.reorder_ns).max(Duration::from_millis(100));
    let mut last_packet = Instant::now();
    // Silent until the first packet: said in health from the start, logged once after the
    // silence limit, but not counted as a silence of the link.
    let mut silent = true;
    let mut heard = false;
    let mut waited = false;
    let mut silences = 0u64;
    outlet.counters.status |= health_status::LINK_SILENT;
    let mut next_heartbeat = Instant::now();
    let started = Instant::now();
    while !ipc::signals::stop_requested() {
        let received = match rx.recv_timeout(Duration::from_millis(5)) {
            Ok(r) => Some(r),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => bail!("the MAVLink reader stopped"),
        };
        match received {
            Some(Received::Message(header, message)) => {
                last_packet = Instant::now();
                if silent {
                    silent = false;
                    outlet.counters.status &= !health_status::LINK_SILENT;
                    if heard {
                        tracing::info!(%connection, "the MAVLink link is back");
                    } else {
                        tracing::info!(%connection, "the first MAVLink packet arrived");
                    }
                    heard = true;
                    *service.counters() = outlet.counters;
                    service.publish_health()?;
                }
                if let Some(mut sample) = mapper.on_message(&header, &message) {
                    if let AnyMessage::Ins(ins) = &mut sample.message {
                        source::correct_ins_lever_arm(ins, mapper.gyro_radps(), offset);
                    }
                    if let Some(oldest) = reorder.push(sample) {
                        outlet.publish(&oldest)?;
                    }
                }
                while let Some(sample) = reorder.pop_ready() {
                    outlet.publish(&sample)?;
                }
            }
            Some(Received::Undecodable) => mapper.undecodable(),
            Some(Received::Failed(why)) => bail!("the MAVLink link {connection} failed: {why}"),
            None => {}
        }
        if last_packet.elapsed() >= hold {
            while let Some(sample) = reorder.pop_any() {
                outlet.publish(&sample)?;
            }
        }
        if !silent && last_packet.elapsed() >= silence {
            silent = true;
            silences += 1;
            outlet.counters.status |= health_status::LINK_SILENT;
            tracing::warn!(%connection, silent_ms = silence.as_millis() as u64, "the MAVLink link is silent");
            *service.counters() = outlet.counters;
            service.publish_health()?;
        }
        if !heard && !waited && started.elapsed() >= silence {
            waited = true;
            tracing::info!(%connection, "no MAVLink packet yet: waiting for the autopilot");
        }
        let stats = mapper.stats();
        outlet.counters.received = stats.packets;
        outlet.counters.dropped = stats.lost;
        if Instant::now() >= next_heartbeat {
            next_heartbeat += Duration::from_secs(1);
            send_heartbeat(&link);
        }
        *service.counters() = outlet.counters;
        service.tick()?;
    }
    while let Some(sample) = reorder.pop_any() {
        outlet.publish(&sample)?;
    }
    *service.counters() = outlet.counters;
    service.finish()?;
    let stats = mapper.stats();
    let mut summary = summary(
        connection,
        &stats,
        outlet.published(),
        outlet.rejected(),
        silences,
        started,
    );
    summary["queue_overflow"] = overflowed.load(Ordering::Relaxed).into();
    Ok(summary)
}

fn summary(
    connection: &str,
    stats: &LinkStats,
    published: &[u64],
    rejected: &BTreeMap<(&'static str, &'static str), u64>,
    silences: u64,
    started: Instant,
) -> serde_json::Value {
    serde_json::json!({
        "mavlink": connection,
        "packets": stats.packets,
        "lost": stats.lost,
        "duplicated": stats.duplicated,
        "reordered": stats.reordered,
        "clock_resets": stats.clock_resets,
        "ignored": stats.ignored,
        "ins_unpaired": stats.ins_unpaired,
        "undecodable": stats.undecodable,
        "silences": silences,
        "published": REPUBLISHED.iter().zip(published).filter(|(_, n)| **n > 0).map(|(t, n)| (t.to_string(), *n)).collect::<BTreeMap<_, _>>(),
        "published_total": published.iter().sum::<u64>(),
        "rejected": rejected.iter().map(|((t, r), n)| (format!("{t}:{r}"), *n)).collect::<BTreeMap<_, _>>(),
        "rejected_total": rejected.values().sum::<u64>(),
        "wall_s": started.elapsed().as_secs_f64(),
    })
}

fn send_heartbeat(link: &Link) {
    let header = MavHeader {
        system_id: u32::from(SYSTEM_ID),
        component_id: COMPONENT_ID,
        sequence: 0,
    };
    let heartbeat = heliwind_shared::mavlink::heartbeat();
    // Before a udpin peer has sent anything there is nowhere to send: nothing is lost.
    if let Err(e) = link.send(&header, &heartbeat) {
        tracing::debug!("heartbeat not sent: {e}");
    }
}

/// The reader thread: decodes frames as they come and hands them over; a full queue (the main
/// loop stalled for seconds) drops the message, which the sequence check counts lost.
fn spawn_reader(
    link: Link,
    tx: SyncSender<Received>,
    overflowed: Arc<AtomicU64>,
) -> anyhow::Result<()> {
    std::thread::Builder::new()
        .name("mavlink-reader".into())
        .spawn(move || {
            loop {
                let received = match link.recv() {
                    Ok((header, message)) => Received::Message(header, message),
                    Err(MessageReadError::Io(e)) => match e.kind() {
                        std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::Interrupted => continue,
                        // A udpout peer that is not (yet) listening answers with ICMP.
                        std::io::ErrorKind::ConnectionRefused => {
                            std::thread::sleep(Duration::from_millis(100));
                            continue;
                        }
                        _ => Received::Failed(e.to_string()),
                    },
                    Err(_) => Received::Undecodable,
                };
                if let Received::Failed(_) = received {
                    let _ = tx.send(received);
                    return;
                }
                match tx.try_send(received) {
                    Ok(()) => {}
                    Err(mpsc::TrySendError::Full(_)) => {
                        overflowed.fetch_add(1, Ordering::Relaxed);
                    }
                    Err(mpsc::TrySendError::Disconnected(_)) => return,
                }
            }
        })
        .context("starting the MAVLink reader thread")?;
    Ok(())
}

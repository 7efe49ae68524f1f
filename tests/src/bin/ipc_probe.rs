//! Test helper process for the IPC tests: publishes or subscribes every message type of the
//! contract through `heliwind_shared::ipc`, in a namespace given on the command line.
//!
//! `ipc_probe pub NS COUNT [PERIOD_US]` waits for a subscriber on every topic, then publishes COUNT
//! samples of each type (seq-like values in `t_ns`), one round every PERIOD_US.
//! `ipc_probe sub NS COUNT` prints one line `topic t_ns seq` per received sample and exits when
//! every topic has delivered a sample with `seq` COUNT-1 (or after 20 s, with status 1).

use std::process::ExitCode;
use std::time::{Duration, Instant};

use heliwind_shared::ipc::{self, Context, Flow, Wake};
use heliwind_shared::messages::*;
use heliwind_shared::topics;

macro_rules! with_topics {
    ($m:ident) => {
        $m!(
            topics::SENSORS_IMU,
            topics::SENSORS_INS,
            topics::SENSORS_AIR,
            topics::FCS_CONTROLS,
            topics::REFERENCE_ANEMOMETER,
            topics::TRUTH_WIND,
            topics::TRUTH_STATE,
            topics::ESTIMATE_WIND,
            topics::ESTIMATE_STATE,
            topics::WIND_REPORT,
            topics::HEALTH_ESTIMATOR,
            topics::SENSORS_ROTOR,
            topics::PROGRESS_ESTIMATOR
        )
    };
}

fn main() -> ExitCode {
    heliwind_shared::cli::init_telemetry("warn");
    ipc::signals::started();
    if ipc::signals::install().is_err() {
        return ExitCode::from(1);
    }
    let args: Vec<String> = std::env::args().collect();
    let (Some(mode), Some(ns), Some(count)) = (args.get(1), args.get(2), args.get(3)) else {
        eprintln!("usage: ipc_probe pub|sub NS COUNT [PERIOD_US]");
        return ExitCode::from(2);
    };
    let Ok(count) = count.parse::<u64>() else {
        return ExitCode::from(2);
    };
    let period = Duration::from_micros(args.get(4).and_then(|p| p.parse().ok()).unwrap_or(0));
    let result = match mode.as_str() {
        "pub" => publish(ns, count, period),
        "sub" => subscribe(ns, count),
        _ => Err("unknown mode".to_string()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ipc_probe: {e}");
            ExitCode::from(1)
        }
    }
}

fn publish(ns: &str, count: u64, period: Duration) -> Result<(), String> {
    let ctx = Context::new("ipc-probe-pub", ns, None).map_err(|e| e.to_string())?;
    macro_rules! open { ($($t:expr),*) => { ( $( ctx.publisher($t).map_err(|e| e.to_string())?, )* ) }; }
    let ports = with_topics!(open);
    let deadline = Instant::now() + Duration::from_secs(10);
    macro_rules! ready { ($($i:tt),*) => { $( ports.$i.subscribers() > 0 && )* true }; }
    while !ready!(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12) {
        if Instant::now() > deadline {
            return Err("no subscriber appeared".into());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    for i in 0..count {
        if ipc::signals::stop_requested() {
            break;
        }
        let t_ns = 1_000 + i;
        macro_rules! send { ($($i:tt),*) => { $( {
            let mut m = Default::default();
            set_t(&mut m, t_ns);
            ports.$i.publish(m).map_err(|e| e.to_string())?;
        } )* }; }
        send!(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12);
        if !period.is_zero() {
            std::thread::sleep(period);
        }
    }
    Ok(())
}

fn set_t<T: Message>(m: &mut T, t_ns: u64) {
    // Round-trip through JSON so that every type gets its t_ns without per-type code.
    let mut v = serde_json::to_value(*m).unwrap_or_default();
    v["t_ns"] = t_ns.into();
    if let Ok(x) = serde_json::from_value::<T>(v) {
        *m = x;
    }
}

fn subscribe(ns: &str, count: u64) -> Result<(), String> {
    let ctx = Context::new("ipc-probe-sub", ns, None).map_err(|e| e.to_string())?;
    macro_rules! open { ($($t:expr),*) => { ( $( ctx.subscriber($t, true).map_err(|e| e.to_string())?, )* ) }; }
    let subs = with_topics!(open);
    macro_rules! listeners { ($($i:tt),*) => { [ $( subs.$i.listener().ok_or("no listener")?, )* ] }; }
    let listeners = listeners!(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12);
    // Done when every topic has delivered the sample numbered COUNT-1 (of some publisher).
    let mut got = [false; 13];
    let started = Instant::now();
    let result: Result<(), ipc::IpcError> =
        ipc::event_loop(&listeners, Duration::from_millis(100), |wake| {
            macro_rules! drain { ($($i:tt),*) => { $(
            while let Some(m) = subs.$i.receive()? {
                println!("{} {} {}", subs.$i.topic().name(), m.t_ns(), m.seq());
                got[$i] |= m.seq() + 1 >= count;
            }
        )* }; }
            drain!(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12);
            if got.iter().all(|g| *g) {
                return Ok(Flow::Stop);
            }
            if wake == Wake::Tick && started.elapsed() > Duration::from_secs(20) {
                return Err(ipc::IpcError::Wait("timed out".into()));
            }
            Ok(Flow::Continue)
        });
    result.map_err(|e| e.to_string())
}

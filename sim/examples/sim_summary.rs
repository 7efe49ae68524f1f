//! Runs a scenario in memory and prints its summary and how long it took:
//! `cargo run --release -p heliwind-sim --example sim_summary -- paper-closed [seed] [minutes|-] [out.mcap]`
//! (with `out.mcap` it writes the capture and times that instead).

use std::time::Instant;

use heliwind_shared::vehicle::Vehicle;
use heliwind_sim::{Scenario, simulate, write_capture};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "paper-closed".into());
    let seed: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(1);
    let scenario = Scenario::by_name(&name).ok_or("unknown scenario")?;
    let duration = args
        .next()
        .filter(|m| m != "-")
        .map(|m| m.parse::<f64>().map(|m| m * 60.0))
        .transpose()?
        .unwrap_or(scenario.duration_s);
    let out = args.next();
    let vehicle = Vehicle::default_r50()?;
    let start = Instant::now();
    let summary = match &out {
        Some(path) => write_capture(&scenario, &vehicle, seed, duration, path.as_ref())?,
        None => simulate(&scenario, &vehicle, seed, duration, &mut |_| {})?,
    };
    let n: u64 = summary.messages.values().sum();
    println!("{summary:#?}");
    println!(
        "{n} messages in {:.2} s{}",
        start.elapsed().as_secs_f64(),
        out.map(|p| format!(" → {p}")).unwrap_or_default()
    );
    Ok(())
}

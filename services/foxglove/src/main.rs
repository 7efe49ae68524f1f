//! `heliwind-foxglove`: the pipeline live in Foxglove (WebSocket, `ws://HOST:PORT`).

use std::process::ExitCode;

use anyhow::Context as _;
use clap::Parser;
use heliwind_foxglove::{DEFAULT_PORT, LiveView};
use heliwind_shared::cli::ServiceArgs;
use heliwind_shared::ipc::realtime_ns;
use heliwind_shared::service::{self, Service};
use heliwind_shared::taps::Taps;

/// Serves every topic of the pipeline to Foxglove, live.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
    /// Address to listen on (loopback by default; `0.0.0.0` serves the network, unencrypted
    /// and without authentication).
    #[arg(long, default_value = "127.0.0.1")]
    host: String,
    /// Port to listen on (0: any free one, said in the log).
    #[arg(long, default_value_t = DEFAULT_PORT)]
    port: u16,
}

fn main() -> ExitCode {
    let args = Args::parse();
    service::main(&args.service, || run(&args))
}

fn run(args: &Args) -> anyhow::Result<()> {
    let mut service = Service::open("foxglove", &args.service)?;
    let taps = Taps::open(service.ctx())?;
    let mut view = LiveView::open()?;
    let server = foxglove::WebSocketServer::new()
        .name("heliwind")
        .bind(&args.host, args.port)
        .start_blocking()
        .with_context(|| format!("serving on {}:{}", args.host, args.port))?;
    tracing::info!(
        "live view on ws://{}:{} (Foxglove: Open connection, Foxglove WebSocket)",
        args.host,
        server.port()
    );

    let mut received = 0;
    service.run(taps.listeners().into_iter().map(Some), |pass| {
        received += taps.drain(|topic, message| {
            view.forward(topic, &message, realtime_ns());
        })?;
        let counters = pass.counters();
        counters.received = received;
        counters.published = view.forwarded();
        counters.dropped = taps.dropped();
        Ok(())
    })?;
    server.stop().wait_blocking();
    Ok(())
}

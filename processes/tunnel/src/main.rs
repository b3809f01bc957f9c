//! `tunnel`: this host's end of a run split across two hosts (see the library).

use std::process::ExitCode;

use clap::Parser;
use tunnel::config::TunnelConfig;

#[derive(Debug, Parser)]
#[command(
    about = "Join this host's latent-flight bus to another host's over iceoryx2's Zenoh link"
)]
struct Cli {
    #[command(flatten)]
    process: runtime::ProcessArgs,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    runtime::process_main(|| -> anyhow::Result<ExitCode> {
        // The tunnel measures the other side's clock; it cannot wait for its own measurement.
        let ctx = cli.process.start_on_host_clock("tunnel")?;
        let cfg: TunnelConfig = ctx.mission.section("tunnel")?;
        let follows = ctx.clock.follows_tunnel();
        let invalid =
            |(key, why): (String, String)| ctx.mission.invalid(&format!("tunnel.{key}"), why);
        cfg.check().map_err(invalid)?;
        let crossing = cfg.crossing(follows).map_err(invalid)?;
        let file = cfg.zenoh_config.as_ref().map(|p| ctx.mission.resolve(p));
        let zenoh = tunnel::zenoh_config::zenoh_config(&cfg, file.as_deref())?;
        let link = tunnel::run::open_link(&cfg, zenoh, &ctx.bus, crossing.clone())?;
        tunnel::run::run(&cfg, &ctx, link, &crossing, follows)
    })
}

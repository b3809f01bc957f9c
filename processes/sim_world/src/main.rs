//! `sim_world`: the simulated camera and drone as one process. It publishes
//! `PayloadObservation`, `DroneTelemetry` and `SimGroundTruth` and flies the simulated drone
//! from `VelocityCommand`s, on the wall clock or in lockstep with the planner (`[clock] mode`).

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use sim_world::{collect, collect_quad, config, run};

#[derive(Debug, Parser)]
#[command(about = "Simulated camera and drone for the latent-flight pipeline")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    process: runtime::ProcessArgs,
    /// Seconds to fly, replacing `[sim_world] duration_s`.
    #[arg(long)]
    duration_s: Option<f64>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Fly smoothed random commands in lockstep and write a dataset per string length.
    Collect(collect::CollectArgs),
    /// Fly the 12-D quadcopter with random set-points and write a dataset per payload mass
    /// (the report's mass experiment).
    CollectQuad(collect_quad::CollectQuadArgs),
    /// The rig on its stand, for rehearsing `preflight` without a drone: the emulated Tello
    /// answers on the ground, and until a take-off the rendered camera shows the payload
    /// hanging at the start pose (link mode with `camera = "pixels"`).
    Stand,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    runtime::process_main(|| -> anyhow::Result<ExitCode> {
        let (mission, bus_cfg) = cli.process.load()?;
        let mut cfg = config::SimWorldConfig::from_mission(&mission)?;
        if let Some(d) = cli.duration_s {
            cfg.duration_s = d;
        }
        let mut clock = mission.clock()?;
        if let Some(mode) = cli.process.clock {
            clock.mode = mode;
        }
        let seed = mission.launch()?.seed;
        if let Some(Command::Collect(args)) = &cli.command {
            let seed = args.output.seed.unwrap_or(seed);
            for d in collect::collect(args, &cfg, &clock, &mission, seed)? {
                println!(
                    "wrote {}: {} transitions, payload untracked at {} ticks",
                    d.path.display(),
                    d.transitions,
                    d.untracked
                );
            }
            return Ok(ExitCode::SUCCESS);
        }
        if let Some(Command::CollectQuad(args)) = &cli.command {
            let seed = args.output.seed.unwrap_or(seed);
            for d in collect_quad::collect_quad(args, &mission, seed)? {
                println!("wrote {}: {} transitions", d.path.display(), d.transitions);
            }
            return Ok(ExitCode::SUCCESS);
        }
        if let Some(Command::Stand) = &cli.command {
            if cfg.link.is_none() || cfg.camera != sim_world::camera_out::CameraMode::Pixels {
                anyhow::bail!(
                    "sim_world stand needs the emulated Tello and rendered frames: \
                     [sim_world.link] and camera = \"pixels\" (config/sim_rig.toml)"
                );
            }
            cfg.stand = true;
        }
        let ctx = cli.process.start("sim_world")?;
        let code = run::run(&cfg, &ctx)?;
        if cfg.stand {
            // The stand runs without a run's logger, which would close the domain last:
            // close it here, so a rehearsal leaves nothing behind (not while a preflight
            // still has it open).
            drop(ctx);
            runtime::log_forward::stop_forwarding();
            if let Ok(runtime::DomainClose::InUse(alive)) = runtime::close_domain(&bus_cfg) {
                tracing::info!(?alive, "other processes still on the bus; domain left open");
            }
        }
        Ok(code)
    })
}

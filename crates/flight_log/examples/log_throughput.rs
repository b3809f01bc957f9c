//! How fast the logger's write path goes: wire message → JSON → mcap (zstd chunks), in one
//! thread, the mix of a real run (per second: 30 observations, 10 telemetry, 4 each of
//! command, latent, diagnostics, waypoints and ground truth, a few health reports).
//!
//! `cargo run --release -p flight_log --example log_throughput [-- --messages N]`
//!
//! Prints a table and, last, `BENCH log_throughput msgs_per_s=… mb_per_s=… bytes_per_msg=…`.

use std::time::Instant;

use flight_log::LogWriter;
use shared_types::topics::*;
use shared_types::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut messages: u64 = 200_000;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--messages" => {
                messages = args.next().ok_or("--messages needs a count")?.parse()?;
            }
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let dir = std::env::temp_dir().join(format!("lf_log_throughput_{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let path = dir.join("bench.mcap");

    let mut log = LogWriter::create(&path, 3)?;
    let channels = Channels::add(&mut log)?;
    let start = Instant::now();
    let mut written = 0u64;
    let mut k = 0u64;
    while written < messages {
        written += channels.write_slice(&mut log, k)?;
        if k.is_multiple_of(30_000) {
            log.flush()?;
        }
        k += 1;
    }
    log.finish()?;
    let secs = start.elapsed().as_secs_f64();
    let bytes = std::fs::metadata(&path)?.len();
    std::fs::remove_dir_all(&dir)?;

    let rate = written as f64 / secs;
    println!(
        "log_throughput: {written} messages of a real run's topic mix, one thread, zstd level 3"
    );
    println!("{:<22} {:>14}", "stat", "value");
    println!("{:<22} {:>14.0}", "messages/s", rate);
    println!("{:<22} {:>14.2}", "file MB/s", bytes as f64 / 1e6 / secs);
    println!(
        "{:<22} {:>14.1}",
        "bytes/message (file)",
        bytes as f64 / written as f64
    );
    println!("{:<22} {:>14.0}", "x a real run's rate", rate / 66.0);
    println!(
        "BENCH log_throughput msgs_per_s={rate:.0} mb_per_s={:.2} bytes_per_msg={:.1}",
        bytes as f64 / 1e6 / secs,
        bytes as f64 / written as f64
    );
    Ok(())
}

/// The channels of a real run's topics.
struct Channels {
    obs: flight_log::ChannelId,
    tel: flight_log::ChannelId,
    cmd: flight_log::ChannelId,
    lat: flight_log::ChannelId,
    plan: flight_log::ChannelId,
    wp: flight_log::ChannelId,
    gt: flight_log::ChannelId,
    health: flight_log::ChannelId,
}

impl Channels {
    fn add(log: &mut LogWriter) -> Result<Self, flight_log::LogError> {
        Ok(Self {
            obs: log.add_topic::<PayloadObservation>(&PAYLOAD_OBSERVATION.info)?,
            tel: log.add_topic::<DroneTelemetry>(&DRONE_TELEMETRY.info)?,
            cmd: log.add_topic::<VelocityCommand>(&VELOCITY_COMMAND.info)?,
            lat: log.add_topic::<LatentEstimate>(&LATENT_ESTIMATE.info)?,
            plan: log.add_topic::<PlanDiagnostics>(&PLAN_DIAGNOSTICS.info)?,
            wp: log.add_topic::<Waypoints>(&WAYPOINTS.info)?,
            gt: log.add_topic::<SimGroundTruth>(&SIM_GROUND_TRUTH.info)?,
            health: log.add_topic::<Health>(&HEALTH.info)?,
        })
    }

    /// Slice `k` (1/30 s) of a run: an observation, and the slower topics in their share;
    /// the messages written.
    fn write_slice(&self, log: &mut LogWriter, k: u64) -> Result<u64, flight_log::LogError> {
        let t = k * 33_333_333;
        let mut written = 0;
        let mut obs = PayloadObservation {
            u_px: 320.0 + (k % 100) as f32 * 0.37,
            v_px: 240.0 - (k % 77) as f32 * 0.21,
            area_px: 350.0 + (k % 13) as f32,
            track_state: 2,
            frame_seq: k,
            ..Default::default()
        };
        obs.header = Header {
            step: k / 7,
            stamp_ns: t,
            seq: k,
        };
        log.write(self.obs, &obs, t)?;
        written += 1;
        if k.is_multiple_of(3) {
            let mut m = DroneTelemetry {
                battery_pct: 80.0,
                height_m: 1.2,
                ..Default::default()
            };
            m.header.stamp_ns = t;
            log.write(self.tel, &m, t)?;
            written += 1;
        }
        if k.is_multiple_of(7) {
            self.write_tick(log, t)?;
            written += 5;
        }
        if k.is_multiple_of(30) {
            log.write(self.health, &Health::default(), t)?;
            written += 1;
        }
        Ok(written)
    }

    /// A control tick's five messages.
    fn write_tick(&self, log: &mut LogWriter, t: u64) -> Result<(), flight_log::LogError> {
        let mut c = VelocityCommand {
            vx: 0.3,
            vy: -0.1,
            vz: 0.05,
            ..Default::default()
        };
        c.header.stamp_ns = t;
        log.write(self.cmd, &c, t)?;
        let mut l = LatentEstimate {
            dims: 1,
            ..Default::default()
        };
        l.mean[0] = 0.8;
        log.write(self.lat, &l, t)?;
        let mut p = PlanDiagnostics {
            path_len: 6,
            ..Default::default()
        };
        p.path_u_px[..6].copy_from_slice(&[320.0, 321.5, 323.0, 324.1, 325.0, 326.2]);
        log.write(self.plan, &p, t)?;
        let wp = Waypoints {
            count: 6,
            ..Default::default()
        };
        log.write(self.wp, &wp, t)?;
        log.write(self.gt, &SimGroundTruth::default(), t)
    }
}

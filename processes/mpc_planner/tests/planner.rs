//! The real planner in real time: an observation stamped in the future is no picture of now.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;
use std::time::{Duration, Instant};

use harness::{write_mission, ChildGuard, DomainGuard, TempDir};
use runtime::{Bus, BusConfig};
use shared_types::topics::{PAYLOAD_OBSERVATION, VELOCITY_COMMAND};
use shared_types::{PayloadObservation, TrackState, VelocityCommand};

/// Publishes a stable observation every 33 ms stamped `offset_ns` from now, for `secs`;
/// returns the commands the planner sent meanwhile.
fn feed(
    obs: &mut runtime::Publisher<PayloadObservation>,
    cmds: &runtime::Subscriber<VelocityCommand>,
    offset_ns: u64,
    secs: f64,
) -> Vec<VelocityCommand> {
    let start = Instant::now();
    let mut seq = 0;
    let mut out = Vec::new();
    while start.elapsed().as_secs_f64() < secs {
        let stamp = runtime::monotonic_ns() + offset_ns;
        let mut o = PayloadObservation {
            frame_seq: seq,
            frame_stamp_ns: stamp,
            u_px: 480.0,
            v_px: 168.0,
            area_px: 900.0,
            track_state: TrackState::Stable.to_wire(),
            ..Default::default()
        };
        o.header.stamp_ns = stamp;
        o.header.step = stamp / 250_000_000;
        obs.send(o).unwrap();
        seq += 1;
        std::thread::sleep(Duration::from_millis(33));
        cmds.drain(|c| out.push(c)).unwrap();
    }
    out
}

#[test]
fn an_observation_stamped_in_the_future_makes_the_planner_hover_not_plan() {
    let tmp = TempDir::new("planner_future").unwrap();
    let domain = DomainGuard::new("planner_future");
    let prefix = domain.prefix().to_owned();
    let config = write_mission(
        tmp.path(),
        &prefix,
        "[clock]\nmode = \"realtime\"\n\n[mpc_planner]\ncontroller = \"pid\"\npath = \"circle\"\n",
    )
    .unwrap();
    let bus = Bus::open(&BusConfig::with_prefix(&prefix), "test_camera").unwrap();
    let mut obs = bus.publisher(PAYLOAD_OBSERVATION).unwrap();
    let cmds = bus.subscriber(VELOCITY_COMMAND, 64).unwrap();
    let mut planner = ChildGuard::spawn(
        "mpc_planner",
        Command::new(env!("CARGO_BIN_EXE_mpc_planner"))
            .arg("--config")
            .arg(&config)
            .arg("--prefix")
            .arg(&prefix),
    )
    .unwrap();
    assert!(obs.wait_for_subscribers(1, Duration::from_secs(20)));
    // 10 s in the future: every command is the failsafe's hover.
    let future = feed(&mut obs, &cmds, 10_000_000_000, 1.5);
    assert!(future.len() >= 4, "{} commands", future.len());
    assert!(
        future
            .iter()
            .all(|c| c.source == 1 && c.vx == 0.0 && c.vz == 0.0),
        "{future:?}"
    );
    // Stamped now: planned commands.
    let now = feed(&mut obs, &cmds, 0, 1.5);
    assert!(now.iter().filter(|c| c.source == 0).count() >= 3, "{now:?}");
    planner.signal(libc::SIGINT);
    assert!(planner
        .wait_timeout(Duration::from_secs(5))
        .unwrap()
        .success());
    drop((obs, cmds, bus));
}

#[test]
fn an_unknown_inference_kernel_is_refused_naming_the_key_or_the_variable() {
    let tmp = TempDir::new("planner_kernel").unwrap();
    let domain = DomainGuard::new("planner_kernel");
    let prefix = domain.prefix().to_owned();
    let mission = |kernel: &str| {
        let dir = tmp.path().join(kernel);
        std::fs::create_dir_all(&dir).unwrap();
        let body = format!(
            "[mpc_planner]\ncontroller = \"pid\"\npath = \"circle\"\nkernel = \"{kernel}\"\n"
        );
        write_mission(&dir, &prefix, &body).unwrap()
    };
    let run = |config: &std::path::Path, env: Option<&str>| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_mpc_planner"));
        cmd.arg("--config").arg(config).arg("--prefix").arg(&prefix);
        match env {
            Some(v) => cmd.env("LF_KERNEL", v),
            None => cmd.env_remove("LF_KERNEL"),
        };
        let out = cmd.output().unwrap();
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let from_key = run(&mission("avx1024"), None);
    assert!(
        from_key.contains("mpc_planner.kernel") && from_key.contains("avx1024"),
        "{from_key}"
    );
    // The variable overrides the key, and its own error names it.
    let from_env = run(&mission("auto"), Some("sse9"));
    assert!(from_env.contains("LF_KERNEL=sse9"), "{from_env}");
}

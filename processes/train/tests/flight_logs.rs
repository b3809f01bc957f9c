//! Flights recorded as the logger records them (a 30 Hz camera, a 4 Hz command stream, no
//! `dataset` record) as datasets: `train dataset check|label` and `train --data LOG --label`,
//! mixed with the simulator's datasets, on the real `train` binary.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::process::{Command, Output};

use flight_log::{LogWriter, RunMetadata};
use harness::TempDir;
use shared_types::topics::{PAYLOAD_OBSERVATION, TASK_EVENT, VELOCITY_COMMAND};
use shared_types::{
    CommandSource, PayloadObservation, TaskEvent, TaskEventKind, TrackState, VelocityCommand,
};

const TRAIN: &str = env!("CARGO_BIN_EXE_train");
const TICK_NS: u64 = 250_000_000;

/// A real-time flight as the logger writes it: frames every 33 ms, a command per tick
/// answering the newest frame, an episode start every 40 ticks; the payload swings in
/// answer to the commands, so there is something to learn.
fn flight_log(path: &Path, ticks: u64) {
    let mut w = LogWriter::create(path, 1).unwrap();
    let obs_ch = w
        .add_topic::<PayloadObservation>(&PAYLOAD_OBSERVATION.info)
        .unwrap();
    let cmd_ch = w
        .add_topic::<VelocityCommand>(&VELOCITY_COMMAND.info)
        .unwrap();
    let ev_ch = w.add_topic::<TaskEvent>(&TASK_EVENT.info).unwrap();
    let mut run = RunMetadata::new();
    run.insert("tool".into(), "test".into());
    w.write_metadata("run", &run).unwrap();
    let (mut u, mut v) = (320.0f32, 240.0f32);
    let mut frame = 0u64;
    for k in 0..ticks {
        let t0 = 1_000 * TICK_NS + k * TICK_NS;
        if k % 40 == 0 {
            let mut e = TaskEvent {
                kind: TaskEventKind::PathStart.to_wire(),
                task_epoch: (k / 40) as u32,
                ..Default::default()
            };
            e.header.step = 1_000 + k;
            e.header.stamp_ns = t0;
            w.write(ev_ch, &e, t0).unwrap();
        }
        let a = [
            ((k as f32) * 0.7).sin() * 0.5,
            0.0,
            ((k as f32) * 0.3).cos() * 0.5,
        ];
        let mut last = 0;
        for f in 0..8 {
            let t = t0 + f * 31_000_000;
            let mut o = PayloadObservation {
                frame_seq: frame,
                u_px: u,
                v_px: v,
                area_px: 300.0,
                track_state: TrackState::Stable.to_wire(),
                ..Default::default()
            };
            o.header.step = 1_000 + k;
            o.header.stamp_ns = t;
            o.header.seq = frame;
            w.write(obs_ch, &o, t).unwrap();
            last = frame;
            frame += 1;
        }
        let mut c = VelocityCommand {
            vx: a[0],
            vz: a[2],
            obs_step: 1_000 + k,
            obs_frame_seq: last,
            source: CommandSource::Manual.to_wire(),
            ..Default::default()
        };
        c.header.step = 1_000 + k + 1;
        c.header.stamp_ns = t0 + TICK_NS - 1_000;
        c.header.seq = k;
        w.write(cmd_ch, &c, c.header.stamp_ns).unwrap();
        u = (u + 40.0 * a[0]).clamp(50.0, 590.0);
        v = (v - 40.0 * a[2]).clamp(50.0, 430.0);
    }
    w.finish().unwrap();
}

fn train(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(TRAIN).args(args).output().unwrap()
}

fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Every message of a log as (topic, log time, bytes), in file order.
fn messages(path: &Path) -> Vec<(String, u64, Vec<u8>)> {
    let mut all = Vec::new();
    flight_log::read_log(path, |m| {
        all.push((m.topic.to_owned(), m.log_time_ns, m.data.to_vec()));
    })
    .unwrap();
    all
}

fn os(s: &str) -> &std::ffi::OsStr {
    s.as_ref()
}

#[test]
fn a_recorded_flight_is_checked_labelled_in_place_and_keeps_every_message() {
    let dir = TempDir::new("flightlog").unwrap();
    let log = dir.path().join("flight.mcap");
    flight_log(&log, 120);
    let before = messages(&log);

    let out = train(&[os("dataset"), os("check"), log.as_os_str()]);
    assert!(!out.status.success());
    assert!(
        text(&out).contains("no `dataset` metadata record"),
        "{}",
        text(&out)
    );
    let out = train(&[
        os("dataset"),
        os("check"),
        log.as_os_str(),
        os("--label"),
        os("1.0"),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    // 3 episodes of 40 ticks; each command answered the tick's newest frame.
    assert!(
        text(&out).contains("real, 3 episodes, 120 ticks (0 untracked)"),
        "{}",
        text(&out)
    );

    let label = |extra: &[&str]| {
        let mut args = vec![os("dataset"), os("label"), log.as_os_str(), os("--latent")];
        args.extend(extra.iter().map(|s| os(s)));
        train(&args)
    };
    let out = label(&["1.0", "--name", "30cm"]);
    assert!(out.status.success(), "{}", text(&out));
    let summary = flight_log::read_log(&log, |_| {}).unwrap();
    let d = &summary.metadata["dataset"];
    assert_eq!(
        (
            d["latent"].as_str(),
            d["name"].as_str(),
            d["source"].as_str()
        ),
        ("1", "30cm", "real")
    );
    assert_eq!(
        summary.metadata["run"]["tool"], "test",
        "the run record is kept"
    );
    assert_eq!(messages(&log), before, "every message kept, in order");
    assert!(!dir.path().join("flight.mcap.labelling").exists());

    // A label is not silently replaced; --force does.
    let out = label(&["-1.0"]);
    assert!(!out.status.success());
    assert!(
        text(&out).contains("already labelled [1.0]"),
        "{}",
        text(&out)
    );
    assert!(label(&["-1.0", "--force"]).status.success());
    let out = train(&[os("dataset"), os("check"), log.as_os_str()]);
    assert!(text(&out).contains("label [-1.0], real"), "{}", text(&out));

    // A cut log keeps its original: the labelled copy goes beside it.
    let bytes = std::fs::read(&log).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out = train(&[
        os("dataset"),
        os("label"),
        cut.as_os_str(),
        os("--latent"),
        os("0.5"),
        os("--force"),
    ]);
    assert!(!out.status.success());
    assert!(text(&out).contains("is cut short"), "{}", text(&out));
    assert_eq!(std::fs::read(&cut).unwrap().len(), bytes.len() * 2 / 3);
    let copy = dir.path().join("cut-labelled.mcap");
    let out = train(&[
        os("dataset"),
        os("label"),
        cut.as_os_str(),
        os("--latent"),
        os("0.5"),
        os("--force"),
        os("--out"),
        copy.as_os_str(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(messages(&copy), messages(&cut));
}

#[test]
fn simulated_datasets_and_a_labelled_real_flight_train_together_reported_apart() {
    let dir = TempDir::new("flightmix").unwrap();
    let [a, b] = harness::collect_datasets(dir.path(), 3, 60).unwrap();
    let log = dir.path().join("flight.mcap");
    flight_log(&log, 120);
    let model = dir.path().join("m.safetensors");
    let small = [
        "--members",
        "2",
        "--hidden",
        "16,16",
        "--epochs",
        "2",
        "--quiet",
    ];
    let mut args: Vec<&std::ffi::OsStr> = vec![
        os("--data"),
        a.as_os_str(),
        os("--data"),
        log.as_os_str(),
        os("--label"),
        os("0.0"),
        os("--data"),
        b.as_os_str(),
        os("--out"),
        model.as_os_str(),
    ];
    args.extend(small.iter().map(|s| os(s)));
    let out = train(&args);
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(t.contains("source simulator: 2 datasets"), "{t}");
    assert!(t.contains("source real: 1 datasets, 120 ticks"), "{t}");
    assert!(t.contains("one-step RMS on real flights"), "{t}");
    assert!(t.contains("one-step RMS on simulator flights"), "{t}");
    let f = mbrl::model::model_file::ModelFile::load(&model).unwrap();
    assert_eq!(f.model.latents.len(), 3);
    assert_eq!(f.model.latents[1].mean, [0.0], "the label given");
    assert_eq!(f.meta.tasks[1], "flight");

    // Without its label the flight is refused, naming the file and the fix; a label must
    // follow a file.
    let out = train(&[
        os("--data"),
        log.as_os_str(),
        os("--out"),
        model.as_os_str(),
    ]);
    assert!(!out.status.success());
    let t = text(&out);
    assert!(
        t.contains(&log.display().to_string()) && t.contains("--label 1.0"),
        "{t}"
    );
    let out = train(&[
        os("--label"),
        os("1.0"),
        os("--data"),
        log.as_os_str(),
        os("--out"),
        model.as_os_str(),
    ]);
    assert!(!out.status.success());
    assert!(
        text(&out).contains("comes before any --data"),
        "{}",
        text(&out)
    );
}

//! The logger's writer thread in process: a stalled disk makes the queue drop what it has no
//! room for, counted, while the sender never waits; the log then holds exactly what was
//! queued, in order, and the metadata queued last.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use flight_log::{LogWriter, RunMetadata};
use logger::log_queue::{LogQueue, WriterOptions};
use shared_types::topics::VELOCITY_COMMAND;
use shared_types::{VelocityCommand, WireMessage};

fn command(seq: u64) -> VelocityCommand {
    let mut c = VelocityCommand {
        vx: seq as f32,
        ..Default::default()
    };
    c.header.seq = seq;
    c.header.step = seq;
    c.header.stamp_ns = seq * 250_000_000;
    c
}

#[test]
fn a_stalled_disk_drops_what_the_queue_cannot_hold_and_the_log_holds_the_rest_in_order() {
    let tmp = harness::TempDir::new("log_queue").unwrap();
    let path = tmp.path().join("stalled.mcap");
    let mut log = LogWriter::create(&path, 3).unwrap();
    let channel = log
        .add_topic::<VelocityCommand>(&VELOCITY_COMMAND.info)
        .unwrap();
    let (tokens, gate) = crossbeam_channel::unbounded();
    let capacity = 8;
    let mut queue =
        LogQueue::spawn_gated(log, capacity, WriterOptions::default(), Some(gate)).unwrap();
    // The disk is stalled: no token, nothing taken off the queue.
    let accepted: Vec<u64> = (0..200u64)
        .filter(|&seq| queue.message(channel, &command(seq), seq))
        .collect();
    // What was accepted first is what stays: the oldest messages, not the newest.
    assert_eq!(accepted, (0..capacity as u64).collect::<Vec<_>>());
    assert_eq!(queue.dropped(), 200 - capacity as u64);
    // The disk comes back.
    drop(tokens);
    let mut meta = RunMetadata::new();
    meta.insert("dropped".into(), queue.dropped().to_string());
    queue.metadata("check", meta);
    let end = queue.finish();
    assert!(end.error.is_none(), "{:?}", end.error);
    assert_eq!(end.log.finish().unwrap(), accepted.len() as u64);

    let mut logged = Vec::new();
    let summary = flight_log::read_log(&path, |m| {
        logged.push(VelocityCommand::from_json(m.data).unwrap().header.seq);
    })
    .unwrap();
    assert_eq!(logged, accepted);
    assert!(summary.complete);
    assert_eq!(
        summary.metadata["check"]["dropped"],
        (200 - accepted.len()).to_string()
    );
}

#[test]
fn a_writer_that_keeps_up_loses_nothing() {
    let tmp = harness::TempDir::new("log_queue_free").unwrap();
    let path = tmp.path().join("free.mcap");
    let mut log = LogWriter::create(&path, 3).unwrap();
    let channel = log
        .add_topic::<VelocityCommand>(&VELOCITY_COMMAND.info)
        .unwrap();
    // A queue longer than the burst and its flushes: nothing can be dropped, however slow
    // the thread starts.
    let mut queue = LogQueue::spawn(log, 600, WriterOptions::default()).unwrap();
    for seq in 0..500 {
        assert!(queue.message(channel, &command(seq), seq));
        if seq % 100 == 99 {
            queue.flush();
        }
    }
    assert_eq!(queue.dropped(), 0);
    let end = queue.finish();
    assert_eq!(end.log.finish().unwrap(), 500);
    let summary = flight_log::read_log(&path, |_| {}).unwrap();
    assert_eq!(summary.count(VELOCITY_COMMAND.info.name), 500);
}

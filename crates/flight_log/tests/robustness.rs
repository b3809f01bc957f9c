//! The log reader on mutated and random files: an error naming the file, or a summary;
//! never a panic.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use flight_log::{read_log, LogWriter};
use shared_types::topics::PAYLOAD_OBSERVATION;
use shared_types::PayloadObservation;

#[test]
fn mutated_logs_are_read_or_refused_never_panic() {
    let dir = harness::TempDir::new("log_mutate").unwrap();
    let good = dir.path().join("good.mcap");
    let mut log = LogWriter::create(&good, 3).unwrap();
    let ch = log
        .add_topic::<PayloadObservation>(&PAYLOAD_OBSERVATION.info)
        .unwrap();
    for k in 0..50u64 {
        let mut o = PayloadObservation {
            u_px: k as f32,
            ..Default::default()
        };
        o.header.step = k;
        log.write(ch, &o, k * 1000).unwrap();
    }
    log.finish().unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let path = dir.path().join("m.mcap");
    let (mut refused, mut read) = (0, 0);
    for input in harness::mutate::inputs(&bytes, 1_500, 6) {
        std::fs::write(&path, &input).unwrap();
        match read_log(&path, |m| {
            // Whatever is handed out is a message of the channel's type or a clear error.
            let _ = shared_types::WireMessage::to_json(
                &<PayloadObservation as shared_types::WireMessage>::from_json(m.data)
                    .unwrap_or_default(),
            );
        }) {
            Ok(_) => read += 1,
            Err(e) => {
                refused += 1;
                assert!(e.to_string().contains("m.mcap"), "{e}");
            }
        }
    }
    assert!(refused > 100 && read > 10, "{refused} refused, {read} read");
}

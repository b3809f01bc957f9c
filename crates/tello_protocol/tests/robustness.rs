//! Parsers on mutated and random datagrams: an error or a value, never a panic; valid
//! state packets with random fields read back as written.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tello_protocol::{reply_fits, Command, Query, Reply, TelloState};

const STATE: &str = "mid:-1;x:0;y:0;z:0;mpry:0,0,0;pitch:1;roll:5;yaw:0;vgx:0;vgy:0;vgz:0;\
templ:43;temph:46;tof:10;h:0;bat:83;baro:150.12;time:0;agx:15.00;agy:-97.00;agz:-988.00;\r\n";

#[test]
fn mutated_state_packets_commands_and_replies_never_panic() {
    let mut ok = 0;
    for input in harness::mutate::inputs(STATE.as_bytes(), 20_000, 1) {
        ok += usize::from(TelloState::parse(&input).is_ok());
    }
    // Some mutations keep the packet valid (a digit flipped), most do not.
    assert!(
        ok > 100 && ok < 19_000,
        "{ok} of 20000 mutated packets parsed"
    );
    for seed in ["command", "rc 10 -20 30 0", "battery?", "takeoff"] {
        for input in harness::mutate::inputs(seed.as_bytes(), 5_000, 2) {
            if let Ok(c) = Command::parse(&input) {
                // What parses formats back to a command that parses the same.
                assert_eq!(Command::parse(c.to_string().as_bytes()), Ok(c), "{input:?}");
            }
        }
    }
    for input in harness::mutate::inputs(b"ok", 5_000, 3) {
        let r = Reply::parse(&input);
        let _ = reply_fits(&Command::Read(Query::Height), &r);
        let _ = r.number();
    }
}

#[test]
fn state_packets_with_random_fields_read_back_as_written() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..2_000 {
        let s = TelloState {
            pitch_deg: rng.random_range(-180..180),
            roll_deg: rng.random_range(-180..180),
            yaw_deg: rng.random_range(-180..180),
            vgx_dmps: rng.random_range(-100..100),
            vgy_dmps: rng.random_range(-100..100),
            vgz_dmps: rng.random_range(-100..100),
            temp_low_c: rng.random_range(0..90),
            temp_high_c: rng.random_range(0..90),
            tof_cm: rng.random_range(0..1000),
            height_cm: rng.random_range(-100..1000),
            battery_pct: rng.random_range(0..=100),
            baro_m: f32::from(rng.random_range(-1000i16..1000)) / 100.0,
            time_s: rng.random_range(0..1000),
            agx_mg: f32::from(rng.random_range(-2000i16..2000)),
            agy_mg: f32::from(rng.random_range(-2000i16..2000)),
            agz_mg: f32::from(rng.random_range(-2000i16..2000)),
        };
        assert_eq!(TelloState::parse(s.to_string().as_bytes()), Ok(s));
    }
}

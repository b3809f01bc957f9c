//! Bad configuration is rejected with an error naming the file and the key.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use runtime::config::{ClockMode, ConfigError, MissingModel, MissionFile, Restart};
use serde::Deserialize;

#[derive(Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
struct LoggerSection {
    dir: PathBuf,
    flush_period_s: f64,
    #[serde(default)]
    limits: Limits,
}

#[derive(Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
struct Limits {
    #[serde(default)]
    max_mb: u32,
}

fn mission(text: &str) -> Result<MissionFile, ConfigError> {
    MissionFile::parse(PathBuf::from("/cfg/mission.toml"), text.to_owned())
}

const GOOD: &str = r#"
[bus]
prefix = "lf_"
iceoryx2_config = "iceoryx2.toml"

[clock]
mode = "lockstep"

[logger]
dir = "logs"
flush_period_s = 1.0
"#;

#[test]
fn a_good_file_parses_into_typed_sections() {
    let m = mission(GOOD).unwrap();
    let logger: LoggerSection = m.section("logger").unwrap();
    assert_eq!(logger.flush_period_s, 1.0);
    assert_eq!(logger.limits, Limits::default());
    let bus = m.bus().unwrap();
    assert_eq!(bus.prefix, "lf_");
    // Paths in the file are relative to the file.
    assert_eq!(
        bus.iceoryx2_config,
        Some(PathBuf::from("/cfg/iceoryx2.toml"))
    );
    let clock = m.clock().unwrap();
    assert_eq!(clock.mode, ClockMode::Lockstep);
    assert_eq!(clock.period_s, 0.25);
}

fn invalid_key(err: ConfigError) -> (PathBuf, String, String) {
    match err {
        ConfigError::Invalid { path, key, message } => (path, key, message),
        other => panic!("expected an invalid-key error, got {other:?}"),
    }
}

#[test]
fn an_unknown_key_is_named_with_its_section() {
    let m = mission(&GOOD.replace(
        "flush_period_s = 1.0",
        "flush_period_s = 1.0\nflush_perod = 2",
    ))
    .unwrap();
    let err = m.section::<LoggerSection>("logger").unwrap_err();
    let text = err.to_string();
    let (path, key, message) = invalid_key(err);
    assert_eq!(path, PathBuf::from("/cfg/mission.toml"));
    assert_eq!(key, "logger.flush_perod");
    assert!(message.contains("unknown field"), "{message}");
    assert!(
        text.contains("/cfg/mission.toml") && text.contains("logger.flush_perod"),
        "{text}"
    );
}

#[test]
fn an_unknown_key_in_a_nested_table_is_named_with_its_full_path() {
    let m = mission(&format!("{GOOD}\n[logger.limits]\nmax_mbytes = 3\n")).unwrap();
    let (_, key, _) = invalid_key(m.section::<LoggerSection>("logger").unwrap_err());
    assert_eq!(key, "logger.limits.max_mbytes");
}

#[test]
fn a_wrong_type_is_named_with_its_key() {
    let m = mission(&GOOD.replace("flush_period_s = 1.0", "flush_period_s = \"fast\"")).unwrap();
    let (_, key, message) = invalid_key(m.section::<LoggerSection>("logger").unwrap_err());
    assert_eq!(key, "logger.flush_period_s");
    assert!(message.contains("invalid type"), "{message}");
}

#[test]
fn a_missing_key_is_reported_at_its_section() {
    let m = mission(&GOOD.replace("flush_period_s = 1.0", "")).unwrap();
    let (_, key, message) = invalid_key(m.section::<LoggerSection>("logger").unwrap_err());
    assert_eq!(key, "logger");
    assert!(
        message.contains("missing field `flush_period_s`"),
        "{message}"
    );
}

#[test]
fn an_unknown_enum_value_is_rejected() {
    let m = mission(&GOOD.replace("\"lockstep\"", "\"lock_step\"")).unwrap();
    let (_, key, message) = invalid_key(m.clock().unwrap_err());
    assert_eq!(key, "clock.mode");
    assert!(
        message.contains("realtime") && message.contains("lockstep"),
        "{message}"
    );
}

#[test]
fn out_of_range_values_are_rejected_by_validation() {
    let m = mission(&GOOD.replace(
        "mode = \"lockstep\"",
        "mode = \"lockstep\"\nperiod_s = -1.0",
    ))
    .unwrap();
    let (_, key, _) = invalid_key(m.clock().unwrap_err());
    assert_eq!(key, "clock.period_s");
}

#[test]
fn an_unknown_section_is_rejected() {
    let m = mission(&format!("{GOOD}\n[loger]\ndir = \"x\"\n")).unwrap();
    let processes = ["logger".to_owned(), "sim_world".to_owned()];
    match m.check_sections(&processes).unwrap_err() {
        ConfigError::UnknownSection {
            path,
            section,
            known,
        } => {
            assert_eq!(path, PathBuf::from("/cfg/mission.toml"));
            assert_eq!(section, "loger");
            assert!(
                known.contains("logger") && known.contains("model"),
                "{known}"
            );
        }
        other => panic!("{other:?}"),
    }
    // A process's own section, and the run's, are known.
    assert!(mission(GOOD).unwrap().check_sections(&processes).is_ok());
}

#[test]
fn launch_and_model_sections_are_typed_and_checked() {
    let launch = "[launch]\nprocesses = [\"logger\", \"tello_link\", \"mpc_planner\"]\nseed = 1\n";
    let m = mission(&format!(
        "{GOOD}{launch}restart = {{ tello_link = \"take_over\" }}\n\n[model]\npath = \"m.safetensors\"\n"
    ))
    .unwrap();
    let l = m.launch().unwrap();
    assert_eq!(l.restart_of("tello_link"), Restart::TakeOver);
    assert_eq!(l.restart_of("tello_link").args(), ["--take-over"]);
    assert_eq!(l.restart_of("mpc_planner"), Restart::Never);
    assert_eq!(l.stop_order(), ["mpc_planner", "tello_link", "logger"]);
    assert_eq!(l.max_restarts, 3);
    let model = m.model().unwrap();
    assert_eq!(model.path, PathBuf::from("/cfg/m.safetensors"));
    assert_eq!(model.missing, MissingModel::Train);

    for (patch, key) in [
        (
            "restart = { tello_link = \"takeover\" }",
            "launch.restart.tello_link",
        ),
        ("stop = [\"logger\", \"tello_link\"]", "launch.stop"),
    ] {
        let m = mission(&format!("{GOOD}{launch}{patch}\n")).unwrap();
        let (_, k, msg) = invalid_key(m.launch().unwrap_err());
        assert_eq!(k, key, "{msg}");
    }
    let old = mission(&format!("{GOOD}[mpc_planner]\nmodel = \"m\"\n")).unwrap();
    let (_, k, msg) = invalid_key(
        old.refuse_moved("mpc_planner", "model", "[model] path")
            .unwrap_err(),
    );
    assert_eq!(
        (k.as_str(), msg.as_str()),
        ("mpc_planner.model", "moved to [model] path")
    );
    assert!(mission(GOOD).unwrap().model_if_any().unwrap().is_none());
}

#[test]
fn a_missing_section_is_named() {
    let m = mission("[bus]\nprefix = \"x\"\n").unwrap();
    match m.section::<LoggerSection>("logger").unwrap_err() {
        ConfigError::MissingSection { section, .. } => assert_eq!(section, "logger"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_missing_file_is_named() {
    let err = MissionFile::load("/nonexistent/dir/mission.toml").unwrap_err();
    assert!(matches!(err, ConfigError::Read { .. }), "{err:?}");
    assert!(
        err.to_string().contains("/nonexistent/dir/mission.toml"),
        "{err}"
    );
}

#[test]
fn a_syntax_error_is_reported_with_its_line() {
    let err = mission("[bus]\nprefix = \"x\"\nbroken = \n").unwrap_err();
    match &err {
        ConfigError::Syntax { path, message } => {
            assert_eq!(path, &PathBuf::from("/cfg/mission.toml"));
            assert!(message.contains("line 3"), "{message}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_checked_in_configs_are_valid() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config");
    let m = MissionFile::load(root.join("default.toml")).unwrap();
    let bus = m.bus().unwrap();
    m.clock().unwrap();
    let cfg = bus
        .iceoryx2_config
        .expect("default.toml names the iceoryx2 config");
    assert!(cfg.exists(), "{}", cfg.display());
}

#[test]
fn mutated_mission_files_are_errors_naming_the_file_or_missions_never_panic() {
    let text = std::fs::read(harness::workspace_root().join("config/default.toml")).unwrap();
    let (mut ok, mut refused) = (0, 0);
    for input in harness::mutate::inputs(&text, 3_000, 9) {
        let text = String::from_utf8_lossy(&input).into_owned();
        let known = [
            "logger",
            "bus_probe",
            "sim_world",
            "latent_estimator",
            "mpc_planner",
        ]
        .map(str::to_owned);
        let parsed = MissionFile::parse(PathBuf::from("mutated.toml"), text)
            .and_then(|m| m.check_sections(&known).map(|()| m));
        match parsed {
            Ok(m) => {
                ok += 1;
                // Typed sections of a parsed file: a value or an error naming the file.
                for r in [
                    m.clock().map(|_| ()),
                    m.bus().map(|_| ()),
                    m.launch().map(|_| ()),
                    m.model_if_any().map(|_| ()),
                ] {
                    if let Err(e) = r {
                        assert!(e.to_string().contains("mutated.toml"), "{e}");
                    }
                }
            }
            Err(e) => {
                refused += 1;
                assert!(e.to_string().contains("mutated.toml"), "{e}");
            }
        }
    }
    assert!(ok > 100 && refused > 100, "{ok} parsed, {refused} refused");
}

#[test]
fn a_mission_that_extends_another_is_it_with_the_differences_merged_over() {
    let dir = std::env::temp_dir().join(format!("lft_extends_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("rig.toml"), GOOD).unwrap();
    let side = dir.join("side.toml");
    std::fs::write(
        &side,
        "extends = \"rig.toml\"\n[clock]\nmode = \"realtime\"\nreference = \"tunnel\"\n",
    )
    .unwrap();
    let m = MissionFile::load(&side).unwrap();
    let clock = m.clock().unwrap();
    assert_eq!(clock.mode, ClockMode::Realtime);
    assert!(clock.follows_tunnel());
    // The rest is the base's, its paths relative to the same directory.
    assert_eq!(
        m.bus().unwrap().iceoryx2_config,
        Some(dir.join("iceoryx2.toml"))
    );
    // The text is the whole merged mission (a log records it; a replay reads it back).
    let again = MissionFile::parse(side.clone(), m.text().to_owned()).unwrap();
    assert_eq!(again.bus().unwrap(), m.bus().unwrap());
    assert!(again.clock().unwrap().follows_tunnel());

    for (text, says) in [
        ("extends = \"../rig.toml\"\n", "same directory"),
        ("extends = \"side.toml\"\n", "loop"),
    ] {
        std::fs::write(&side, text).unwrap();
        let (path, key, message) = invalid_key(MissionFile::load(&side).unwrap_err());
        assert_eq!((path, key.as_str()), (side.clone(), "extends"));
        assert!(message.contains(says), "{message}");
    }
    std::fs::write(&side, "extends = \"gone.toml\"\n").unwrap();
    let e = MissionFile::load(&side).unwrap_err().to_string();
    assert!(e.contains("gone.toml") && e.contains("cannot read"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

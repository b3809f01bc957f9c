//! The launcher's library on real processes (the logger and the bus probe, built binaries,
//! a bus prefix of the test's own): restart policies, the run's restart budget, the stop
//! order, and the checks made before anything starts.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::time::Duration;

use harness::{bin_dir, workspace_root, DomainGuard, TempDir};
use launch::model_prep::{data_dir, ensure_model};
use launch::process_set::ProcessSet;
use launch::run_plan::{RunPlan, RunRequest};
use launch::supervise::{supervise, End, Event, Until};
use launch::LaunchError;
use runtime::config::{ConfigError, MissionFile};

/// A mission of the logger and the bus probe (publishing for `probe_s`; negative: it refuses
/// its config and exits 1 at once), with `launch` appended to its `[launch]` and `extra`
/// after it all.
fn mission(dir: &Path, prefix: &str, probe_s: f64, launch: &str, extra: &str) -> PathBuf {
    let text = format!(
        "[launch]\nprocesses = [\"logger\", \"bus_probe\"]\nseed = 3\n{launch}\n\n\
         [bus]\nprefix = \"{prefix}\"\niceoryx2_config = \"{}\"\n\n\
         [logger]\ndir = \"logs\"\nflush_period_s = 0.5\n\n[bus_probe]\nduration_s = {probe_s}\n\n{extra}",
        workspace_root().join("config/iceoryx2.toml").display()
    );
    let path = dir.join("mission.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// `config` with the planner in its process list (a user of `[model]`).
fn with_planner(config: &Path) -> PathBuf {
    let text = std::fs::read_to_string(config).unwrap().replace(
        "processes = [\"logger\", \"bus_probe\"]",
        "processes = [\"logger\", \"bus_probe\", \"mpc_planner\"]",
    );
    std::fs::write(config, text).unwrap();
    config.to_path_buf()
}

fn request(config: &Path) -> RunRequest {
    RunRequest {
        config: config.to_path_buf(),
        bin_dir: bin_dir(),
        duration_s: None,
        clock: None,
    }
}

/// Plans and supervises the run of `config`; the outcome and the events, as text.
fn fly(config: &Path, deadline: Duration) -> (launch::supervise::Supervised, Vec<String>) {
    let plan = RunPlan::new(&request(config)).unwrap();
    let prefix = plan.begin().prefix;
    let mut set = ProcessSet::new(config, &prefix, config.parent().unwrap(), &bin_dir(), &[]);
    let until = Until {
        deadline: Some(deadline),
        shutdown: runtime::Shutdown::manual(),
    };
    let mut events = Vec::new();
    let run = supervise(&mut set, &plan.launch, &until, &mut |e| {
        events.push(match e {
            Event::Restarted { name, restart, .. } => format!("restarted {name} {restart:?}"),
            Event::NoMoreRestarts { name, .. } => format!("no more restarts of {name}"),
            Event::Stopped(s) => format!("stopped {} {}", s.name, s.clean),
        })
    })
    .unwrap();
    let _ = runtime::close_domain(&runtime::BusConfig::with_prefix(&prefix));
    assert!(harness::wait_for_no_leftovers(&prefix, Duration::from_secs(2)).is_empty());
    (run, events)
}

#[test]
fn a_process_that_keeps_dying_is_restarted_until_the_runs_restarts_are_used_up() {
    let tmp = TempDir::new("launch_restart").unwrap();
    let domain = DomainGuard::new("launch_restart");
    let config = mission(
        tmp.path(),
        domain.prefix(),
        -1.0,
        "restart = { bus_probe = \"fresh\" }\nmax_restarts = 2",
        "",
    );
    let (run, events) = fly(&config, Duration::from_secs(30));
    assert_eq!(
        events,
        [
            "restarted bus_probe Fresh",
            "restarted bus_probe Fresh",
            "no more restarts of bus_probe",
            "stopped logger true"
        ]
    );
    assert!(
        matches!(&run.end, End::Exited { name, .. } if name == "bus_probe"),
        "{:?}",
        run.end
    );
    assert_eq!(run.restarts.len(), 2);
    // Each death fails the run, the restarted ones too.
    assert_eq!(run.failures.len(), 3, "{:?}", run.failures);
    assert!(
        run.failures
            .iter()
            .all(|f| f == "bus_probe (exit status: 1)"),
        "{:?}",
        run.failures
    );
    assert!(!run.clean());
}

#[test]
fn without_a_restart_policy_a_death_ends_the_run_and_the_stop_order_is_the_missions() {
    let tmp = TempDir::new("launch_order").unwrap();
    let domain = DomainGuard::new("launch_order");
    // The probe would publish for a minute: the run's deadline ends it, and the stop order
    // given puts the logger first.
    let config = mission(
        tmp.path(),
        domain.prefix(),
        60.0,
        "stop = [\"logger\", \"bus_probe\"]",
        "",
    );
    let (run, events) = fly(&config, Duration::from_millis(1500));
    assert_eq!(run.end, End::Deadline);
    assert_eq!(events, ["stopped logger true", "stopped bus_probe true"]);
    assert!(run.clean(), "{:?}", run.failures);

    // In the same directory: the first run's log, of the same name, is not taken for the
    // second logger's (which would start the probe before the logger records).
    let config = mission(tmp.path(), domain.prefix(), -1.0, "", "");
    let (run, events) = fly(&config, Duration::from_secs(30));
    assert!(
        matches!(&run.end, End::Exited { name, how } if name == "bus_probe" && how == "exit status: 1")
    );
    assert_eq!(events, ["stopped logger true"]);
    assert_eq!(run.failures, ["bus_probe (exit status: 1)"]);
}

#[test]
fn a_run_is_refused_before_it_starts_for_a_typo_a_missing_binary_or_a_required_model() {
    let tmp = TempDir::new("launch_plan").unwrap();
    let plan = |launch: &str, extra: &str| {
        RunPlan::new(&request(&mission(
            tmp.path(),
            "unused_",
            1.0,
            launch,
            extra,
        )))
    };
    assert!(plan("", "").is_ok());
    // A section named for no process there is: the typo is named, and what is known.
    match plan("", "[bus_prob]\nduration_s = 1.0\n").unwrap_err() {
        LaunchError::Config(ConfigError::UnknownSection { section, known, .. }) => {
            assert_eq!(section, "bus_prob");
            assert!(
                known.contains("bus_probe") && known.contains("model"),
                "{known}"
            );
        }
        other => panic!("{other:?}"),
    }
    let e = plan("restart = { tello_lnk = \"take_over\" }", "").unwrap_err();
    assert!(e.to_string().contains("launch.restart.tello_lnk"), "{e}");
    let e = plan("duration_s = -2.0", "").unwrap_err();
    assert!(e.to_string().contains("launch.duration_s"), "{e}");
    let e = RunPlan::new(&RunRequest {
        bin_dir: tmp.path().to_path_buf(),
        ..request(&mission(tmp.path(), "unused_", 1.0, "", ""))
    })
    .unwrap_err();
    assert!(
        matches!(&e, LaunchError::NotBuilt { name, .. } if name == "logger"),
        "{e}"
    );

    // A model that must come from elsewhere is not trained here.
    let config = mission(
        tmp.path(),
        "unused_",
        1.0,
        "",
        "[model]\npath = \"models/absent.safetensors\"\nmissing = \"require\"\n",
    );
    // The drone side of a split run keeps the rig's [model] but runs nothing that loads it.
    assert_eq!(
        ensure_model(&MissionFile::load(&config).unwrap(), &bin_dir()).unwrap(),
        None
    );
    let config = with_planner(&config);
    let e = ensure_model(&MissionFile::load(&config).unwrap(), &bin_dir()).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("absent.safetensors") && text.contains("require"),
        "{text}"
    );
    // One that exists is used as it is; a mission without [model] has none.
    let present = tmp.path().join("models/present.safetensors");
    std::fs::create_dir_all(present.parent().unwrap()).unwrap();
    std::fs::write(&present, b"not read here").unwrap();
    let config = mission(
        tmp.path(),
        "unused_",
        1.0,
        "",
        "[model]\npath = \"models/present.safetensors\"\n",
    );
    let config = with_planner(&config);
    let found = ensure_model(&MissionFile::load(&config).unwrap(), &bin_dir()).unwrap();
    assert_eq!(found, Some(present));
    let config = mission(tmp.path(), "unused_", 1.0, "", "");
    assert_eq!(
        ensure_model(&MissionFile::load(&config).unwrap(), &bin_dir()).unwrap(),
        None
    );
}

#[test]
fn a_models_data_is_cached_beside_the_models_directory_under_its_name() {
    assert_eq!(
        data_dir(Path::new("/w/models/latent.safetensors")),
        PathBuf::from("/w/data/latent")
    );
}

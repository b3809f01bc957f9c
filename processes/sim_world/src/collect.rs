//! `sim_world collect`: flies smoothed random commands in lockstep, in process, and writes one
//! dataset per string length in the logger's format, with the true latent label in the
//! file's metadata. Episodes are separated by `TaskEvent`s (`PathStart`, epoch = episode).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use flight_log::dataset_record::{LATENT_KEY, SOURCE_KEY, SOURCE_SIMULATOR};
use flight_log::{LogWriter, RunMetadata, RUN_METADATA};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use runtime::config::{ClockConfig, MissionFile};
use shared_types::topics::{
    DRONE_TELEMETRY, PAYLOAD_OBSERVATION, SIM_GROUND_TRUTH, TASK_EVENT, VELOCITY_COMMAND,
};
use shared_types::{
    CommandSource, DroneTelemetry, PayloadObservation, SimGroundTruth, TaskEvent, TaskEventKind,
    Text32, TrackState, VelocityCommand,
};
use sim::{NoiseStreams, RandomExplorer, SimWorld};

use crate::config::SimWorldConfig;

pub use flight_log::DATASET_METADATA;

/// Where and how datasets are written (shared by `collect` and `collect-quad`).
#[derive(Debug, Clone, clap::Args)]
pub struct OutputArgs {
    /// Directory for the datasets, relative to the working directory.
    #[arg(long, default_value = "data")]
    pub out_dir: PathBuf,
    /// Seed (default: `[launch] seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Replace datasets that already exist.
    #[arg(long)]
    pub force: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Flags of `sim_world collect`.
#[derive(Debug, Clone, clap::Args)]
pub struct CollectArgs {
    /// Output directory, seed, overwrite, progress bar.
    #[command(flatten)]
    pub output: OutputArgs,
    /// Episodes per string length.
    #[arg(long, default_value_t = 67)]
    pub episodes: u32,
    /// Ticks (0.25 s each) per episode.
    #[arg(long, default_value_t = 150)]
    pub ticks: u32,
    /// String lengths to collect, in metres.
    #[arg(long, value_delimiter = ',', default_values_t = [0.18, 0.30])]
    pub lengths_m: Vec<f64>,
    /// The latent label of each length, in the same order.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, default_values_t = [-1.0, 1.0])]
    pub labels: Vec<f32>,
    /// Which tasks: `lengths` (one dataset per `--lengths-m`, the mission's payload mass,
    /// 1-D labels), `family` (`--family-tasks` payloads drawn over 10–50 cm × 5–40 g,
    /// one dataset each, 2-D labels: length and mass scaled to ±1) or `empty` (no payload,
    /// 2-D label of 0 cm and 0 g on the family's scale).
    #[arg(long, value_enum, default_value_t = TaskSet::Lengths)]
    pub tasks: TaskSet,
    /// Payloads drawn from the family (`--tasks family`).
    #[arg(long, default_value_t = 12)]
    pub family_tasks: usize,
}

/// The task sets `collect` knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TaskSet {
    /// One dataset per string length, 1-D labels.
    Lengths,
    /// Payloads drawn over the task family (`sim::TaskFamily`), 2-D labels.
    Family,
    /// No payload, labelled as a 0 cm string with 0 g on the family's 2-D scale (outside
    /// its ±1: a model that knows the family and the empty drone, for pickup and dropoff).
    Empty,
}

/// One task to collect: a payload, its label, the dataset's name.
#[derive(Debug, Clone)]
struct CollectTask {
    /// The part of the file name that names the task (`18cm`, `task03-27cm-12g`).
    name: String,
    length_m: f64,
    mass_kg: f64,
    label: Vec<f32>,
}

/// The tasks of `args` on the mission's payload.
fn tasks(args: &CollectArgs, cfg: &SimWorldConfig, seed: u64) -> anyhow::Result<Vec<CollectTask>> {
    match args.tasks {
        TaskSet::Lengths => {
            if args.lengths_m.len() != args.labels.len() {
                bail!(
                    "--lengths-m has {} values but --labels has {}: give one label per length",
                    args.lengths_m.len(),
                    args.labels.len()
                );
            }
            Ok(args
                .lengths_m
                .iter()
                .zip(&args.labels)
                .map(|(&l, &label)| CollectTask {
                    name: format!("{:.0}cm", l * 100.0),
                    length_m: l,
                    mass_kg: cfg.world.drone.payload_mass_kg,
                    label: vec![label],
                })
                .collect())
        }
        TaskSet::Family => {
            if args.family_tasks == 0 {
                bail!("--family-tasks must be at least 1");
            }
            let family = sim::TaskFamily::default();
            let mut rng = ChaCha8Rng::seed_from_u64(mix(seed ^ 0x7461_736b));
            Ok(family
                .sample(args.family_tasks, &mut rng)
                .iter()
                .enumerate()
                .map(|(i, t)| CollectTask {
                    name: format!(
                        "task{i:02}-{:.0}cm-{:.0}g",
                        t.string_length_m * 100.0,
                        t.payload_mass_kg * 1000.0
                    ),
                    length_m: t.string_length_m,
                    mass_kg: t.payload_mass_kg,
                    label: family.label(t).to_vec(),
                })
                .collect())
        }
        TaskSet::Empty => {
            let none = sim::Task {
                string_length_m: 0.0,
                payload_mass_kg: 0.0,
            };
            Ok(vec![CollectTask {
                name: "empty".to_owned(),
                length_m: 0.0,
                mass_kg: 0.0,
                label: sim::TaskFamily::default().label(&none).to_vec(),
            }])
        }
    }
}

/// One dataset written.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// The file.
    pub path: PathBuf,
    /// Transitions (ticks) in it.
    pub transitions: u64,
    /// Ticks at which the payload was not tracked.
    pub untracked: u64,
}

/// SplitMix64: derives independent episode seeds from the run's seed.
pub(crate) fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Writes the datasets; returns what was written.
pub fn collect(
    args: &CollectArgs,
    cfg: &SimWorldConfig,
    clock: &ClockConfig,
    mission: &MissionFile,
    seed: u64,
) -> anyhow::Result<Vec<Dataset>> {
    let tasks = tasks(args, cfg, seed)?;
    if args.episodes == 0 || args.ticks == 0 {
        bail!("--episodes and --ticks must be at least 1");
    }
    std::fs::create_dir_all(&args.output.out_dir)
        .with_context(|| format!("creating {}", args.output.out_dir.display()))?;
    let bar = progress_bar(
        u64::from(args.episodes) * tasks.len() as u64,
        args.output.quiet,
    );
    let mut written = Vec::new();
    for (d, task) in tasks.iter().enumerate() {
        let path = args
            .output
            .out_dir
            .join(format!("collect-{}-seed{seed}.mcap", task.name));
        make_room(&path, args.output.force)?;
        bar.set_message(task.name.clone());
        let dataset = collect_one(args, cfg, clock, mission, seed, d as u64, task, &path, &bar)
            .with_context(|| format!("collecting {}", path.display()))?;
        written.push(dataset);
    }
    bar.finish_and_clear();
    Ok(written)
}

/// A progress bar over `episodes`, hidden when `quiet`.
pub(crate) fn progress_bar(episodes: u64, quiet: bool) -> indicatif::ProgressBar {
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(episodes)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "collect {msg} [{bar:30}] {pos}/{len} episodes, eta {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar
}

/// Refuses to overwrite an existing dataset unless `force`, which removes it.
pub(crate) fn make_room(path: &Path, force: bool) -> anyhow::Result<()> {
    if path.exists() {
        if !force {
            bail!("{} exists: pass --force to replace it", path.display());
        }
        std::fs::remove_file(path).with_context(|| format!("removing {}", path.display()))?;
    }
    Ok(())
}

/// The `run` metadata record of a dataset.
pub(crate) fn run_metadata(mission: &MissionFile, seed: u64, tool: &str) -> RunMetadata {
    let mut run = RunMetadata::new();
    run.insert("config_path".into(), mission.path().display().to_string());
    run.insert("config".into(), mission.text().to_owned());
    run.insert("seed".into(), seed.to_string());
    run.insert("tool".into(), tool.to_owned());
    run
}

#[allow(clippy::too_many_arguments)]
fn collect_one(
    args: &CollectArgs,
    cfg: &SimWorldConfig,
    clock: &ClockConfig,
    mission: &MissionFile,
    seed: u64,
    index: u64,
    task: &CollectTask,
    path: &Path,
    bar: &indicatif::ProgressBar,
) -> anyhow::Result<Dataset> {
    let mut params = cfg.world.clone();
    params.drone.string_length_m = task.length_m;
    params.drone.payload_mass_kg = task.mass_kg;
    params.latent = task.label.clone();
    let mut log = LogWriter::create(path, 3)?;
    log.write_metadata(
        RUN_METADATA,
        &run_metadata(mission, seed, "sim_world collect"),
    )?;
    let mut meta = RunMetadata::new();
    meta.insert(
        LATENT_KEY.into(),
        flight_log::dataset_record::format_latent(&task.label),
    );
    meta.insert("string_length_m".into(), task.length_m.to_string());
    meta.insert("payload_mass_kg".into(), task.mass_kg.to_string());
    meta.insert("episodes".into(), args.episodes.to_string());
    meta.insert("ticks_per_episode".into(), args.ticks.to_string());
    meta.insert("period_s".into(), clock.period_s.to_string());
    meta.insert(SOURCE_KEY.into(), SOURCE_SIMULATOR.into());
    meta.insert("rig".into(), cfg.rig.name().into());
    meta.insert(
        "explorer".into(),
        format!("{:?}", cfg.explorer).to_lowercase(),
    );
    log.write_metadata(DATASET_METADATA, &meta)?;

    let obs_ch = log.add_topic::<PayloadObservation>(&PAYLOAD_OBSERVATION.info)?;
    let cmd_ch = log.add_topic::<VelocityCommand>(&VELOCITY_COMMAND.info)?;
    let tel_ch = log.add_topic::<DroneTelemetry>(&DRONE_TELEMETRY.info)?;
    let truth_ch = log.add_topic::<SimGroundTruth>(&SIM_GROUND_TRUTH.info)?;
    let task_ch = log.add_topic::<TaskEvent>(&TASK_EVENT.info)?;

    let period_ns = clock.period_ns();
    let mut step = 0u64;
    let mut offset_ns = 0u64;
    let mut untracked = 0u64;
    for episode in 0..args.episodes {
        let episode_seed = mix(seed ^ mix(index.wrapping_mul(1_000_003) + u64::from(episode)));
        let mut rng = ChaCha8Rng::seed_from_u64(episode_seed);
        // Start somewhere in view: x within ±0.6 m, depth ±0.3 m, height 1.0–1.5 m.
        params.start_pos_m = [
            rng.random_range(-0.6..=0.6),
            rng.random_range(-0.3..=0.3),
            rng.random_range(1.0..=1.5),
        ];
        let mut world = SimWorld::new(params.clone(), episode_seed)?;
        world.advance(Vector3::zeros(), cfg.settle_s, |_| {});
        let origin_ns = offset_ns.saturating_sub(world.time_ns());
        let mut explorer =
            RandomExplorer::new(cfg.explorer.params(), &NoiseStreams::new(episode_seed));

        let mut event = TaskEvent {
            kind: TaskEventKind::PathStart.to_wire(),
            task_epoch: episode,
            label: Text32::new("collect episode"),
            ..Default::default()
        };
        event.header.step = step;
        event.header.stamp_ns = origin_ns + world.time_ns();
        log.write(task_ch, &event, event.header.stamp_ns)?;
        for _ in 0..args.ticks {
            let t_ns = origin_ns + world.time_ns();
            let mut out = world.tick_output(step);
            out.observation.header.stamp_ns = t_ns;
            out.telemetry.header.stamp_ns = t_ns;
            out.truth.header.stamp_ns = t_ns;
            if out.observation.track() == Some(TrackState::None) {
                untracked += 1;
            }
            let c = explorer.next(&out.observation);
            let mut command = VelocityCommand {
                vx: c[0] as f32,
                vy: c[1] as f32,
                vz: c[2] as f32,
                obs_step: step,
                obs_frame_seq: out.observation.frame_seq,
                deadline_ns: t_ns + period_ns,
                source: CommandSource::Explorer.to_wire(),
                ..Default::default()
            };
            command.header.step = step;
            command.header.stamp_ns = t_ns;
            log.write(obs_ch, &out.observation, t_ns)?;
            log.write(tel_ch, &out.telemetry, t_ns)?;
            log.write(truth_ch, &out.truth, t_ns)?;
            log.write(cmd_ch, &command, t_ns)?;
            world.advance_tick(Vector3::new(c[0], c[1], c[2]), clock.period_s, |_| {});
            step += 1;
        }
        offset_ns = origin_ns + world.time_ns() + period_ns;
        log.flush()?;
        bar.inc(1);
    }
    log.finish()?;
    Ok(Dataset {
        path: path.to_path_buf(),
        transitions: step,
        untracked,
    })
}

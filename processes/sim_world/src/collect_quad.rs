//! `sim_world collect-quad`: the report's mass experiment data, 12-D quadcopter episodes of
//! smoothed random actions per payload mass, one labelled dataset per mass.

use anyhow::{bail, Context};
use flight_log::{ChannelId, LogWriter, RunMetadata, RUN_METADATA};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use runtime::config::MissionFile;
use shared_types::topics::{SIM_QUADCOPTER, TASK_EVENT};
use shared_types::{QuadcopterSample, TaskEvent, TaskEventKind, Text32};
use sim::{Quadcopter, QuadcopterParams};

use crate::collect::{
    make_room, mix, progress_bar, run_metadata, Dataset, OutputArgs, DATASET_METADATA,
};

/// Flags of `sim_world collect-quad`.
#[derive(Debug, Clone, clap::Args)]
pub struct CollectQuadArgs {
    /// Output directory, seed, overwrite, progress bar.
    #[command(flatten)]
    pub output: OutputArgs,
    /// Episodes per payload mass.
    #[arg(long, default_value_t = 50)]
    pub episodes: u32,
    /// Control steps per episode.
    #[arg(long, default_value_t = 150)]
    pub steps: u32,
    /// Control period.
    #[arg(long, default_value_t = 0.05)]
    pub period_s: f64,
    /// Extra payload masses, in kg.
    #[arg(long, value_delimiter = ',', default_values_t = [0.0, 0.05, 0.1])]
    pub masses_kg: Vec<f64>,
    /// The latent label of each mass, in the same order.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, default_values_t = [-1.0, 0.0, 1.0])]
    pub labels: Vec<f32>,
}

/// Physics step inside a control period.
const SUBSTEP_S: f64 = 0.001;

/// Writes one dataset per mass.
pub fn collect_quad(
    args: &CollectQuadArgs,
    mission: &MissionFile,
    seed: u64,
) -> anyhow::Result<Vec<Dataset>> {
    if args.masses_kg.len() != args.labels.len() {
        bail!(
            "--masses-kg has {} values but --labels has {}: give one label per mass",
            args.masses_kg.len(),
            args.labels.len()
        );
    }
    if args.episodes == 0 || args.steps == 0 || !(args.period_s > 0.0 && args.period_s <= 1.0) {
        bail!("--episodes and --steps must be at least 1 and --period-s in (0, 1]");
    }
    std::fs::create_dir_all(&args.output.out_dir)
        .with_context(|| format!("creating {}", args.output.out_dir.display()))?;
    let bar = progress_bar(
        u64::from(args.episodes) * args.masses_kg.len() as u64,
        args.output.quiet,
    );
    let mut written = Vec::new();
    for (d, (&mass, &label)) in args.masses_kg.iter().zip(&args.labels).enumerate() {
        let path = args.output.out_dir.join(format!(
            "collect-quad-{:.0}g-seed{seed}.mcap",
            mass * 1000.0
        ));
        make_room(&path, args.output.force)?;
        bar.set_message(format!("{:.0} g", mass * 1000.0));
        let params = QuadcopterParams {
            payload_mass_kg: mass,
            ..Default::default()
        };
        params
            .validate()
            .with_context(|| format!("payload {mass} kg"))?;
        let (mut log, channels) = open_dataset(&path, args, mission, seed, mass, label)?;
        let mut step = 0u64;
        for episode in 0..args.episodes {
            let episode_seed =
                mix(seed ^ mix((d as u64).wrapping_mul(1_000_003) + u64::from(episode)));
            let quad = Quadcopter::hovering(params.clone(), Vector3::new(0.0, 0.0, 1.0))?;
            let flight = Episode {
                quad,
                rng: ChaCha8Rng::seed_from_u64(episode_seed),
                mass,
                label,
            };
            step = flight.fly(&mut log, channels, args, episode, step)?;
            log.flush()?;
            bar.inc(1);
        }
        log.finish()?;
        written.push(Dataset {
            path,
            transitions: step,
            untracked: 0,
        });
    }
    bar.finish_and_clear();
    Ok(written)
}

/// Creates the dataset file of one mass, its metadata written; the sample and task-event
/// channels.
fn open_dataset(
    path: &std::path::Path,
    args: &CollectQuadArgs,
    mission: &MissionFile,
    seed: u64,
    mass: f64,
    label: f32,
) -> anyhow::Result<(LogWriter, (ChannelId, ChannelId))> {
    let mut log = LogWriter::create(path, 3)?;
    log.write_metadata(
        RUN_METADATA,
        &run_metadata(mission, seed, "sim_world collect-quad"),
    )?;
    let mut meta = RunMetadata::new();
    meta.insert("latent".into(), label.to_string());
    meta.insert("payload_mass_kg".into(), mass.to_string());
    meta.insert("episodes".into(), args.episodes.to_string());
    meta.insert("ticks_per_episode".into(), args.steps.to_string());
    meta.insert("period_s".into(), args.period_s.to_string());
    meta.insert("source".into(), "simulator (12-D quadcopter)".into());
    log.write_metadata(DATASET_METADATA, &meta)?;
    let sample_ch = log.add_topic::<QuadcopterSample>(&SIM_QUADCOPTER.info)?;
    let task_ch = log.add_topic::<TaskEvent>(&TASK_EVENT.info)?;
    Ok((log, (sample_ch, task_ch)))
}

/// One episode of one mass: the quadcopter and its set-point stream.
struct Episode {
    quad: Quadcopter,
    rng: ChaCha8Rng,
    mass: f64,
    label: f32,
}

impl Episode {
    /// Flies `args.steps` ticks from tick `step`, logging each sample after the episode's
    /// start event; the next tick.
    fn fly(
        mut self,
        log: &mut LogWriter,
        (sample_ch, task_ch): (ChannelId, ChannelId),
        args: &CollectQuadArgs,
        episode: u32,
        mut step: u64,
    ) -> anyhow::Result<u64> {
        let period_ns = (args.period_s * 1e9).round() as u64;
        let substeps = (args.period_s / SUBSTEP_S).round().max(1.0) as usize;
        let t0 = step * period_ns;
        let mut event = TaskEvent {
            kind: TaskEventKind::PathStart.to_wire(),
            task_epoch: episode,
            label: Text32::new("collect-quad episode"),
            ..Default::default()
        };
        event.header.step = step;
        event.header.stamp_ns = t0;
        log.write(task_ch, &event, t0)?;
        let params = self.quad.params().clone();
        let (max_tilt, max_yaw) = (params.max_tilt_rad, params.max_yaw_rate_rad_s);
        let mut action = [0.0f64; 3];
        for _ in 0..args.steps {
            // Smoothed random set-points within 80 % of the limits.
            let target = [
                self.rng.random_range(-0.8..=0.8) * max_tilt,
                self.rng.random_range(-0.8..=0.8) * max_tilt,
                self.rng.random_range(-0.8..=0.8) * max_yaw,
            ];
            for (a, t) in action.iter_mut().zip(target) {
                *a = 0.6 * *a + 0.4 * t;
            }
            let x = self.quad.state().physical();
            let f = |i: usize| [x[i] as f32, x[i + 1] as f32, x[i + 2] as f32];
            let mut sample = QuadcopterSample {
                pos_m: f(0),
                vel_mps: f(3),
                euler_rad: f(6),
                rates_rad_s: f(9),
                action: [action[0] as f32, action[1] as f32, action[2] as f32],
                payload_mass_kg: self.mass as f32,
                latent: [self.label, 0.0, 0.0, 0.0],
                ..Default::default()
            };
            sample.header.step = step;
            sample.header.stamp_ns = step * period_ns;
            log.write(sample_ch, &sample, sample.header.stamp_ns)?;
            for _ in 0..substeps {
                self.quad.step(action, SUBSTEP_S);
            }
            step += 1;
        }
        Ok(step)
    }
}

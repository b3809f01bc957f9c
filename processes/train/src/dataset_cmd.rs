//! `train dataset check|label`: whether a log can be trained on, and writing its latent
//! label into it, so that a flight recorded by the logger (an explorer's, or flown by hand)
//! becomes a dataset like `sim_world collect`'s.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context};
use clap::{Subcommand, ValueEnum};
use flight_log::dataset_record::{format_latent, LATENT_KEY, NAME_KEY, SOURCE_KEY};
use flight_log::RunMetadata;
use train::dataset::{self, Source, DATASET_METADATA};

/// The subcommands of `train`.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Check logs as datasets, or write a log's latent label into it.
    #[command(subcommand)]
    Dataset(DatasetCommand),
}

/// `train dataset ...`.
#[derive(Debug, Subcommand)]
pub enum DatasetCommand {
    /// Print what each log holds as a dataset (label, source, episodes, ticks); exit 1 if any
    /// cannot be trained on, saying why.
    Check {
        /// The logs.
        #[arg(required = true)]
        logs: Vec<PathBuf>,
        /// Check them as labelled so (for logs without a `dataset` record).
        #[arg(long, allow_hyphen_values = true, value_parser = super::parse_label)]
        label: Option<super::Label>,
    },
    /// Write a `dataset` record (latent label, task name, source) into a log. In place
    /// (through a new file renamed over the log) unless `--out`.
    Label {
        /// The log.
        log: PathBuf,
        /// The latent label (comma-separated for more than one dimension).
        #[arg(long, allow_hyphen_values = true, value_parser = super::parse_label)]
        latent: super::Label,
        /// The task's name (default: the file's name).
        #[arg(long)]
        name: Option<String>,
        /// Where it was flown (default: `simulator` if the log has the simulator's ground
        /// truth, else `real`).
        #[arg(long, value_enum)]
        source: Option<SourceArg>,
        /// Write the labelled log here instead (it must not exist).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace a label the log already has.
        #[arg(long)]
        force: bool,
    },
}

/// `--source`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SourceArg {
    /// Flown in the simulator.
    Simulator,
    /// Flown on the rig.
    Real,
}

/// Runs a subcommand.
pub fn run(command: &Command) -> anyhow::Result<ExitCode> {
    match command {
        Command::Dataset(DatasetCommand::Check { logs, label }) => {
            Ok(check(logs, label.as_ref().map(|l| l.0.as_slice())))
        }
        Command::Dataset(DatasetCommand::Label {
            log,
            latent,
            name,
            source,
            out,
            force,
        }) => {
            let request = LabelRequest {
                latent: &latent.0,
                name: name.as_deref(),
                source: source.map(|s| match s {
                    SourceArg::Simulator => Source::Simulator,
                    SourceArg::Real => Source::Real,
                }),
                force: *force,
            };
            label(log, out.as_deref(), &request)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// Prints each log's verdict; failure if any cannot be trained on.
fn check(logs: &[PathBuf], label: Option<&[f32]>) -> ExitCode {
    let mut ok = true;
    for log in logs {
        match dataset::read(log, label) {
            Ok(d) => {
                let c = d.counts;
                println!(
                    "{}: a dataset: label {:?}, {}, {} episodes, {} ticks ({} untracked), \
                     {} commands; cut at {} missed ticks and {} lost observations",
                    log.display(),
                    d.label,
                    d.source.name(),
                    d.episodes.len(),
                    d.ticks(),
                    c.untracked,
                    c.commands,
                    c.gaps,
                    c.missing_observation
                );
            }
            Err(e) => {
                ok = false;
                println!("{}: not a dataset: {e}", log.display());
            }
        }
    }
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

/// What `label` writes.
struct LabelRequest<'a> {
    latent: &'a [f32],
    name: Option<&'a str>,
    source: Option<Source>,
    force: bool,
}

/// Writes the `dataset` record of `request` into `log` (or a copy at `out`).
fn label(log: &Path, out: Option<&Path>, request: &LabelRequest<'_>) -> anyhow::Result<()> {
    if request.latent.is_empty() {
        bail!("--latent needs at least one number");
    }
    let summary = flight_log::read_log(log, |_| {})?;
    let mut record: RunMetadata = summary
        .metadata
        .get(DATASET_METADATA)
        .cloned()
        .unwrap_or_default();
    let own = dataset::label_and_name(&record, log)
        .ok()
        .map(|(own, _)| own);
    if let Some(own) = own.as_ref().filter(|own| own.as_slice() != request.latent) {
        if !request.force {
            bail!(
                "{} is already labelled {own:?}: pass --force to relabel it {:?}",
                log.display(),
                request.latent
            );
        }
    }
    // Only a log that trains is labelled: it has commands paired with observations (read
    // with the label it has, if any, else with the new one).
    let given = own.is_none().then_some(request.latent);
    let d = dataset::read(log, given).map_err(|e| anyhow::anyhow!("not labelled: {e}"))?;
    record.insert(LATENT_KEY.into(), format_latent(request.latent));
    let stem = log.file_stem().unwrap_or(log.as_os_str()).to_string_lossy();
    let name = request.name.map_or_else(
        || {
            record
                .get("name")
                .cloned()
                .unwrap_or_else(|| stem.into_owned())
        },
        str::to_owned,
    );
    record.insert(NAME_KEY.into(), name);
    let source = request.source.unwrap_or(d.source);
    record.insert(SOURCE_KEY.into(), source.name().into());
    write_labelled(
        log,
        out,
        &record,
        summary.complete && summary.damage.is_none(),
    )?;
    println!(
        "{}: labelled {:?} ({}, {} episodes, {} ticks)",
        out.unwrap_or(log).display(),
        request.latent,
        source.name(),
        d.episodes.len(),
        d.ticks()
    );
    Ok(())
}

/// The copy with `record`, at `out` or in place of `log` (a whole log only: a cut one keeps
/// its original, since the copy lacks its unreadable tail).
fn write_labelled(
    log: &Path,
    out: Option<&Path>,
    record: &RunMetadata,
    whole: bool,
) -> anyhow::Result<()> {
    if let Some(out) = out {
        flight_log::copy_with_metadata(log, out, DATASET_METADATA, record, 3)?;
        return Ok(());
    }
    if !whole {
        bail!(
            "{} is cut short (its writer did not finish it): a labelled copy would lack the \
             damaged tail, so it is not replaced; write the copy beside it with --out",
            log.display()
        );
    }
    let mut tmp = log.as_os_str().to_owned();
    tmp.push(".labelling");
    let tmp = PathBuf::from(tmp);
    if tmp.exists() {
        std::fs::remove_file(&tmp).with_context(|| format!("removing {}", tmp.display()))?;
    }
    let copied = flight_log::copy_with_metadata(log, &tmp, DATASET_METADATA, record, 3);
    if let Err(e) = copied {
        let _ = std::fs::remove_file(&tmp);
        return Err(e.into());
    }
    std::fs::rename(&tmp, log)
        .with_context(|| format!("replacing {} with its labelled copy", log.display()))
}

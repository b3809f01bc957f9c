//! `train`: reads datasets (mcap logs with a latent label), builds transitions with history,
//! trains the probabilistic ensemble (meta-training the latent posteriors when asked),
//! prints the hold-out NLL and per-dimension MSE, and writes a model file.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::{Parser, ValueEnum};
use mbrl::model::context_encoder::ContextEncoder;
use mbrl::model::ensemble_mlp::Activation;
use mbrl::model::history::{transitions, HistoryLayout};
use mbrl::model::latent::{LatentMode, LatentTraining};
use mbrl::model::model_file::{LatentKind, ModelFile, ModelMeta};
use mbrl::model::probabilistic_ensemble::ProbabilisticEnsemble;
use mbrl::model::trainer::{train, TrainConfig, TrainReport};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use train::dataset;
mod dataset_cmd;
mod report;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Latent {
    /// Latent mean held at each dataset's label (the report's method).
    Structured,
    /// Latent means learned freely.
    Unstructured,
    /// No latent ("MBRL with history" / "without history").
    None,
    /// Unstructured latent given by a context encoder of the task's transitions, trained
    /// with the ensemble (the PEARL / CaDM comparison; `[latent_estimator] method =
    /// "encoder"` uses it).
    Encoder,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Act {
    /// x · sigmoid(x) (PETS).
    Silu,
    /// max(0, x).
    Relu,
}

#[derive(Debug, Parser)]
#[command(
    about = "Train the latent-flight dynamics model from datasets",
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true
)]
struct Cli {
    /// Dataset files, one task each: logs of `sim_world collect`, or flights the logger
    /// recorded (an explorer's, or flown by hand), real or simulated.
    #[arg(long = "data", required = true)]
    data: Vec<PathBuf>,
    /// The latent label of the `--data` file before it (comma-separated for more than one
    /// dimension): labels a log that has no `dataset` record. A log's own label is kept; a
    /// different one given is an error.
    #[arg(long = "label", allow_hyphen_values = true, value_parser = parse_label)]
    label: Vec<Label>,
    /// Model file to write.
    #[arg(long, required = true)]
    out: Option<PathBuf>,
    /// Latent variant.
    #[arg(long, value_enum, default_value_t = Latent::Structured)]
    latent: Latent,
    /// Latent dimensions (structured: the labels' length).
    #[arg(long, default_value_t = 1)]
    latent_dims: usize,
    /// Past observations and actions in the input (0: without history).
    #[arg(long, default_value_t = 10)]
    history: usize,
    /// Ensemble members.
    #[arg(long, default_value_t = 5)]
    members: usize,
    /// Hidden layer widths.
    #[arg(long, value_delimiter = ',', default_values_t = [200, 200, 200])]
    hidden: Vec<usize>,
    /// Hidden non-linearity.
    #[arg(long, value_enum, default_value_t = Act::Silu)]
    activation: Act,
    /// Upper limit of epochs.
    #[arg(long, default_value_t = 200)]
    epochs: usize,
    /// Epochs without hold-out improvement before stopping.
    #[arg(long, default_value_t = 8)]
    patience: usize,
    /// Rows per member per step.
    #[arg(long, default_value_t = 256)]
    batch: usize,
    /// Adam step size.
    #[arg(long, default_value_t = 1e-3)]
    lr: f32,
    /// KL weight of the ELBO.
    #[arg(long, default_value_t = 0.1)]
    beta: f32,
    /// History dropout: the share of training rows whose history is blanked (set to its
    /// mean), so the model must also predict from z alone.
    #[arg(long, default_value_t = 0.0)]
    history_dropout: f32,
    /// `--latent encoder`: hidden widths of the context encoder.
    #[arg(long, value_delimiter = ',', default_values_t = [64, 64])]
    encoder_hidden: Vec<usize>,
    /// `--latent encoder`: the largest context (transitions of one task) a training step
    /// encodes; each step draws a size from 1 to it.
    #[arg(long, default_value_t = 64)]
    context_rows: usize,
    /// Seed of initialisation, split, bootstrap and latent samples.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Check or label datasets instead of training.
    #[command(subcommand)]
    command: Option<dataset_cmd::Command>,
    /// Each `--label`'s `--data` file (an index into `data`); filled after parsing.
    #[arg(skip)]
    labelled: Vec<usize>,
}

/// A latent label as given on the command line (one value, however many dimensions).
#[derive(Debug, Clone, PartialEq)]
struct Label(Vec<f32>);

/// A latent label: numbers separated by commas.
fn parse_label(text: &str) -> Result<Label, String> {
    flight_log::dataset_record::parse_latent(text).map(Label)
}

/// Which `--data` each `--label` follows: an error names a label before any file, or a
/// second label for one file.
fn labelled_files(m: &clap::ArgMatches) -> Result<Vec<usize>, String> {
    let data: Vec<usize> = m
        .indices_of("data")
        .map(Iterator::collect)
        .unwrap_or_default();
    let mut owners = Vec::new();
    for (n, at) in m.indices_of("label").into_iter().flatten().enumerate() {
        let Some(file) = data.iter().rposition(|&d| d < at) else {
            return Err(format!(
                "--label number {} comes before any --data: put each label after its file",
                n + 1
            ));
        };
        if owners.contains(&file) {
            return Err(format!("--data file {} has two --label", file + 1));
        }
        owners.push(file);
    }
    Ok(owners)
}

fn main() -> ExitCode {
    let matches = <Cli as clap::CommandFactory>::command().get_matches();
    let mut cli = match <Cli as clap::FromArgMatches>::from_arg_matches(&matches) {
        Ok(cli) => cli,
        Err(e) => e.exit(),
    };
    match labelled_files(&matches) {
        Ok(l) => cli.labelled = l,
        Err(e) => {
            <Cli as clap::CommandFactory>::command()
                .error(clap::error::ErrorKind::ArgumentConflict, e)
                .exit();
        }
    }
    runtime::process_main(|| match &cli.command {
        Some(command) => dataset_cmd::run(command),
        None => run(&cli).map(|()| ExitCode::SUCCESS),
    })
}

/// Reads the `--data` files, each with its `--label` if it has one.
fn read_datasets(cli: &Cli) -> anyhow::Result<Vec<dataset::Dataset>> {
    let mut labels: Vec<Option<&[f32]>> = vec![None; cli.data.len()];
    for (file, label) in cli.labelled.iter().zip(&cli.label) {
        labels[*file] = Some(&label.0);
    }
    Ok(cli
        .data
        .iter()
        .zip(labels)
        .map(|(p, l)| dataset::read(p, l))
        .collect::<Result<Vec<_>, _>>()?)
}

fn run(cli: &Cli) -> anyhow::Result<()> {
    let out = cli.out.clone().context("--out is required")?;
    let sets = read_datasets(cli)?;
    report::print_sources(&sets);
    let layout = HistoryLayout {
        obs_history: cli.history,
        action_history: cli.history,
    };
    let episodes: Vec<_> = sets
        .iter()
        .enumerate()
        .flat_map(|(task, s)| s.episodes.iter().map(move |e| (e.clone(), task as u32)))
        .collect();
    let data = transitions(layout, &episodes);
    let latent = latent_training(cli, &sets)?;
    let dz = latent.as_ref().map_or(0, |l| l.dims);
    let mut model = new_model(cli, layout, dz);
    let cfg = TrainConfig {
        batch_size: cli.batch,
        max_epochs: cli.epochs,
        lr: cli.lr,
        patience: cli.patience,
        elites: cli.members.min(5),
        seed: cli.seed,
        latent,
        history_dropout: cli.history_dropout,
        history_columns: layout.history_columns(),
        context_rows: cli.context_rows,
        ..Default::default()
    };
    println!(
        "train: {} datasets, {} episodes, {} transitions, input {} (history {}, latent {dz}), {} members of {:?}",
        sets.len(),
        episodes.len(),
        data.rows(),
        model.input_dim(),
        cli.history,
        cli.members,
        cli.hidden
    );
    let report = train_with_progress(cli, &mut model, &data, &cfg)?;
    let latents = print_latents(&sets, &model);
    let file = model_file(cli, layout, &sets, &data, &report, latents, model);
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    file.save(&out)?;
    for (path, rmse) in report::prediction_report(&file.model, &data, &out, 2000)? {
        println!(
            "prediction plot {} (one-step RMS {rmse:.3})",
            path.display()
        );
    }
    report::print_source_errors(&file.model, layout, &sets);
    println!("model: {}", out.display());
    Ok(())
}

/// The latent meta-training `--latent` asks for (structured: the datasets' labels).
fn latent_training(cli: &Cli, sets: &[dataset::Dataset]) -> anyhow::Result<Option<LatentTraining>> {
    Ok(match cli.latent {
        Latent::None => None,
        Latent::Structured => {
            for s in sets {
                if s.label.len() != cli.latent_dims {
                    bail!(
                        "{}: label {:?} has {} dimensions, --latent-dims is {}",
                        s.name,
                        s.label,
                        s.label.len(),
                        cli.latent_dims
                    );
                }
            }
            Some(LatentTraining {
                dims: cli.latent_dims,
                mode: LatentMode::Structured {
                    labels: sets.iter().map(|s| s.label.clone()).collect(),
                },
                beta: cli.beta,
            })
        }
        Latent::Unstructured | Latent::Encoder => Some(LatentTraining {
            dims: cli.latent_dims,
            mode: LatentMode::Unstructured { tasks: sets.len() },
            beta: cli.beta,
        }),
    })
}

/// The untrained ensemble (and context encoder), initialised from `--seed`.
fn new_model(cli: &Cli, layout: HistoryLayout, dz: usize) -> ProbabilisticEnsemble {
    let mut rng = ChaCha8Rng::seed_from_u64(cli.seed);
    let mut model = ProbabilisticEnsemble::new(
        cli.members,
        layout.feature_dim() + dz,
        cli.hidden.clone(),
        mbrl::model::history::OBS_DIM,
        match cli.activation {
            Act::Silu => Activation::Silu,
            Act::Relu => Activation::Relu,
        },
        || rng.random(),
    )
    .with_latent(dz);
    let activation = model.net.shape().activation;
    if cli.latent == Latent::Encoder {
        model.encoder = Some(ContextEncoder::new(
            layout.feature_dim(),
            mbrl::model::history::OBS_DIM,
            dz,
            cli.encoder_hidden.clone(),
            activation,
            || rng.random(),
        ));
    }
    model
}

/// Trains with a progress bar (hidden with `--quiet`) and prints the result.
fn train_with_progress(
    cli: &Cli,
    model: &mut ProbabilisticEnsemble,
    data: &mbrl::model::transitions::Transitions,
    cfg: &TrainConfig,
) -> anyhow::Result<TrainReport> {
    let bar = if cli.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(cli.epochs as u64)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "train [{bar:30}] epoch {pos}/{len} {msg} ({elapsed})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let start = Instant::now();
    let report = train(model, data, cfg, |e| {
        bar.set_position(e.epoch as u64);
        bar.set_message(format!(
            "hold-out NLL {:.3}, MSE {:.2e}",
            e.holdout_nll, e.holdout_mse
        ));
    })
    .context("training")?;
    bar.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    println!(
        "trained {} epochs in {secs:.1} s ({:.0} transitions/s per epoch); best epoch {}",
        report.epochs,
        (report.split.0 * report.epochs) as f64 / secs,
        report.best_epoch
    );
    println!(
        "hold-out NLL {:.4} (elites {:?})",
        report.holdout_nll, report.elites
    );
    for (name, mse) in ["u", "v", "area"].iter().zip(&report.holdout_mse_per_dim) {
        println!("hold-out MSE {name:>4} {mse:.3e}");
    }
    Ok(report)
}

/// Prints each task's learnt posterior; the same as JSON, for the model's metadata.
fn print_latents(
    sets: &[dataset::Dataset],
    model: &ProbabilisticEnsemble,
) -> Vec<serde_json::Value> {
    let mut latents = Vec::new();
    for (s, q) in sets.iter().zip(&model.latents) {
        let sigma: Vec<f32> = (0..q.dims()).map(|i| q.sigma(i)).collect();
        println!("latent {}: mean {:?} sigma {sigma:?}", s.name, q.mean);
        latents.push(serde_json::json!({"task": s.name, "mean": q.mean, "sigma": sigma}));
    }
    latents
}

/// The model file: the trained model and what it was trained on, how.
fn model_file(
    cli: &Cli,
    layout: HistoryLayout,
    sets: &[dataset::Dataset],
    data: &mbrl::model::transitions::Transitions,
    report: &TrainReport,
    latents: Vec<serde_json::Value>,
    model: ProbabilisticEnsemble,
) -> ModelFile {
    let hash = sets.iter().fold(0u64, |h, s| h.rotate_left(5) ^ s.hash);
    let dz = model.latent_dims;
    ModelFile {
        history: layout,
        meta: ModelMeta {
            latent_mode: match cli.latent {
                Latent::Structured => LatentKind::Structured,
                Latent::Unstructured => LatentKind::Unstructured,
                Latent::None => LatentKind::None,
                Latent::Encoder => LatentKind::Encoder,
            },
            tasks: if dz > 0 {
                sets.iter().map(|s| s.name.clone()).collect()
            } else {
                Vec::new()
            },
            training: serde_json::json!({
                "datasets": cli.data.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
                "labels": sets.iter().map(|s| s.label.clone()).collect::<Vec<_>>(),
                "sources": sets.iter().map(|s| s.source.name()).collect::<Vec<_>>(),
                "transitions": data.rows(),
                "epochs": report.epochs,
                "best_epoch": report.best_epoch,
                "holdout_nll": report.holdout_nll,
                "holdout_mse_per_dim": report.holdout_mse_per_dim,
                "batch": cli.batch,
                "lr": cli.lr,
                "beta": cli.beta,
                "seed": cli.seed,
                "patience": cli.patience,
                "history_dropout": cli.history_dropout,
                "context_rows": (cli.latent == Latent::Encoder).then_some(cli.context_rows),
                "latents": latents,
            }),
            dataset_hash: format!("{hash:016x}"),
            ..Default::default()
        },
        model,
    }
}

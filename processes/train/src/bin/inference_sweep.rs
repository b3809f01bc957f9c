//! `inference_sweep`: online latent inference replayed on recorded episodes of known tasks
//! (datasets not used in training), tick by tick as the estimator runs it — the rows the
//! estimator's window would hold, a fixed number of steps per tick — for a set of Adam step
//! sizes and second-moment decays, and for the exact grid posterior. Reports, per setting,
//! how fast the estimate gets within the tolerance of the label: first entry and within for
//! good (median over episodes), the share of episodes within at the end, and the error
//! there.
//!
//! `cargo run --release -p train --bin inference_sweep -- --model models/latent.safetensors
//!  --data heldout/collect-18cm-seed2.mcap --data heldout/collect-30cm-seed2.mcap`
//!
//! Prints a markdown table (written to `--out` too) and last
//! `BENCH inference_sweep best_lr=… best_beta2=… first_within_median_s=… grid_first_within_median_s=…`.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use mbrl::model::grid_posterior::rows_nll;
use mbrl::model::history::transitions;
use mbrl::model::model_file::ModelFile;
use mbrl::model::online_posterior::{InferenceConfig, InferenceMethod, OnlinePosterior};
use mbrl::model::task_window::TaskWindow;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use train::dataset::{self, Dataset};

/// Seconds per tick.
const TICK_S: f64 = shared_types::CONTROL_PERIOD_NS as f64 * 1e-9;
/// Ticks before the distance to the exact posterior is scored (5 s).
const SETTLE_TICKS: usize = 20;

#[derive(Debug, Parser)]
#[command(about = "Replay online latent inference on recorded episodes for a set of settings")]
struct Cli {
    /// The latent model.
    #[arg(long)]
    model: PathBuf,
    /// Datasets of known tasks (their labels are the truth).
    #[arg(long = "data", required = true)]
    data: Vec<PathBuf>,
    /// Adam step sizes.
    #[arg(long, value_delimiter = ',', default_values_t = [0.003, 0.01, 0.02, 0.05, 0.1])]
    lr: Vec<f32>,
    /// Adam second-moment decays.
    #[arg(long, value_delimiter = ',', default_values_t = [0.9, 0.999])]
    beta2: Vec<f32>,
    /// Variational steps per tick (what the estimator fits in its budget).
    #[arg(long, default_value_t = 25)]
    steps_per_tick: u64,
    /// Window (rows kept).
    #[arg(long, default_value_t = 400)]
    window: usize,
    /// Episodes per dataset (from the first).
    #[arg(long, default_value_t = 8)]
    episodes: usize,
    /// Ticks per episode (from its start).
    #[arg(long, default_value_t = 120)]
    ticks: usize,
    /// Distance from the label (per dimension) that counts as converged.
    #[arg(long, default_value_t = 0.25)]
    tolerance: f32,
    /// Markdown report.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Grid points per latent dimension (at most 2048 in all: e.g. 31 for 2-D z).
    #[arg(long, default_value_t = InferenceConfig::default().grid_points)]
    grid_points: usize,
    /// The likelihood's Huber threshold (predicted σ; inf: Gaussian).
    #[arg(long, default_value_t = f32::INFINITY)]
    huber_k: f32,
    /// The grid's convergence and the evidence as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Only the grid posterior (the reference: what the model's likelihood says).
    #[arg(long)]
    grid_only: bool,
    /// Print each tick's estimate (mean, σ) of every episode to stderr.
    #[arg(long)]
    trace: bool,
}

/// One episode's convergence.
struct Run {
    /// First tick within the tolerance.
    first: Option<usize>,
    /// First tick from which it stays within.
    good: Option<usize>,
    /// The error at the last tick.
    last_error: f32,
    /// Median distance from the exact posterior's mean after the first 5 s.
    grid_gap: f32,
}

/// One setting's convergence over every episode.
struct Outcome {
    name: String,
    cfg: InferenceConfig,
    runs: Vec<Run>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    runtime::process_main(|| run(&cli).map(|()| ExitCode::SUCCESS))
}

fn run(cli: &Cli) -> anyhow::Result<()> {
    let file = ModelFile::load(&cli.model)
        .with_context(|| format!("loading the model {}", cli.model.display()))?;
    anyhow::ensure!(
        file.model.latent_dims > 0,
        "{}: not a latent model",
        cli.model.display()
    );
    let sets = cli
        .data
        .iter()
        .map(|p| dataset::read(p, None))
        .collect::<Result<Vec<_>, _>>()?;
    let mut settings = vec![(
        "grid".to_string(),
        InferenceConfig {
            method: InferenceMethod::Grid,
            huber_k: cli.huber_k,
            grid_points: cli.grid_points,
            ..Default::default()
        },
    )];
    for &beta2 in cli.beta2.iter().filter(|_| !cli.grid_only) {
        for &lr in &cli.lr {
            settings.push((
                format!("variational lr {lr} β₂ {beta2}"),
                InferenceConfig {
                    lr,
                    adam_beta2: beta2,
                    huber_k: cli.huber_k,
                    ..Default::default()
                },
            ));
        }
    }
    // The grid is the first setting: the exact posterior, the reference of the others.
    let grid = replay_all(cli, &file, &sets, &settings[0].1)?;
    let mut outcomes = Vec::new();
    for (i, (name, cfg)) in settings.into_iter().enumerate() {
        let traces = if i == 0 {
            None
        } else {
            Some(replay_all(cli, &file, &sets, &cfg)?)
        };
        let runs = runs(
            traces.as_ref().unwrap_or(&grid),
            &grid,
            cli.tolerance,
            SETTLE_TICKS,
        );
        eprintln!("{name}: {}", summary(&runs));
        outcomes.push(Outcome { name, cfg, runs });
    }
    let evidence = evidence(&file, &sets, cli.huber_k);
    let mut report = report(cli, &file, &sets, &outcomes);
    if file.model.latent_dims > 1 {
        report.push_str(&per_dimension(&grid, cli.tolerance));
    }
    report.push_str(&evidence_markdown(&evidence));
    if let Some(path) = &cli.json {
        let text = json(&outcomes[0].runs, &evidence).to_string();
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    print!("{report}");
    if let Some(out) = &cli.out {
        std::fs::write(out, &report).with_context(|| format!("writing {}", out.display()))?;
    }
    let median_gap = |o: &Outcome| median_of(o.runs.iter().map(|r| r.grid_gap).collect());
    let grid_good = median(outcomes[0].runs.iter().map(|r| r.good));
    let Some(best) = outcomes
        .iter()
        .filter(|o| o.cfg.method == InferenceMethod::Variational)
        .min_by(|a, b| median_gap(a).total_cmp(&median_gap(b)))
    else {
        println!("BENCH inference_sweep grid_within_for_good_median_s={grid_good:.2}");
        return Ok(());
    };
    println!(
        "BENCH inference_sweep best_lr={} best_beta2={} gap_to_exact={:.3} within_for_good_median_s={:.2} grid_within_for_good_median_s={grid_good:.2}",
        best.cfg.lr,
        best.cfg.adam_beta2,
        median_gap(best),
        median(best.runs.iter().map(|r| r.good)),
    );
    Ok(())
}

/// The posterior means after each tick of one episode, with the episode's label.
struct Trace {
    label: Vec<f32>,
    means: Vec<Vec<f32>>,
}

/// Every episode of every dataset under one setting.
fn replay_all(
    cli: &Cli,
    file: &ModelFile,
    sets: &[Dataset],
    cfg: &InferenceConfig,
) -> anyhow::Result<Vec<Trace>> {
    let mut traces = Vec::new();
    for (d, set) in sets.iter().enumerate() {
        anyhow::ensure!(
            set.label.len() == file.model.latent_dims,
            "{}: a {}-D label for a {}-D latent",
            set.name,
            set.label.len(),
            file.model.latent_dims
        );
        for (e, episode) in set.episodes.iter().take(cli.episodes).enumerate() {
            let seed = (d as u64) << 32 | e as u64;
            traces.push(Trace {
                label: set.label.clone(),
                means: replay(cli, file, episode, cfg, seed)?,
            });
        }
    }
    Ok(traces)
}

/// The posterior's mean after each tick of `episode`.
fn replay(
    cli: &Cli,
    file: &ModelFile,
    episode: &[mbrl::model::history::Tick],
    cfg: &InferenceConfig,
    seed: u64,
) -> anyhow::Result<Vec<Vec<f32>>> {
    let model = &file.model;
    let mut q = OnlinePosterior::new(model, model.latent_dims, cfg)?;
    let mut window = TaskWindow::new(file.history, cli.window);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut means = Vec::with_capacity(cli.ticks);
    for (k, tick) in episode.iter().take(cli.ticks).enumerate() {
        window.observe(k as u64, tick.obs);
        q.fit(
            model,
            window.rows(),
            window.first_id(),
            &mut rng,
            cli.steps_per_tick,
            Duration::MAX,
        );
        let z = q.posterior();
        if cli.trace {
            let sigma: Vec<f32> = (0..z.dims()).map(|i| z.sigma(i)).collect();
            eprintln!(
                "trace {seed:x} tick {k} rows {} mean {:?} sigma {sigma:?}",
                window.len(),
                z.mean
            );
        }
        means.push(z.mean.clone());
        window.act(k as u64, tick.action);
    }
    Ok(means)
}

/// The largest per-dimension distance between two points.
fn distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// Each episode's convergence to its label, and the median distance to the exact (grid)
/// posterior's mean after the first `settle` ticks.
fn runs(traces: &[Trace], grid: &[Trace], tol: f32, settle: usize) -> Vec<Run> {
    traces
        .iter()
        .zip(grid)
        .map(|(t, g)| {
            let errors: Vec<f32> = t.means.iter().map(|m| distance(m, &t.label)).collect();
            let mut gaps: Vec<f32> = t
                .means
                .iter()
                .zip(&g.means)
                .skip(settle)
                .map(|(a, b)| distance(a, b))
                .collect();
            gaps.sort_by(f32::total_cmp);
            Run {
                grid_gap: gaps.get(gaps.len() / 2).copied().unwrap_or(f32::NAN),
                ..convergence(&errors, tol)
            }
        })
        .collect()
}

/// How an episode's errors approach `tol`.
fn convergence(errors: &[f32], tol: f32) -> Run {
    let good = match errors.iter().rposition(|&e| e > tol) {
        None => Some(0),
        Some(i) if i + 1 < errors.len() => Some(i + 1),
        Some(_) => None,
    };
    Run {
        first: errors.iter().position(|&e| e <= tol),
        good,
        last_error: errors.last().copied().unwrap_or(f32::NAN),
        grid_gap: 0.0,
    }
}

/// Median in seconds of ticks; an episode that never got there counts as never (∞).
fn median(ticks: impl Iterator<Item = Option<usize>>) -> f64 {
    let mut s: Vec<f64> = ticks
        .map(|t| t.map_or(f64::INFINITY, |t| (t + 1) as f64 * TICK_S))
        .collect();
    s.sort_by(f64::total_cmp);
    if s.is_empty() {
        return f64::NAN;
    }
    s[s.len() / 2]
}

/// The median of values.
fn median_of(mut v: Vec<f32>) -> f32 {
    v.sort_by(f32::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f32::NAN)
}

/// (first within, within for good, within at the end, last error, distance to the exact
/// posterior) as table cells.
fn cells(runs: &[Run]) -> [String; 5] {
    let within = runs.iter().filter(|r| r.good.is_some()).count();
    [
        format!("{:.2}", median(runs.iter().map(|r| r.first))),
        format!("{:.2}", median(runs.iter().map(|r| r.good))),
        format!("{within}/{}", runs.len()),
        format!(
            "{:.3}",
            median_of(runs.iter().map(|r| r.last_error).collect())
        ),
        format!(
            "{:.3}",
            median_of(runs.iter().map(|r| r.grid_gap).collect())
        ),
    ]
}

fn summary(runs: &[Run]) -> String {
    let [first, good, within, last, gap] = cells(runs);
    format!(
        "first within {first} s, for good {good} s, within at the end {within}, last error {last}, from the exact posterior {gap}"
    )
}

fn report(cli: &Cli, file: &ModelFile, sets: &[Dataset], outcomes: &[Outcome]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Online inference sweep\n");
    let _ =
        writeln!(
        s,
        "Model `{}` ({} training tasks: {}). Replayed on {} episode(s) × {} dataset(s) not used \
         in training ({}), the first {} ticks ({:.0} s) of each, window {} rows, {} variational \
         steps per tick of batch {}; converged = every latent dimension within {} of the label. \
         Times are medians over episodes, ∞ where over half never got there. The last column is \
         the inference's own error: the distance of its mean from the exact (grid) \
         posterior's, per tick after the first 5 s, median per episode, then over episodes; \
         the grid's own distance from the labels is the model's.\n",
        cli.model.display(),
        file.meta.tasks.len(),
        file.meta.tasks.join(", "),
        cli.episodes,
        sets.len(),
        sets.iter().map(|d| d.name.as_str()).collect::<Vec<_>>().join(", "),
        cli.ticks,
        cli.ticks as f64 * TICK_S,
        cli.window,
        cli.steps_per_tick,
        InferenceConfig::default().batch,
        cli.tolerance
    );
    let _ = writeln!(
        s,
        "| setting | first within (s) | within for good (s) | within at the end | last error (median) | from the exact posterior after 5 s (median) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for o in outcomes {
        let [first, good, within, last, gap] = cells(&o.runs);
        let _ = writeln!(
            s,
            "| {} | {first} | {good} | {within} | {last} | {gap} |",
            o.name
        );
    }
    s
}

/// The exact posterior's convergence in each latent dimension on its own (a 2-D latent
/// may find one of its dimensions and not the other).
fn per_dimension(grid: &[Trace], tol: f32) -> String {
    let dims = grid.first().map_or(0, |t| t.label.len());
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\n## The exact posterior per latent dimension\n\nAs above, each dimension on its own \
         (within {tol} of its label).\n\n| dimension | first within (s) | within for good (s) | \
         within at the end | last error (median) |\n|---|---|---|---|---|"
    );
    for d in 0..dims {
        let runs: Vec<Run> = grid
            .iter()
            .map(|t| {
                let errors: Vec<f32> = t.means.iter().map(|m| (m[d] - t.label[d]).abs()).collect();
                convergence(&errors, tol)
            })
            .collect();
        let [first, good, within, last, _] = cells(&runs);
        let _ = writeln!(s, "| z[{d}] | {first} | {good} | {within} | {last} |");
    }
    s
}

/// How much the model's likelihood tells one dataset's task from another training task's.
struct Evidence {
    dataset: String,
    against: String,
    /// Per row: NLL at the other task's latent minus NLL at the dataset's own label (nats).
    mean: f64,
    sd: f64,
}

impl Evidence {
    /// Rows after which the summed evidence is two standard deviations from zero (`None`:
    /// the evidence points the wrong way).
    fn rows_to_decide(&self) -> Option<f64> {
        (self.mean > 0.0).then(|| (2.0 * self.sd / self.mean).powi(2))
    }
}

/// The evidence of every dataset against every other training task, over all its rows.
fn evidence(file: &ModelFile, sets: &[Dataset], huber_k: f32) -> Vec<Evidence> {
    let model = &file.model;
    let mut out = Vec::new();
    for set in sets {
        let episodes: Vec<_> = set.episodes.iter().map(|e| (e.clone(), 0)).collect();
        let rows = transitions(file.history, &episodes);
        let own = rows_nll(model, &rows, &set.label, huber_k);
        for (task, q) in file.meta.tasks.iter().zip(&model.latents) {
            if q.mean == set.label {
                continue;
            }
            let other = rows_nll(model, &rows, &q.mean, huber_k);
            let diff: Vec<f64> = other
                .iter()
                .zip(&own)
                .map(|(o, w)| f64::from(o - w))
                .collect();
            let n = diff.len() as f64;
            let mean = diff.iter().sum::<f64>() / n;
            let sd = (diff.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n).sqrt();
            out.push(Evidence {
                dataset: set.name.clone(),
                against: task.clone(),
                mean,
                sd,
            });
        }
    }
    out
}

fn evidence_markdown(rows: &[Evidence]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\n## Evidence per row\n\nPer row of each dataset: NLL at another training task's \
         latent minus NLL at the dataset's own label, in nats (β = 1; the posterior counts it \
         ×{:.0}). Rows to decide: (2 sd / mean)², the window at which the summed evidence \
         is two standard deviations from zero.\n",
        1.0 / InferenceConfig::default().beta
    );
    let _ = writeln!(s, "| dataset | against | mean | sd | rows to decide |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    for e in rows {
        let decide = e
            .rows_to_decide()
            .map_or("never (wrong sign)".into(), |r| format!("{r:.0}"));
        let _ = writeln!(
            s,
            "| {} | {} | {:.4} | {:.3} | {decide} |",
            e.dataset, e.against, e.mean, e.sd
        );
    }
    s
}

/// The grid's convergence and the evidence, for scripts (`--json`).
fn json(grid: &[Run], evidence: &[Evidence]) -> serde_json::Value {
    let secs = |t: Option<usize>| t.map(|t| (t + 1) as f64 * TICK_S);
    serde_json::json!({
        "grid": grid.iter().map(|r| serde_json::json!({
            "first_within_s": secs(r.first),
            "within_for_good_s": secs(r.good),
            "last_error": r.last_error,
        })).collect::<Vec<_>>(),
        "evidence": evidence.iter().map(|e| serde_json::json!({
            "dataset": e.dataset,
            "against": e.against,
            "mean_nats": e.mean,
            "sd_nats": e.sd,
            "rows_to_decide": e.rows_to_decide(),
        })).collect::<Vec<_>>(),
    })
}

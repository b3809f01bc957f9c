//! The one-step prediction report: for each observation dimension, the ground-truth changes
//! sorted, with the model's predictions at the same points (like the report's Fig. 3).

use std::path::{Path, PathBuf};

use std::collections::BTreeSet;

use mbrl::model::ensemble_mlp::Workspace;
use mbrl::model::history::IMAGE_PX;
use mbrl::model::history::{transitions, HistoryLayout};
use mbrl::model::probabilistic_ensemble::ProbabilisticEnsemble;
use mbrl::model::transitions::Transitions;
use plot::{Figure, Style, PALETTE};
use train::dataset::{Dataset, Source};

/// Pixel scale of each normalised observation dimension, and its name.
const DIMS: [(&str, f64); 3] = [
    ("u", IMAGE_PX.0 as f64),
    ("v", IMAGE_PX.1 as f64),
    ("area", IMAGE_PX.0 as f64 * IMAGE_PX.1 as f64),
];

/// The elites' mean prediction against the truth for up to `max_rows` evenly spaced rows
/// of `data` (z = the row's task posterior mean): per observation dimension, (truth,
/// prediction) pairs in pixels, in row order.
fn predictions(
    model: &ProbabilisticEnsemble,
    data: &Transitions,
    max_rows: usize,
) -> Vec<Vec<(f64, f64)>> {
    let (m, din, f, d) = (
        model.members(),
        model.input_dim(),
        data.input_dim,
        model.output_dim(),
    );
    let stride = data.rows().div_ceil(max_rows.max(1)).max(1);
    let rows: Vec<usize> = (0..data.rows()).step_by(stride).collect();
    let n = rows.len();
    let mut raw = vec![0.0; m * n * din];
    for member in 0..m {
        for (r, &i) in rows.iter().enumerate() {
            let k = member * n + r;
            raw[k * din..k * din + f].copy_from_slice(&data.inputs[i * f..(i + 1) * f]);
            let task = data.tasks.get(i).map_or(0, |&t| t as usize);
            if let Some(q) = model.latents.get(task) {
                raw[k * din + f..(k + 1) * din].copy_from_slice(&q.mean);
            }
        }
    }
    let mut x = vec![0.0; raw.len()];
    model.normalise(&raw, &mut x);
    let mut ws = Workspace::new(model.net.shape(), n);
    model.net.forward(&x, &mut ws);
    let mut mean = vec![0.0; m * n * d];
    let mut logvar = vec![0.0; m * n * d];
    model.split_output(&ws, &mut mean, &mut logvar);
    DIMS.iter()
        .enumerate()
        .take(d)
        .map(|(j, (_, scale))| {
            rows.iter()
                .enumerate()
                .map(|(r, &i)| {
                    let truth = f64::from(data.targets[i * d + j]) * scale;
                    let pred = model
                        .elites
                        .iter()
                        .map(|&e| f64::from(mean[(e * n + r) * d + j]))
                        .sum::<f64>()
                        / model.elites.len().max(1) as f64
                        * scale;
                    (truth, pred)
                })
                .collect()
        })
        .collect()
}

/// Root mean square of truth − prediction.
fn rms(pairs: &[(f64, f64)]) -> f64 {
    (pairs.iter().map(|(t, p)| (t - p).powi(2)).sum::<f64>() / pairs.len().max(1) as f64).sqrt()
}

/// Predicts up to `max_rows` evenly spaced rows of `data` ([`predictions`]), writes one PNG
/// per dimension beside `model_path`, and returns the files with the RMS error per
/// dimension in pixels.
pub fn prediction_report(
    model: &ProbabilisticEnsemble,
    data: &Transitions,
    model_path: &Path,
    max_rows: usize,
) -> Result<Vec<(PathBuf, f64)>, plot::PlotError> {
    let stem = model_path
        .file_stem()
        .map_or_else(|| "model".into(), |s| s.to_string_lossy().into_owned());
    let dir = model_path.parent().unwrap_or(Path::new("."));
    let mut out = Vec::new();
    for ((name, _), mut pairs) in DIMS.iter().zip(predictions(model, data, max_rows)) {
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let rmse = rms(&pairs);
        let unit = if *name == "area" { "px^2" } else { "px" };
        let fig = Figure::new(
            720,
            420,
            &format!("one-step change of {name}: truth sorted, prediction (RMS {rmse:.2} {unit})"),
        )
        .labels(
            "transition (sorted by true change)",
            &format!("d{name} [{unit}]"),
        )
        .series(
            "prediction",
            pairs
                .iter()
                .enumerate()
                .map(|(k, p)| (k as f64, p.1))
                .collect(),
            PALETTE[1],
            Style::Points,
        )
        .series(
            "truth",
            pairs
                .iter()
                .enumerate()
                .map(|(k, p)| (k as f64, p.0))
                .collect(),
            PALETTE[0],
            Style::Line,
        );
        let path = dir.join(format!("{stem}-prediction-{name}.png"));
        fig.save(&path)?;
        out.push((path, rmse));
    }
    Ok(out)
}

/// The datasets, and their ticks by source: what the model is trained on.
pub fn print_sources(sets: &[Dataset]) {
    for s in sets {
        let c = &s.counts;
        println!(
            "dataset {} ({}, label {:?}): {} episodes, {} ticks, {} untracked{}",
            s.name,
            s.source.name(),
            s.label,
            s.episodes.len(),
            s.ticks(),
            c.untracked,
            if c.gaps + c.missing_observation > 0 {
                format!(
                    ", cut at {} missed ticks and {} lost observations",
                    c.gaps, c.missing_observation
                )
            } else {
                String::new()
            }
        );
    }
    for source in [Source::Simulator, Source::Real] {
        let of: Vec<&Dataset> = sets.iter().filter(|s| s.source == source).collect();
        if !of.is_empty() {
            println!(
                "source {}: {} datasets, {} ticks",
                source.name(),
                of.len(),
                of.iter().map(|s| s.ticks()).sum::<usize>()
            );
        }
    }
}

/// The trained model's one-step RMS error per source, when real and simulated datasets are
/// mixed (on all of each source's transitions, training rows among them: a comparison of
/// the sources, not a hold-out score).
pub fn print_source_errors(model: &ProbabilisticEnsemble, layout: HistoryLayout, sets: &[Dataset]) {
    let sources: BTreeSet<Source> = sets.iter().map(|s| s.source).collect();
    if sources.len() < 2 {
        return;
    }
    for source in sources {
        let episodes: Vec<_> = sets
            .iter()
            .enumerate()
            .filter(|(_, s)| s.source == source)
            .flat_map(|(task, s)| s.episodes.iter().map(move |e| (e.clone(), task as u32)))
            .collect();
        let data = transitions(layout, &episodes);
        let errors: Vec<String> = DIMS
            .iter()
            .zip(predictions(model, &data, 2000))
            .map(|((name, _), pairs)| format!("{name} {:.3}", rms(&pairs)))
            .collect();
        println!(
            "one-step RMS on {} flights ({} transitions, training rows included): {}",
            source.name(),
            data.rows(),
            errors.join(", ")
        );
    }
}

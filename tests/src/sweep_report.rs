//! `results/sweep.md` and `results/sweep.png` from the sweep's runs files alone
//! (`scripts/sweep.sh --report` rewrites both byte for byte): per rig and history length,
//! each controller's error over both strings and the inferred latent's paired ratios to
//! MBRL with history and to its own prior mean, with hierarchical-bootstrap intervals.

use std::collections::BTreeSet;
use std::fmt::Write as _;

use plot::{Figure, Style, PALETTE};

use crate::bootstrap::{hierarchical, mean, Interval, REPLICATES};
use crate::sweep::{Point, PATH, RIGS};
use crate::table1::{Controller, Run, LAPS};
use crate::table1_report::{by_model, ci, difference, fmt_s, median, pairs, ratio};

/// One point's figures.
struct Row {
    point: Point,
    models: usize,
    seeds: usize,
    errors: Vec<(Option<Interval>, usize)>,
    vs_history: Option<Interval>,
    diff_history: Option<Interval>,
    vs_prior: Option<Interval>,
    converged_s: f64,
}

fn of(runs: &[Run], c: Controller) -> Vec<&Run> {
    let mut v: Vec<&Run> = runs.iter().filter(|r| r.controller == c.name()).collect();
    v.sort_by(|a, b| {
        (&a.string, a.model_seed, a.flight_seed).cmp(&(&b.string, b.model_seed, b.flight_seed))
    });
    v
}

fn row(point: Point, runs: &[Run], seed: u64) -> Row {
    let latent = of(runs, Controller::Latent);
    let errors = crate::sweep::CONTROLLERS
        .iter()
        .enumerate()
        .map(|(k, &c)| {
            let (groups, failed) = by_model(&of(runs, c));
            (hierarchical(&groups, seed + k as u64, mean), failed)
        })
        .collect();
    let h = pairs(&latent, &of(runs, Controller::History));
    let p = pairs(&latent, &of(runs, Controller::PriorLatent));
    let mut good: Vec<f64> = latent
        .iter()
        .map(|r| r.latent_converged_s.unwrap_or(f64::INFINITY))
        .collect();
    Row {
        point,
        models: runs
            .iter()
            .map(|r| r.model_seed)
            .collect::<BTreeSet<_>>()
            .len(),
        seeds: runs
            .iter()
            .map(|r| r.flight_seed)
            .collect::<BTreeSet<_>>()
            .len(),
        errors,
        vs_history: hierarchical(&h, seed + 10, ratio),
        diff_history: hierarchical(&h, seed + 11, difference),
        vs_prior: hierarchical(&p, seed + 12, ratio),
        converged_s: median(&mut good),
    }
}

fn rows(points: &[(Point, Vec<Run>)]) -> Vec<Row> {
    points
        .iter()
        .enumerate()
        .map(|(i, (p, runs))| row(*p, runs, 1000 * i as u64))
        .collect()
}

/// The report (markdown, ending with the BENCH line).
pub fn markdown(points: &[(Point, Vec<Run>)]) -> String {
    let mut s = String::new();
    let builds: BTreeSet<&str> = points
        .iter()
        .flat_map(|(_, rs)| rs.iter().map(|r| r.build.as_str()))
        .collect();
    let _ = writeln!(
        s,
        "# The history sweep: where does z help\n\nWritten by `scripts/sweep.sh` \
         (`harness::sweep`, `harness::sweep_report`) from `results/sweep/*.jsonl` alone \
         (`scripts/sweep.sh --report` rewrites it and `sweep.png` byte for byte). Per rig and \
         history length H: models trained with `--history H` on that rig's data (each \
         training seed on data collected with that seed), flown in lockstep through the real \
         processes on the {PATH} with the 18 and 30 cm strings, every controller of a point \
         on the same flight seeds; {LAPS} laps, the last scored. Errors: mean pixel error \
         over both strings; ratios: the inferred latent's paired ratio of means (same model, \
         string and flight seed). Intervals: 95 %, hierarchical bootstrap (models, then \
         flights, {REPLICATES} replicates). ✗n: n flights failed (not in the mean). Builds: \
         {}.\n",
        builds.into_iter().collect::<Vec<_>>().join(", ")
    );
    let _ = writeln!(
        s,
        "| rig | H | models × seeds | inferred latent (px) | latent at the prior mean (px) | \
         MBRL with history (px) | latent ÷ history | latent − history (px) | latent ÷ prior \
         mean | latent within 0.25 for good (median s) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    let rows = rows(points);
    for r in &rows {
        let e: Vec<String> = r
            .errors
            .iter()
            .map(|(i, failed)| {
                let f = if *failed > 0 {
                    format!(" ✗{failed}")
                } else {
                    String::new()
                };
                format!("{}{f}", ci(*i, 1))
            })
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} × {} | {} | {} | {} | {} | {} |",
            r.point.rig,
            r.point.history,
            r.models,
            r.seeds,
            e.join(" | "),
            ci(r.vs_history, 2),
            ci(r.diff_history, 1),
            ci(r.vs_prior, 2),
            fmt_s(r.converged_s)
        );
    }
    let _ = writeln!(
        s,
        "\n![latent ÷ history and ÷ prior mean per H](sweep.png)\n"
    );
    let best = rows
        .iter()
        .filter_map(|r| r.vs_history.map(|i| i.value))
        .fold(f64::INFINITY, f64::min);
    let helps = rows
        .iter()
        .filter(|r| r.diff_history.is_some_and(|d| d.hi < 0.0))
        .count();
    let _ = writeln!(
        s,
        "BENCH sweep points={} best_latent_vs_history={best:.3} points_where_latent_beats_history={helps}",
        rows.len()
    );
    s
}

/// The figure: per rig, the inferred latent ÷ MBRL with history and ÷ its prior mean
/// against H.
pub fn figure(points: &[(Point, Vec<Run>)]) -> Figure {
    let rows = rows(points);
    let mut fig = Figure::new(760, 440, "inferred latent / baseline, circle, both strings")
        .labels("history length H (ticks)", "ratio of mean errors");
    let hs: Vec<f64> = rows.iter().map(|r| r.point.history as f64).collect();
    let (lo, hi) = hs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &h| {
            (a.min(h), b.max(h))
        });
    fig = fig.series("", vec![(lo, 1.0), (hi, 1.0)], [150, 150, 150], Style::Line);
    for (k, (rig, _)) in RIGS.iter().enumerate() {
        let line = |f: fn(&Row) -> Option<Interval>| -> Vec<(f64, f64)> {
            rows.iter()
                .filter(|r| r.point.rig == *rig)
                .filter_map(|r| f(r).map(|i| (r.point.history as f64, i.value)))
                .collect()
        };
        fig = fig
            .series(
                &format!("{rig} / history"),
                line(|r| r.vs_history),
                PALETTE[2 * k],
                Style::Line,
            )
            .series(
                &format!("{rig} / prior mean"),
                line(|r| r.vs_prior),
                PALETTE[2 * k + 1],
                Style::Line,
            );
    }
    fig
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn run(c: Controller, string: &str, m: u64, f: u64, e: f64) -> Run {
        Run {
            controller: c.name().into(),
            path: PATH.into(),
            string: string.into(),
            model_seed: m,
            flight_seed: f,
            error_px: Some(e),
            lap_error_px: vec![Some(e), Some(e)],
            failures: vec![],
            latent_first_within_s: None,
            latent_converged_s: (c == Controller::Latent).then_some(3.0),
            latent_final: None,
            latent_truth: None,
            plan_ms_p50: None,
            missed_deadlines: 0,
            build: "abc".into(),
        }
    }

    /// Two models × two flights per string. On the ideal rig the latent halves the 18 cm
    /// error (10 → 5 px) and matches history at 30 cm (40 px): the pooled ratio is 0.9 only
    /// if each latent flight is paired with the history flight of its own string.
    fn points() -> Vec<(Point, Vec<Run>)> {
        let mut out = Vec::new();
        for (rig, gain18) in [("ideal", 0.5), ("realistic", 1.0)] {
            let mut v = Vec::new();
            for m in 1..=2 {
                for f in 1..=2 {
                    for (s, base, gain) in [("18cm", 10.0, gain18), ("30cm", 40.0, 1.0)] {
                        v.push(run(Controller::Latent, s, m, f, gain * base));
                        v.push(run(Controller::PriorLatent, s, m, f, base));
                        v.push(run(Controller::History, s, m, f, base));
                    }
                }
            }
            out.push((Point { rig, history: 2 }, v));
        }
        out
    }

    #[test]
    fn a_point_pairs_each_flight_with_its_own_strings_and_the_bench_line_counts_wins() {
        let md = markdown(&points());
        assert!(
            md.contains("| ideal | 2 | 2 × 2 | 22.5 ["),
            "pooled latent error: {md}"
        );
        assert!(
            md.contains("| 0.90 [0.68, 0.98] | -2.5 ["),
            "paired within strings: {md}"
        );
        assert!(md.contains("| realistic | 2 | 2 × 2 |"), "{md}");
        assert!(md.contains("| 3.0 |"), "median within for good: {md}");
        let last = md.lines().last().unwrap();
        // The ideal point's difference is −2.5 px in every flight pair: its interval is
        // below 0; the realistic point's is 0.
        assert_eq!(
            last,
            "BENCH sweep points=2 best_latent_vs_history=0.900 points_where_latent_beats_history=1"
        );
    }

    #[test]
    fn the_report_is_the_same_whatever_order_the_flights_landed_in() {
        let mut p = points();
        let a = markdown(&p);
        for (_, runs) in &mut p {
            runs.reverse();
        }
        assert_eq!(markdown(&p), a);
    }
}

//! The report of [`crate::pickup`]: tracking per task phase with hierarchical-bootstrap
//! intervals (models, then flights), paired ratios against MBRL with history and against the
//! latent at its prior mean, and the latent's re-convergence after each change, with and
//! without the probe. Everything from the runs file alone.

use std::fmt::Write as _;

use crate::bootstrap::{hierarchical, Interval};
use crate::pickup::{PickupRun, Variant, FLIGHT_S, MISSION, PROBE};

/// The task phases of the mission, in order.
pub const PHASES: [&str; 3] = ["no payload", "carrying", "dropped off"];
/// The latent's dimensions (the structured labels).
pub const DIMS: [&str; 2] = ["length", "mass"];

/// The runs of `variant` grouped by model seed (each group in flight-seed order).
fn groups(runs: &[PickupRun], variant: Variant) -> Vec<Vec<&PickupRun>> {
    let mut seeds: Vec<u64> = runs
        .iter()
        .filter(|r| r.variant == variant)
        .map(|r| r.model_seed)
        .collect();
    seeds.sort_unstable();
    seeds.dedup();
    seeds
        .iter()
        .map(|&m| {
            let mut g: Vec<&PickupRun> = runs
                .iter()
                .filter(|r| r.variant == variant && r.model_seed == m)
                .collect();
            g.sort_by_key(|r| r.flight_seed);
            g
        })
        .collect()
}

/// The error of phase `p` (`None`: the whole flight) of a run.
fn error(r: &PickupRun, p: Option<usize>) -> Option<f64> {
    match p {
        Some(p) => r.phase_error_px.get(p).copied().flatten(),
        None => r.error_px,
    }
}

fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

fn cell(i: Option<Interval>) -> String {
    i.map_or("–".to_owned(), |i| {
        format!("{:.1} [{:.1}, {:.1}]", i.value, i.lo, i.hi)
    })
}

fn ratio_cell(i: Option<Interval>) -> String {
    i.map_or("–".to_owned(), |i| {
        let mark = if i.excludes(1.0) { " *" } else { "" };
        format!("{:.2} [{:.2}, {:.2}]{mark}", i.value, i.lo, i.hi)
    })
}

/// Mean error of phase `p` of `variant` and its interval.
fn error_interval(runs: &[PickupRun], variant: Variant, p: Option<usize>) -> Option<Interval> {
    let g: Vec<Vec<f64>> = groups(runs, variant)
        .iter()
        .map(|g| g.iter().filter_map(|r| error(r, p)).collect())
        .collect();
    hierarchical(&g, 15, |xs| {
        mean(&xs.iter().map(|x| **x).collect::<Vec<_>>())
    })
}

/// `a` ÷ `b` of phase `p` over the flights both flew (same model seed, same flight seed),
/// with its interval.
pub fn paired_ratio(
    runs: &[PickupRun],
    a: Variant,
    b: Variant,
    p: Option<usize>,
) -> Option<Interval> {
    let g: Vec<Vec<(f64, f64)>> = groups(runs, a)
        .iter()
        .map(|g| {
            g.iter()
                .filter_map(|ra| {
                    let rb = runs.iter().find(|r| {
                        r.variant == b
                            && r.model_seed == ra.model_seed
                            && r.flight_seed == ra.flight_seed
                    })?;
                    Some((error(ra, p)?, error(rb, p)?))
                })
                .collect()
        })
        .collect();
    hierarchical(&g, 16, |xs| {
        let (sa, sb) = xs.iter().fold((0.0, 0.0), |(x, y), p| (x + p.0, y + p.1));
        sa / sb
    })
}

/// "k/n, median s" of seconds that may be missing (never): the median counts a missing one
/// as later than any.
fn convergence_cell(xs: &[Option<f64>]) -> String {
    let n = xs.len();
    let within = xs.iter().filter(|x| x.is_some()).count();
    let mut v: Vec<f64> = xs.iter().map(|x| x.unwrap_or(f64::INFINITY)).collect();
    v.sort_by(f64::total_cmp);
    let median = if n == 0 {
        f64::INFINITY
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    };
    if median.is_finite() {
        format!("{within}/{n}, median {median:.1} s")
    } else {
        format!("{within}/{n}, median never")
    }
}

fn phase_table(out: &mut String, runs: &[PickupRun]) {
    let _ = writeln!(
        out,
        "| controller | {} | whole flight |\n|---|---|---|---|---|",
        PHASES.join(" | ")
    );
    for v in Variant::ALL {
        if !runs.iter().any(|r| r.variant == v) {
            continue;
        }
        let each: Vec<String> = (0..PHASES.len())
            .map(|p| cell(error_interval(runs, v, Some(p))))
            .collect();
        let _ = writeln!(
            out,
            "| {} | {} | {} |",
            v.label(),
            each.join(" | "),
            cell(error_interval(runs, v, None))
        );
    }
}

fn ratio_table(out: &mut String, runs: &[PickupRun]) {
    let _ = writeln!(
        out,
        "| ratio | {} | whole flight |\n|---|---|---|---|---|",
        PHASES.join(" | ")
    );
    let pairs = [
        (Variant::Inferred, Variant::History),
        (Variant::Inferred, Variant::PriorMean),
        (Variant::Probing, Variant::Inferred),
        (Variant::ShortSettle, Variant::Inferred),
        (Variant::Unstructured, Variant::Inferred),
        (Variant::PriorMean, Variant::History),
    ];
    for (a, b) in pairs {
        let each: Vec<String> = (0..PHASES.len())
            .map(|p| ratio_cell(paired_ratio(runs, a, b, Some(p))))
            .collect();
        let _ = writeln!(
            out,
            "| {} ÷ {} | {} | {} |",
            a.label(),
            b.label(),
            each.join(" | "),
            ratio_cell(paired_ratio(runs, a, b, None))
        );
    }
}

fn convergence_table(out: &mut String, runs: &[PickupRun]) {
    let _ = writeln!(
        out,
        "| controller | task epoch | truth ({}) | within 0.25 for good, both | {} | last estimate, median |\n|---|---|---|---|---|---|---|",
        DIMS.join(", "),
        DIMS.map(|d| format!("{d} alone")).join(" | ")
    );
    for v in Variant::ALL.into_iter().filter(|v| v.scores_latent()) {
        let rs: Vec<&PickupRun> = runs.iter().filter(|r| r.variant == v).collect();
        let epochs = rs.iter().map(|r| r.epochs.len()).max().unwrap_or(0);
        for e in 0..epochs {
            let es: Vec<_> = rs.iter().filter_map(|r| r.epochs.get(e)).collect();
            let truth = es
                .first()
                .and_then(|x| x.truth.as_ref())
                .map_or("–".to_owned(), |t| fmt_vec(t));
            let both: Vec<Option<f64>> = es.iter().map(|x| x.converged_s).collect();
            let dims: Vec<String> = (0..DIMS.len())
                .map(|d| {
                    let xs: Vec<Option<f64>> = es
                        .iter()
                        .map(|x| x.converged_dim_s.get(d).copied().flatten())
                        .collect();
                    convergence_cell(&xs)
                })
                .collect();
            let last: Vec<f64> = (0..DIMS.len())
                .map(|d| median(es.iter().filter_map(|x| x.last.get(d).copied())))
                .collect();
            let _ = writeln!(
                out,
                "| {} | {e}: {} | {truth} | {} | {} | {} |",
                v.label(),
                PHASES.get(e).unwrap_or(&"?"),
                convergence_cell(&both),
                dims.join(" | "),
                fmt_vec(&last)
            );
        }
    }
}

fn median(xs: impl Iterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = xs.collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

fn fmt_vec(v: &[f64]) -> String {
    let each: Vec<String> = v.iter().map(|x| format!("{x:.2}")).collect();
    format!("({})", each.join(", "))
}

fn flights_table(out: &mut String, runs: &[PickupRun]) {
    let _ = writeln!(
        out,
        "| controller | model | flight | {} px | whole px | converged per epoch (s) |\n|---|---|---|{}---|---|",
        PHASES.join(" px | "),
        "---|".repeat(PHASES.len())
    );
    let mut sorted: Vec<&PickupRun> = runs.iter().collect();
    sorted.sort_by_key(|r| {
        let v = Variant::ALL.iter().position(|v| *v == r.variant);
        (v, r.model_seed, r.flight_seed)
    });
    let px = |x: Option<f64>| x.map_or("–".to_owned(), |e| format!("{e:.1}"));
    for r in sorted {
        let phases: Vec<String> = (0..PHASES.len()).map(|p| px(error(r, Some(p)))).collect();
        let scored = if r.variant.scores_latent() {
            &r.epochs[..]
        } else {
            &[]
        };
        let conv: Vec<String> = scored
            .iter()
            .map(|e| {
                e.converged_s
                    .map_or("never".to_owned(), |s| format!("{s:.1}"))
            })
            .collect();
        let mark = if r.missed_deadlines > 0 { " ⏱" } else { "" };
        let _ = writeln!(
            out,
            "| {}{mark} | {} | {} | {} | {} | {} |",
            r.variant.label(),
            r.model_seed,
            r.flight_seed,
            phases.join(" | "),
            px(r.error_px),
            if conv.is_empty() {
                "–".to_owned()
            } else {
                conv.join(" / ")
            }
        );
    }
}

/// The report of `runs`.
pub fn markdown(runs: &[PickupRun]) -> String {
    let models = {
        let mut m: Vec<u64> = runs.iter().map(|r| r.model_seed).collect();
        m.sort_unstable();
        m.dedup();
        m.len()
    };
    let seeds = {
        let mut s: Vec<u64> = runs.iter().map(|r| r.flight_seed).collect();
        s.sort_unstable();
        s.dedup();
        s.len()
    };
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Pickup → carry → dropoff on the realistic rig, 2-D latent\n\n\
         `scripts/pickup.sh --rig realistic` (`harness::pickup`; `--report` rewrites this from \
         `results/pickup-realistic/runs.jsonl`). `{MISSION}`, {FLIGHT_S} s in lockstep: the \
         circle without payload, a 30 cm / 20 g payload picked up at 10 s, dropped at 25 s. \
         {models} models per method (training seed s: the task family's 12 payloads and the \
         drone without payload, data of seed s), each on {seeds} flight seeds shared by every \
         controller; {} flights. Intervals: 95 % hierarchical bootstrap (models, then flights); \
         ratios paired by model and flight seed, * where the interval excludes 1. The probe: \
         `{}`.\n",
        runs.len(),
        PROBE.replace('\n', " ").trim()
    );
    let _ = writeln!(out, "## Tracking error per task phase (px)\n");
    phase_table(&mut out, runs);
    let _ = writeln!(out, "\n## Paired ratios\n");
    ratio_table(&mut out, runs);
    let _ = writeln!(
        out,
        "\n## The latent after each change\n\nSeconds from the epoch's first estimate until \
         the estimate stays within 0.25 of the truth (labels: 10–50 cm and 5–40 g scaled to \
         ±1; no payload is 0 cm, 0 g).\n"
    );
    convergence_table(&mut out, runs);
    let _ = writeln!(out, "\n## Each flight\n");
    flights_table(&mut out, runs);
    out
}

/// The BENCH line: the carry's latent ÷ history and ÷ prior mean, the probe's effect on
/// the carry, and how many epochs re-converged.
pub fn bench(runs: &[PickupRun]) -> String {
    let r = |a, b| paired_ratio(runs, a, b, Some(1)).map_or(f64::NAN, |i| i.value);
    let epochs: Vec<_> = runs
        .iter()
        .filter(|r| r.variant == Variant::Inferred)
        .flat_map(|r| r.epochs.iter().skip(1))
        .collect();
    let reconverged = epochs.iter().filter(|e| e.converged_s.is_some()).count();
    format!(
        "BENCH pickup flights={} carry_latent_vs_history={:.3} carry_latent_vs_prior={:.3} carry_probe_vs_latent={:.3} reconverged={reconverged}/{}",
        runs.len(),
        r(Variant::Inferred, Variant::History),
        r(Variant::Inferred, Variant::PriorMean),
        r(Variant::Probing, Variant::Inferred),
        epochs.len()
    )
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::pickup::EpochRun;

    fn run(variant: Variant, m: u64, s: u64, carry_px: f64) -> PickupRun {
        PickupRun {
            variant,
            model_seed: m,
            flight_seed: s,
            error_px: Some(carry_px),
            failures: vec![],
            missed_deadlines: 0,
            phase_error_px: vec![Some(5.0), Some(carry_px), Some(5.0)],
            epochs: vec![EpochRun {
                duration_s: 9.75,
                truth: Some(vec![-1.5, -1.29]),
                last: vec![-1.4, -1.2],
                converged_s: Some(2.0),
                converged_dim_s: vec![Some(1.0), Some(2.0)],
            }],
            build: "b".into(),
        }
    }

    #[test]
    fn ratios_pair_the_same_model_and_flight_seeds() {
        let mut runs = Vec::new();
        for m in 1..=2 {
            for s in 1..=3 {
                runs.push(run(Variant::Inferred, m, s, 10.0 * s as f64));
                runs.push(run(Variant::History, m, s, 20.0 * s as f64));
            }
        }
        let r = paired_ratio(&runs, Variant::Inferred, Variant::History, Some(1)).unwrap();
        assert!(
            (r.value - 0.5).abs() < 1e-12 && r.lo <= 0.5 && r.hi >= 0.5,
            "{r:?}"
        );
        // No history flight of model 3: its latent flights pair with nothing.
        runs.push(run(Variant::Inferred, 3, 1, 1000.0));
        let r = paired_ratio(&runs, Variant::Inferred, Variant::History, Some(1)).unwrap();
        assert!((r.value - 0.5).abs() < 1e-12, "{r:?}");
        let md = markdown(&runs);
        assert!(
            md.contains("| inferred latent ÷ MBRL with history | 1.00 [1.00, 1.00] | 0.50"),
            "{md}"
        );
        assert!(
            md.contains("2/2, median 2.0 s") || md.contains("7/7, median 2.0 s"),
            "{md}"
        );
        assert!(bench(&runs).starts_with("BENCH pickup flights=13 carry_latent_vs_history=0.500"));
    }

    #[test]
    fn a_median_counts_never_as_later_than_any() {
        assert_eq!(
            convergence_cell(&[Some(1.0), None, None]),
            "1/3, median never"
        );
        assert_eq!(
            convergence_cell(&[Some(1.0), Some(3.0), None]),
            "2/3, median 3.0 s"
        );
    }
}

//! `results/table1.md` from the flights of `runs.jsonl` alone (`scripts/table1.sh
//! --report` rewrites it byte for byte): each controller's second-lap error per cell with a
//! hierarchical-bootstrap interval, the paired comparisons the targets are stated
//! in, and the latent's convergence.

use std::collections::BTreeSet;
use std::fmt::Write as _;

use crate::bootstrap::{hierarchical, mean, Interval, REPLICATES};
use crate::table1::{Controller, Run, CONTROLLERS, LAPS, PATHS, TRAINED, UNSEEN};

/// The targets (issue 15): inferred latent against MBRL with history, against the latent
/// model at its prior mean, against the PID; an unseen string against the trained cells.
pub const TARGET_VS_HISTORY: f64 = 0.8;
/// See [`TARGET_VS_HISTORY`].
pub const TARGET_VS_PRIOR: f64 = 0.9;
/// See [`TARGET_VS_HISTORY`].
pub const TARGET_VS_PID: f64 = 0.5;
/// See [`TARGET_VS_HISTORY`].
pub const TARGET_UNSEEN: f64 = 1.2;
/// Seconds within which the latent should stay within 0.25 of the truth (median).
pub const TARGET_CONVERGE_S: f64 = 5.0;

/// A cell as the runs name it.
pub(crate) type CellKey = (String, String);

/// The cells present in `runs`, in the table's order (paths, then strings).
fn cells_of(runs: &[Run]) -> Vec<CellKey> {
    let present: BTreeSet<CellKey> = runs
        .iter()
        .map(|r| (r.path.clone(), r.string.clone()))
        .collect();
    let strings: Vec<&str> = TRAINED.iter().chain([&UNSEEN]).map(|s| s.0).collect();
    let mut out: Vec<CellKey> = Vec::new();
    for s in &strings {
        for (p, _) in PATHS {
            let k = (p.to_owned(), (*s).to_owned());
            if present.contains(&k) {
                out.push(k);
            }
        }
    }
    // Cells of names this build does not know keep their place at the end.
    let rest: Vec<CellKey> = present.into_iter().filter(|k| !out.contains(k)).collect();
    out.extend(rest);
    out
}

pub(crate) fn in_cell<'a>(runs: &'a [Run], c: Controller, cell: &CellKey) -> Vec<&'a Run> {
    let mut v: Vec<&Run> = runs
        .iter()
        .filter(|r| r.controller == c.name() && (&r.path, &r.string) == (&cell.0, &cell.1))
        .collect();
    v.sort_by_key(|r| (r.model_seed, r.flight_seed));
    v
}

/// The errors of `runs` grouped by model (failed flights left out), and the failures.
pub(crate) fn by_model(runs: &[&Run]) -> (Vec<Vec<f64>>, usize) {
    let models: BTreeSet<u64> = runs.iter().map(|r| r.model_seed).collect();
    let groups = models
        .iter()
        .map(|m| {
            runs.iter()
                .filter(|r| r.model_seed == *m)
                .filter_map(|r| r.error_px)
                .collect()
        })
        .collect();
    (groups, runs.iter().filter(|r| r.error_px.is_none()).count())
}

/// Pairs of (a, b) errors on the same cell and flight seed, grouped by a's model; b is
/// matched on the model too unless it has none (the PID).
pub(crate) fn pairs(a: &[&Run], b: &[&Run]) -> Vec<Vec<(f64, f64)>> {
    let models: BTreeSet<u64> = a.iter().map(|r| r.model_seed).collect();
    models
        .iter()
        .map(|&m| {
            a.iter()
                .filter(|r| r.model_seed == m)
                .filter_map(|ra| {
                    let rb = b.iter().find(|rb| {
                        (&rb.path, &rb.string, rb.flight_seed)
                            == (&ra.path, &ra.string, ra.flight_seed)
                            && (rb.model_seed == ra.model_seed || rb.model_seed == 0)
                    })?;
                    Some((ra.error_px?, rb.error_px?))
                })
                .collect()
        })
        .collect()
}

pub(crate) fn ratio(p: &[&(f64, f64)]) -> f64 {
    let (a, b) = p.iter().fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    a / b
}

pub(crate) fn difference(p: &[&(f64, f64)]) -> f64 {
    p.iter().map(|(a, b)| a - b).sum::<f64>() / p.len() as f64
}

pub(crate) fn ci(i: Option<Interval>, digits: usize) -> String {
    i.map_or("—".into(), |i| {
        format!("{:.d$} [{:.d$}, {:.d$}]", i.value, i.lo, i.hi, d = digits)
    })
}

/// The paired comparison of the inferred latent with `base` in one cell: the ratio of the
/// means and the mean difference, each with its interval.
struct Paired {
    ratio: Option<Interval>,
    diff: Option<Interval>,
    n: usize,
}

fn paired(runs: &[Run], base: Controller, cell: &CellKey, seed: u64) -> Paired {
    let a = in_cell(runs, Controller::Latent, cell);
    let b = in_cell(runs, base, cell);
    let p = pairs(&a, &b);
    Paired {
        ratio: hierarchical(&p, seed, ratio),
        diff: hierarchical(&p, seed, difference),
        n: p.iter().map(Vec::len).sum(),
    }
}

pub(crate) fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

pub(crate) fn fmt_s(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.1}")
    } else if x.is_nan() {
        "—".into()
    } else {
        "never".into()
    }
}

/// What the report's header says of the runs: models per method, flight seeds.
fn header(s: &mut String, runs: &[Run]) {
    let models: BTreeSet<u64> = runs
        .iter()
        .filter(|r| r.model_seed != 0)
        .map(|r| r.model_seed)
        .collect();
    let flights: BTreeSet<u64> = runs.iter().map(|r| r.flight_seed).collect();
    let builds: BTreeSet<&str> = runs.iter().map(|r| r.build.as_str()).collect();
    let list = |v: &BTreeSet<u64>| v.iter().map(u64::to_string).collect::<Vec<_>>().join(", ");
    let _ = writeln!(s, "# Table 1 on the realistic rig\n");
    let _ = writeln!(
        s,
        "Written by `scripts/table1.sh` (`harness::table1`, `harness::table1_report`) from \
         `runs.jsonl` alone (`scripts/table1.sh --report` rewrites it byte for byte). \
         Lockstep flights of the real processes on the default mission's rig \
         (`config/default.toml`, realistic). {} trained model(s) per method (training seeds \
         {}: data collected with that seed, every method trained on it), each flown on {} \
         flight seed(s) ({}); a flight seed fixes the world's noise, so every controller of a \
         cell meets the same disturbances. {LAPS} laps per flight, the last scored: the mean \
         pixel error (640×480) of its ticks. Intervals: 95 %, hierarchical bootstrap \
         (models, then flights within each, {REPLICATES} replicates); with one model they \
         hold flight-to-flight variance only. ✗n: n flights failed (not in the mean). ⏱n: in n \
         flights a process waited out its lockstep timeout and went on without an input (not \
         the deterministic flight). Builds: \
         {}.\n",
        models.len(),
        list(&models),
        flights.len(),
        list(&flights),
        builds.into_iter().collect::<Vec<_>>().join(", ")
    );
}

fn error_table(s: &mut String, runs: &[Run], cells: &[CellKey]) {
    let _ = writeln!(s, "## Error of the scored lap (px)\n");
    let head: Vec<String> = cells.iter().map(|(p, st)| format!("{p} {st}")).collect();
    let _ = writeln!(s, "| controller | {} |", head.join(" | "));
    let _ = writeln!(s, "|---|{}", "---|".repeat(cells.len()));
    for (ci_, c) in CONTROLLERS.iter().enumerate() {
        let row: Vec<String> = cells
            .iter()
            .enumerate()
            .map(|(k, cell)| {
                let rs = in_cell(runs, *c, cell);
                if rs.is_empty() {
                    return "—".into();
                }
                let (groups, failed) = by_model(&rs);
                let seed = (ci_ * 100 + k) as u64;
                let mut fail = if failed > 0 {
                    format!(" ✗{failed}")
                } else {
                    String::new()
                };
                let late = rs.iter().filter(|r| r.missed_deadlines > 0).count();
                if late > 0 {
                    fail += &format!(" ⏱{late}");
                }
                format!("{}{fail}", ci(hierarchical(&groups, seed, mean), 1))
            })
            .collect();
        let _ = writeln!(s, "| {} | {} |", c.label(), row.join(" | "));
    }
}

/// The per-cell comparisons; returns (cell, latent/history, latent/prior) ratios.
fn comparisons(s: &mut String, runs: &[Run], cells: &[CellKey]) -> Vec<(f64, f64)> {
    let _ = writeln!(
        s,
        "\n## Paired comparisons of the inferred latent\n\nPer cell, pairs of flights on one \
         flight seed (and one training seed where both fly a model): the ratio of the means \
         and the mean difference (px), each with its interval. Targets: ≤ \
         {TARGET_VS_HISTORY} × MBRL with history and ≤ {TARGET_VS_PRIOR} × the latent model at \
         its prior mean, each with the difference's interval below 0; ≤ {TARGET_VS_PID} × the \
         PID. ÷ encoder: against the context encoder, which has z at once from the same \
         transitions (no target; above 1, the encoder finds what inference is slow to).\n"
    );
    let _ = writeln!(
        s,
        "| cell | pairs | ÷ history | − history (px) | ÷ prior mean | − prior mean (px) | ÷ PID | ÷ encoder | targets |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    let mut ratios = Vec::new();
    for (k, cell) in cells.iter().enumerate() {
        let seed = 10_000 + k as u64;
        let h = paired(runs, Controller::History, cell, seed);
        let p = paired(runs, Controller::PriorLatent, cell, seed + 1);
        let pid = paired(runs, Controller::Pid, cell, seed + 2);
        let enc = paired(runs, Controller::Encoder, cell, seed + 3);
        let met = |x: &Paired, target: f64, need_ci: bool| {
            x.ratio.is_some_and(|r| r.value <= target)
                && (!need_ci || x.diff.is_some_and(|d| d.hi < 0.0))
        };
        let hits = [
            met(&h, TARGET_VS_HISTORY, true),
            met(&p, TARGET_VS_PRIOR, true),
            met(&pid, TARGET_VS_PID, false),
        ];
        let targets = format!(
            "{}/3{}",
            hits.iter().filter(|x| **x).count(),
            if hits.iter().all(|x| *x) { " ✓" } else { "" }
        );
        let _ = writeln!(
            s,
            "| {} {} | {} | {} | {} | {} | {} | {} | {} | {targets} |",
            cell.0,
            cell.1,
            h.n,
            ci(h.ratio, 2),
            ci(h.diff, 1),
            ci(p.ratio, 2),
            ci(p.diff, 1),
            ci(pid.ratio, 2),
            ci(enc.ratio, 2)
        );
        if let (Some(a), Some(b)) = (h.ratio, p.ratio) {
            ratios.push((a.value, b.value));
        }
    }
    ratios
}

/// The latent's convergence per cell; returns the median time within for good over every
/// inferred-latent flight (∞ when half or more never settle).
fn convergence(s: &mut String, runs: &[Run], cells: &[CellKey]) -> f64 {
    let _ = writeln!(
        s,
        "\n## The latent's convergence (inferred-latent flights)\n\nSeconds from the first \
         estimate until it first comes within 0.25 of the truth, and until it stays within \
         (medians over the cell's flights; \"never\" counts as later than any); the last \
         estimate against the truth. Target: within for good in ≤ {TARGET_CONVERGE_S} s \
         (median).\n"
    );
    let _ = writeln!(
        s,
        "| cell | flights | first within (s) | within for good (s) | settled | last estimate (mean) | truth |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    let mut all = Vec::new();
    for cell in cells {
        let rs = in_cell(runs, Controller::Latent, cell);
        if rs.is_empty() {
            continue;
        }
        let get = |f: fn(&Run) -> Option<f64>| -> Vec<f64> {
            rs.iter().map(|r| f(r).unwrap_or(f64::INFINITY)).collect()
        };
        let mut first = get(|r| r.latent_first_within_s);
        let mut good = get(|r| r.latent_converged_s);
        all.extend(good.iter().copied());
        let settled = good.iter().filter(|g| g.is_finite()).count();
        let last: Vec<f64> = rs.iter().filter_map(|r| r.latent_final).collect();
        let last = last.iter().sum::<f64>() / last.len().max(1) as f64;
        let truth = rs
            .iter()
            .find_map(|r| r.latent_truth)
            .map_or("—".into(), |t| format!("{t:.2}"));
        let _ = writeln!(
            s,
            "| {} {} | {} | {} | {} | {settled}/{} | {last:.2} | {truth} |",
            cell.0,
            cell.1,
            rs.len(),
            fmt_s(median(&mut first)),
            fmt_s(median(&mut good)),
            rs.len()
        );
    }
    median(&mut all)
}

/// The unseen string against the trained ones, per path: the inferred latent's mean error
/// on the unseen cell ÷ its mean over the path's trained cells.
fn unseen(s: &mut String, runs: &[Run], cells: &[CellKey]) {
    let rows: Vec<String> = PATHS
        .iter()
        .filter_map(|(path, _)| {
            let cell = cells.iter().find(|c| c.0 == *path && c.1 == UNSEEN.0)?;
            let m = |cell: &CellKey| {
                let e: Vec<f64> = in_cell(runs, Controller::Latent, cell)
                    .iter()
                    .filter_map(|r| r.error_px)
                    .collect();
                (!e.is_empty()).then(|| e.iter().sum::<f64>() / e.len() as f64)
            };
            let trained: Vec<f64> = cells
                .iter()
                .filter(|c| c.0 == *path && c.1 != UNSEEN.0)
                .filter_map(m)
                .collect();
            let u = m(cell)?;
            let t = trained.iter().sum::<f64>() / trained.len() as f64;
            Some(format!(
                "| {path} | {u:.1} | {t:.1} | {:.2} | {} |",
                u / t,
                if u / t <= TARGET_UNSEEN { "yes" } else { "no" }
            ))
        })
        .collect();
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\n## An unseen string ({}, latent label {})\n\nThe inferred latent's mean error on it \
         against its mean on the trained strings of the same path. Target ≤ {TARGET_UNSEEN}.\n",
        UNSEEN.0, UNSEEN.2
    );
    let _ = writeln!(s, "| path | unseen (px) | trained (px) | ratio | within |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    for r in rows {
        let _ = writeln!(s, "{r}");
    }
}

/// `results/table1.md`: the tables, then the `BENCH` line.
pub fn markdown(runs: &[Run]) -> String {
    let cells = cells_of(runs);
    let mut s = String::new();
    header(&mut s, runs);
    error_table(&mut s, runs, &cells);
    let ratios = comparisons(&mut s, runs, &cells);
    let converge = convergence(&mut s, runs, &cells);
    unseen(&mut s, runs, &cells);
    let n = ratios.len();
    let avg = |f: fn(&(f64, f64)) -> f64| ratios.iter().map(f).sum::<f64>() / n as f64;
    let worst = ratios.iter().map(|r| r.0).fold(f64::NAN, f64::max);
    let _ = writeln!(
        s,
        "\nBENCH table1 cells={n} latent_vs_history={:.3} worst_cell={worst:.3} \
         latent_vs_prior={:.3} converge_median_s={converge:.1}",
        avg(|r| r.0),
        avg(|r| r.1)
    );
    s
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn run(c: Controller, path: &str, m: u64, f: u64, e: Option<f64>) -> Run {
        Run {
            controller: c.name().into(),
            path: path.into(),
            string: "30cm".into(),
            model_seed: if c == Controller::Pid { 0 } else { m },
            flight_seed: f,
            error_px: e,
            lap_error_px: vec![Some(30.0), e],
            failures: if e.is_none() {
                vec!["payload left the frame".into()]
            } else {
                vec![]
            },
            latent_first_within_s: (c == Controller::Latent).then_some(1.0 + f as f64),
            latent_converged_s: (c == Controller::Latent && f != 3).then_some(4.0),
            latent_final: Some(0.9),
            latent_truth: Some(1.0),
            plan_ms_p50: Some(100.0),
            missed_deadlines: u64::from(c == Controller::PriorLatent && f == 1),
            build: "abc".into(),
        }
    }

    /// Two models × three flights on the circle: the latent 10 % under history, 20 % under
    /// its prior mean, a third of the PID; one failed history flight.
    fn runs() -> Vec<Run> {
        let mut v = Vec::new();
        for m in 1..=2 {
            for f in 1..=3 {
                let base = 20.0 + 3.0 * m as f64 + f as f64;
                v.push(run(Controller::Latent, "circle", m, f, Some(0.9 * base)));
                let h = if (m, f) == (2, 2) { None } else { Some(base) };
                v.push(run(Controller::History, "circle", m, f, h));
                v.push(run(
                    Controller::PriorLatent,
                    "circle",
                    m,
                    f,
                    Some(1.125 * base),
                ));
                if m == 1 {
                    v.push(run(Controller::Pid, "circle", m, f, Some(70.0)));
                }
            }
        }
        v
    }

    #[test]
    fn the_report_pairs_flights_and_ends_with_the_bench_line() {
        let md = markdown(&runs());
        let last = md.lines().last().unwrap();
        assert!(
            last.starts_with("BENCH table1 cells=1 latent_vs_history=0.900 worst_cell=0.900 latent_vs_prior=0.800 "),
            "{last}"
        );
        // Within for good at 4 s on 4 of 6 flights, never on 2: the median is 4 s.
        assert!(last.ends_with("converge_median_s=4.0"), "{last}");
        assert!(
            md.contains("| circle 30cm | 5 | 0.90 ["),
            "five pairs: {md}"
        );
        assert!(
            md.contains(" ✗1 |"),
            "the failed history flight is counted: {md}"
        );
        assert!(md.contains("| 4/6 |"), "{md}");
    }

    #[test]
    fn the_report_is_the_same_whatever_order_the_flights_landed_in() {
        let mut v = runs();
        let a = markdown(&v);
        v.reverse();
        assert_eq!(markdown(&v), a);
    }
}

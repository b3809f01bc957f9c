//! The committed sweep report is what its runs files give (`scripts/sweep.sh --report`).
#![allow(clippy::unwrap_used)]

use harness::workspace_root;

#[test]
fn the_committed_sweep_report_is_what_its_runs_files_give() {
    let results = workspace_root().join("results");
    let points = harness::sweep::read(&results).unwrap();
    if points.is_empty() {
        assert!(
            !results.join("sweep.md").exists(),
            "results/sweep.md without results/sweep/*.jsonl"
        );
        return;
    }
    let md = std::fs::read_to_string(results.join("sweep.md")).unwrap();
    assert_eq!(
        harness::sweep_report::markdown(&points),
        md,
        "results/sweep.md is not what scripts/sweep.sh --report writes"
    );
}

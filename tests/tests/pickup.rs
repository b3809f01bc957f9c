//! The committed realistic-rig pickup report is what its runs file gives
//! (`scripts/pickup.sh --rig realistic --report`).
#![allow(clippy::unwrap_used)]

use harness::pickup::PickupRun;
use harness::workspace_root;

#[test]
fn the_committed_pickup_report_is_what_its_runs_file_gives() {
    let results = workspace_root().join("results");
    let runs: Vec<PickupRun> =
        harness::runs_file::read(&results.join("pickup-realistic/runs.jsonl")).unwrap();
    if runs.is_empty() {
        assert!(
            !results.join("pickup-realistic.md").exists(),
            "results/pickup-realistic.md without its runs file"
        );
        return;
    }
    let md = std::fs::read_to_string(results.join("pickup-realistic.md")).unwrap();
    assert_eq!(
        harness::pickup_report::markdown(&runs),
        md,
        "results/pickup-realistic.md is not what scripts/pickup.sh --rig realistic --report writes"
    );
}

//! Regression: a geology change that arrives after the bit has come to rest.
//!
//! The bug: at a scheduled geology change the driver passed the total number of changes, not
//! the number still to come, to the equilibrium check. A bit at rest after the last change was
//! never declared in equilibrium and ran on to the time limit (`end_reason = "time_limit"`).

use mudpen_core::soil::{Seabed, Soil};
use mudpen_core::stage::{run_stage, EndReason, StageSpec};

#[test]
fn rest_after_the_last_change_is_equilibrium() {
    let mut spec = StageSpec::paper_baseline();
    // the baseline is at rest by 1.35 s; the change to a harder soil at 3 s cannot restart it
    spec.seabed = Seabed::uniform(Soil::preset("paper-a").unwrap())
        .with_change(3.0, Soil::preset("hard").unwrap());
    let run = run_stage(&spec).unwrap();
    assert_eq!(run.summary.end_reason, EndReason::Equilibrium);
    assert_eq!(run.summary.t_end_s, 3.0);
    // and the stage state did not move while at rest
    let base = run_stage(&StageSpec::paper_baseline()).unwrap().summary;
    assert_eq!(run.summary.theta_final_deg(), base.theta_final_deg());
}

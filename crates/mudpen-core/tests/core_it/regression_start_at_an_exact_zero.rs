//! Regression: a stuck DOF's start lost at a root located at an exact zero.
//!
//! The stuck rotation of `testing::family_member(7)` starts when its reaction reaches the
//! start threshold, at t ≈ 0.0622 s. At rtol 1e-12 the root finder landed on a time at which
//! |reaction| − threshold is exactly 0.0; the start test (|reaction| > threshold) then kept
//! the rotation stuck, and the next step's lower bracket was that 0, so the crossing was never
//! seen again: the rotation started only when the translation stopped, at 0.114 s, on both
//! engines. A start function located crossing now starts its DOF when the reaction reaches
//! the threshold.

use mudpen_core::stage::{run_stage, Engine, EventKind};
use mudpen_core::testing::{self, agreement};

#[test]
fn the_rotation_starts_at_its_located_crossing_on_both_engines() {
    let spec = testing::family_member(7);
    for engine in [Engine::Native, Engine::Diffsol] {
        for rtol in [1e-6, 1e-12] {
            let run = run_stage(&agreement::at(&spec, engine, rtol, rtol * 1e-2)).unwrap();
            let start = run
                .events
                .iter()
                .find(|e| matches!(e.kind, EventKind::RotationStart(_)))
                .unwrap_or_else(|| panic!("{engine:?} {rtol:e}: no rotation start"));
            assert!(
                (start.t_s - 0.062_178_74).abs() < 1e-6,
                "{engine:?} at rtol {rtol:e}: the rotation starts at {}",
                start.t_s
            );
        }
    }
}

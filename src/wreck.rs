//! Wreck scenarios (being written).

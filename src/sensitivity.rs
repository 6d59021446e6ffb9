//! Sensitivity command (being written).

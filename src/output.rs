//! Output files (being written).

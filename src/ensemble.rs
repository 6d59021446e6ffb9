//! Ensemble command (being written).

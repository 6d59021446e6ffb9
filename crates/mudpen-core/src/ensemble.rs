//! Ensembles (being written).

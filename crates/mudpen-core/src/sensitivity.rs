//! Sensitivities (being written).

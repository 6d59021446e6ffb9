//! TOML scenarios (being written).

//! SVG figures (being written).

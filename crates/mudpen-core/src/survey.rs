//! Survey maths (being written).

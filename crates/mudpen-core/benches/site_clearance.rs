//! The clearance query of a bore under a 100 000-triangle hull: the R*-tree index against
//! brute force.
fn main() {}

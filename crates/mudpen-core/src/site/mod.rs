//! The surveyed site: the wreck's hull as a triangle mesh, its pose, the bathymetry of the
//! mudline, and the judge's 3D measures of a bore against them (issue 23).
//!
//! **Site frame.** North (x), east (y), depth below a stated datum, positive down (z): the
//! axes of the bore's stations ([`crate::bore::BoreStation::position_m`], north, east, TVD).
//! Every length is in metres, every angle in radians.
//!
//! Module map:
//! - [`mesh`]: the triangle mesh of a hull ([`mesh::Mesh`]), its validation (empty, non-finite,
//!   degenerate, an extent implausible for a hull, open where the wire passes) and its
//!   horizontal footprint ([`mesh::Footprint`]);
//! - [`pose`]: the wreck's pose ([`pose::WreckPose`]: position, heading, heel, trim), the rigid
//!   transform from the hull frame to the site frame;
//! - [`grid`]: a regular grid of mudline depths with bilinear interpolation, coverage, nodata
//!   and gradient ([`grid::Grid`]), and the mudline ([`grid::Mudline`]: flat or gridded);
//! - [`horizon`]: layer tops given as surfaces below the datum ([`horizon::LayerHorizons`]),
//!   the layers they make at a point;
//! - [`clearance`]: the exact smallest distance from a bore centreline to a mesh, through an
//!   R*-tree of its triangles ([`clearance::IndexedMesh`]), with a brute-force reference;
//! - [`distance`]: the exact closest points of a segment and a triangle;
//! - [`measure`]: the judge's measures on a bore's stations: clearance, the bit in the soil,
//!   the exit through the mudline beyond the hull's footprint;
//! - [`separation`]: the least centre-to-centre distance between two bores' centrelines;
//! - [`generate`]: seeded site geometry (barge and ship-like hulls, sloped bathymetry with a
//!   scour pit) for tests and benchmarks;
//! - [`error`]: [`SiteError`], what is wrong with a site's geometry, with its data.
//!
//! The module does no I/O: it takes vertices, triangles and grid values and returns values.

pub mod clearance;
pub mod distance;
pub mod error;
pub mod generate;
pub mod grid;
pub mod horizon;
pub mod measure;
pub mod mesh;
pub mod pose;
pub mod separation;

pub use error::SiteError;

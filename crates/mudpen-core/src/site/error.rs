//! What is wrong with a site's geometry: each variant carries the index, position or value a
//! user needs to find the fault in the survey.

use thiserror::Error;

/// An error in a site's mesh, grid or pose, with its data.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SiteError {
    /// The mesh has no vertices or no triangles.
    #[error("the hull mesh is empty ({vertices} vertices, {triangles} triangles)")]
    EmptyMesh {
        /// Number of vertices.
        vertices: usize,
        /// Number of triangles.
        triangles: usize,
    },
    /// A vertex has a NaN or infinite coordinate.
    #[error("hull mesh vertex {index} is not finite: ({x}, {y}, {z})")]
    NonFiniteVertex {
        /// Vertex index.
        index: usize,
        /// North, m.
        x: f64,
        /// East, m.
        y: f64,
        /// Depth, m.
        z: f64,
    },
    /// A triangle names a vertex the mesh does not have.
    #[error(
        "hull mesh triangle {triangle} names vertex {vertex}, but the mesh has {vertices} vertices"
    )]
    VertexOutOfRange {
        /// Triangle index.
        triangle: usize,
        /// The vertex index it names.
        vertex: u32,
        /// Number of vertices.
        vertices: usize,
    },
    /// A triangle has (almost) no area: repeated or collinear vertices.
    #[error(
        "hull mesh triangle {index} is degenerate: area {area_m2:e} m² (at most {limit_m2:e} m²)"
    )]
    DegenerateTriangle {
        /// Triangle index.
        index: usize,
        /// Its area, m².
        area_m2: f64,
        /// The area at or below which a triangle is degenerate, m².
        limit_m2: f64,
    },
    /// The mesh's longest side is outside the lengths of a hull.
    #[error("the hull mesh's longest side is {length_m} m, outside [{min_m}, {max_m}] m: {hint}")]
    ImplausibleExtent {
        /// The longest side of the mesh's bounding box, m.
        length_m: f64,
        /// Shortest plausible hull, m.
        min_m: f64,
        /// Longest plausible hull, m.
        max_m: f64,
        /// A hint in words, e.g. "a hull 30 km long — wrong units?".
        hint: String,
    },
    /// An edge used by one triangle only lies in the wire's corridor.
    #[error(
        "the hull mesh is open where the wire passes: edge {a}-{b} (from ({:.3}, {:.3}, {:.3}) m) \
         belongs to one triangle only ({boundary_edges} such edges in the corridor)",
        at_m[0], at_m[1], at_m[2]
    )]
    OpenInCorridor {
        /// The edge's first vertex.
        a: u32,
        /// The edge's second vertex.
        b: u32,
        /// The first vertex's position (north, east, depth), m.
        at_m: [f64; 3],
        /// How many boundary edges lie in the corridor.
        boundary_edges: usize,
    },
    /// A grid parameter is out of range.
    #[error("grid {name} = {value}: expected {expected}")]
    GridParam {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The accepted range, in words.
        expected: &'static str,
    },
    /// A grid value is infinite (nodata is NaN).
    #[error("grid node (row {row}, col {col}) has the infinite depth {value} (nodata is NaN)")]
    GridValue {
        /// Row (north index).
        row: usize,
        /// Column (east index).
        col: usize,
        /// The value.
        value: f64,
    },
    /// A point lies outside the grid.
    #[error("the mudline grid does not cover (north {north_m:.3}, east {east_m:.3}) m: it spans north [{north_min_m:.3}, {north_max_m:.3}], east [{east_min_m:.3}, {east_max_m:.3}] m")]
    NotCovered {
        /// North of the point, m.
        north_m: f64,
        /// East of the point, m.
        east_m: f64,
        /// The grid's south edge, m.
        north_min_m: f64,
        /// The grid's north edge, m.
        north_max_m: f64,
        /// The grid's west edge, m.
        east_min_m: f64,
        /// The grid's east edge, m.
        east_max_m: f64,
    },
    /// A grid node needed at a point has no data.
    #[error("the mudline grid has no data at node (row {row}, col {col}) = (north {north_m:.3}, east {east_m:.3}) m")]
    Nodata {
        /// Row (north index).
        row: usize,
        /// Column (east index).
        col: usize,
        /// North of the node, m.
        north_m: f64,
        /// East of the node, m.
        east_m: f64,
    },
    /// A pose or generator parameter is out of range.
    #[error("{name} = {value}: expected {expected}")]
    Param {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The accepted range, in words.
        expected: &'static str,
    },
}

//! The triangle mesh of a hull, its validation and its horizontal footprint.
//!
//! A [`Mesh`] holds `f64` vertices (north, east, depth in the site frame, or x, y, z in the
//! hull frame of [`crate::site::pose`]) and triangles of three vertex indices. [`Mesh::new`]
//! checks what every later computation relies on (vertices and triangles present, finite
//! coordinates, indices in range, no degenerate triangle); the checks that depend on the use
//! are separate: [`Mesh::check_hull_extent`] (is it the size of a hull, or in the wrong units?)
//! and [`Mesh::check_closed_near`] (is it watertight where the wire passes?).
//!
//! The [`Footprint`] is the convex hull of the vertices projected on the horizontal
//! (north, east) plane: the area over which the wreck shades the seabed, as used to say where a
//! bore's exit lies "beyond the hull". It is convex by construction, so it covers any concave
//! notch of the real outline; a hull's plan view is convex or nearly so.
//!
//! Hand-written: the edge count and Andrew's monotone chain are a few lines each, and a
//! geometry crate for them would bring its own vector types beside nalgebra's.

use std::collections::HashMap;

use nalgebra::{Vector2, Vector3};

use crate::site::error::SiteError;

/// Shortest plausible hull, m: the longest side of a hull mesh's bounding box must be at least
/// this. 5 m is below the smallest workboat that a salvage crew threads wires under; a mesh
/// smaller than that was almost surely drawn in the wrong units (a 30 m hull in decimetres is
/// still plausible, in km it is 3 cm).
pub const HULL_LENGTH_MIN_M: f64 = 5.0;

/// Longest plausible hull, m: 500 m is beyond the largest ships afloat (about 460 m); a longer
/// mesh was drawn in the wrong units (millimetres or centimetres for metres).
pub const HULL_LENGTH_MAX_M: f64 = 500.0;

/// A triangle whose area is at most this fraction of the square of the mesh's longest side is
/// degenerate (repeated or collinear vertices). 1e-12 of the square: on a 100 m hull, a
/// triangle of 0.01 mm²; far below any surveyed facet, far above the round-off of an area.
pub const DEGENERATE_AREA_REL: f64 = 1e-12;

/// A triangle mesh, validated: non-empty, finite, indices in range, no degenerate triangle.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    vertices: Vec<Vector3<f64>>,
    triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Builds a mesh from its vertices and triangles (vertex indices, any orientation).
    ///
    /// Errors: [`SiteError::EmptyMesh`], [`SiteError::NonFiniteVertex`],
    /// [`SiteError::VertexOutOfRange`], [`SiteError::DegenerateTriangle`] (area at most
    /// [`DEGENERATE_AREA_REL`] × the longest side²).
    ///
    /// ```
    /// use mudpen_core::site::mesh::Mesh;
    /// use nalgebra::Vector3;
    /// let v = vec![Vector3::zeros(), Vector3::x(), Vector3::y()];
    /// let m = Mesh::new(v.clone(), vec![[0, 1, 2]]).unwrap();
    /// assert_eq!(m.triangles().len(), 1);
    /// let e = Mesh::new(v, vec![[0, 1, 1]]).unwrap_err();
    /// assert!(e.to_string().contains("triangle 0 is degenerate"));
    /// ```
    pub fn new(vertices: Vec<Vector3<f64>>, triangles: Vec<[u32; 3]>) -> Result<Self, SiteError> {
        if vertices.is_empty() || triangles.is_empty() {
            return Err(SiteError::EmptyMesh {
                vertices: vertices.len(),
                triangles: triangles.len(),
            });
        }
        if let Some((index, v)) = vertices
            .iter()
            .enumerate()
            .find(|(_, v)| !v.iter().all(|c| c.is_finite()))
        {
            return Err(SiteError::NonFiniteVertex {
                index,
                x: v.x,
                y: v.y,
                z: v.z,
            });
        }
        for (triangle, t) in triangles.iter().enumerate() {
            if let Some(&vertex) = t.iter().find(|&&i| i as usize >= vertices.len()) {
                return Err(SiteError::VertexOutOfRange {
                    triangle,
                    vertex,
                    vertices: vertices.len(),
                });
            }
        }
        let mesh = Self {
            vertices,
            triangles,
        };
        let side = mesh.longest_side_m();
        let limit_m2 = DEGENERATE_AREA_REL * side * side;
        for index in 0..mesh.triangles.len() {
            let [a, b, c] = mesh.triangle(index);
            let area_m2 = 0.5 * (b - a).cross(&(c - a)).norm();
            if area_m2 <= limit_m2 {
                return Err(SiteError::DegenerateTriangle {
                    index,
                    area_m2,
                    limit_m2,
                });
            }
        }
        Ok(mesh)
    }

    /// The vertices, m.
    pub fn vertices(&self) -> &[Vector3<f64>] {
        &self.vertices
    }

    /// The triangles (vertex indices).
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// The corners of triangle `index`, m. Panics if `index` is out of range.
    pub fn triangle(&self, index: usize) -> [Vector3<f64>; 3] {
        let [a, b, c] = self.triangles[index];
        [
            self.vertices[a as usize],
            self.vertices[b as usize],
            self.vertices[c as usize],
        ]
    }

    /// The axis-aligned bounding box (min corner, max corner), m.
    pub fn bounding_box(&self) -> (Vector3<f64>, Vector3<f64>) {
        let mut lo = self.vertices[0];
        let mut hi = lo;
        for v in &self.vertices {
            lo = lo.inf(v);
            hi = hi.sup(v);
        }
        (lo, hi)
    }

    /// The longest side of the bounding box, m.
    pub fn longest_side_m(&self) -> f64 {
        let (lo, hi) = self.bounding_box();
        (hi - lo).max()
    }

    /// The same triangles with every vertex mapped by `f` (a rigid transform keeps the mesh
    /// valid: see [`crate::site::pose::WreckPose::place`]).
    pub(crate) fn map_vertices(&self, f: impl Fn(&Vector3<f64>) -> Vector3<f64>) -> Self {
        Self {
            vertices: self.vertices.iter().map(f).collect(),
            triangles: self.triangles.clone(),
        }
    }

    /// Checks that the mesh is the size of a hull: its longest side in
    /// [[`HULL_LENGTH_MIN_M`], [`HULL_LENGTH_MAX_M`]] ([`SiteError::ImplausibleExtent`], whose
    /// hint suggests the units).
    pub fn check_hull_extent(&self) -> Result<(), SiteError> {
        let length_m = self.longest_side_m();
        if (HULL_LENGTH_MIN_M..=HULL_LENGTH_MAX_M).contains(&length_m) {
            return Ok(());
        }
        let hint = format!("a hull {} long — wrong units?", human_length(length_m));
        Err(SiteError::ImplausibleExtent {
            length_m,
            min_m: HULL_LENGTH_MIN_M,
            max_m: HULL_LENGTH_MAX_M,
            hint,
        })
    }

    /// The boundary edges: the edges (vertex pairs, smaller index first) that belong to one
    /// triangle only, in the order of their first triangle. A closed (watertight) mesh has none.
    pub fn boundary_edges(&self) -> Vec<(u32, u32)> {
        let mut count: HashMap<(u32, u32), (usize, usize)> = HashMap::new();
        for (i, t) in self.triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let key = (a.min(b), a.max(b));
                count.entry(key).or_insert((i, 0)).1 += 1;
            }
        }
        let mut edges: Vec<((u32, u32), usize)> = count
            .into_iter()
            .filter(|(_, (_, n))| *n == 1)
            .map(|(e, (first, _))| (e, first))
            .collect();
        edges.sort_by_key(|&(e, first)| (first, e));
        edges.into_iter().map(|(e, _)| e).collect()
    }

    /// Whether the mesh is closed: every edge belongs to at least two triangles.
    pub fn is_closed(&self) -> bool {
        self.boundary_edges().is_empty()
    }

    /// Checks that no boundary edge lies in `corridor` ([`SiteError::OpenInCorridor`]: "open
    /// where the wire passes", naming the first such edge). A hull surveyed only where the
    /// wire passes may be open elsewhere; under the wire it must be closed, or clearance and
    /// the inside test have no surface to measure.
    pub fn check_closed_near(&self, corridor: &Corridor) -> Result<(), SiteError> {
        let open: Vec<(u32, u32)> = self
            .boundary_edges()
            .into_iter()
            .filter(|&(a, b)| {
                corridor.touches_segment(&self.vertices[a as usize], &self.vertices[b as usize])
            })
            .collect();
        match open.first() {
            None => Ok(()),
            Some(&(a, b)) => {
                let p = self.vertices[a as usize];
                Err(SiteError::OpenInCorridor {
                    a,
                    b,
                    at_m: [p.x, p.y, p.z],
                    boundary_edges: open.len(),
                })
            }
        }
    }

    /// The horizontal footprint: the convex hull of the vertices projected on (north, east).
    pub fn footprint(&self) -> Footprint {
        Footprint::of_points(self.vertices.iter().map(|v| Vector2::new(v.x, v.y)))
    }
}

/// A length in words with a unit a reader recognises (km, m or cm).
fn human_length(m: f64) -> String {
    if m >= 1000.0 {
        format!("{:.3} km", m / 1000.0)
    } else if m >= 1.0 {
        format!("{m:.3} m")
    } else {
        format!("{:.3} cm", m * 100.0)
    }
}

/// Where the wire passes: the region in which a hull mesh must be closed.
#[derive(Debug, Clone, PartialEq)]
pub enum Corridor {
    /// An axis-aligned box (min corner, max corner), m.
    Box {
        /// The min corner (north, east, depth), m.
        min_m: Vector3<f64>,
        /// The max corner, m.
        max_m: Vector3<f64>,
    },
    /// Every point within `radius_m` of one of `points` (a planned centreline's stations).
    Points {
        /// The points (north, east, depth), m.
        points: Vec<Vector3<f64>>,
        /// The radius, m.
        radius_m: f64,
    },
}

impl Corridor {
    /// Whether the segment from `a` to `b` has a point in the corridor.
    pub fn touches_segment(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        match self {
            Corridor::Box { min_m, max_m } => segment_meets_box(a, b, min_m, max_m),
            Corridor::Points { points, radius_m } => points
                .iter()
                .any(|p| point_segment_distance(p, a, b) <= *radius_m),
        }
    }
}

/// The distance from `p` to the segment `a`-`b`, m.
pub fn point_segment_distance(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * t - p).norm()
}

/// Whether the segment `a`-`b` meets the closed box [`lo`, `hi`] (the slab test).
fn segment_meets_box(
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    lo: &Vector3<f64>,
    hi: &Vector3<f64>,
) -> bool {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    let d = b - a;
    for k in 0..3 {
        if d[k] == 0.0 {
            if a[k] < lo[k] || a[k] > hi[k] {
                return false;
            }
        } else {
            let (u, v) = ((lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]);
            t0 = t0.max(u.min(v));
            t1 = t1.min(u.max(v));
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

/// A convex polygon in the horizontal plane, (north, east) m, its corners counter-clockwise in
/// those coordinates (positive signed area, north as the first axis).
#[derive(Debug, Clone, PartialEq)]
pub struct Footprint {
    corners: Vec<Vector2<f64>>,
}

impl Footprint {
    /// The convex hull of `points` (Andrew's monotone chain); collinear points on its edges are
    /// dropped. Fewer than three non-collinear points give a footprint with no area, which
    /// contains nothing.
    pub fn of_points(points: impl IntoIterator<Item = Vector2<f64>>) -> Self {
        let mut p: Vec<Vector2<f64>> = points.into_iter().collect();
        p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        p.dedup();
        if p.len() < 3 {
            return Self { corners: p };
        }
        let cross = |o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>| {
            (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
        };
        let mut hull: Vec<Vector2<f64>> = Vec::with_capacity(2 * p.len());
        for pass in 0..2 {
            let start = hull.len();
            let iter: Box<dyn Iterator<Item = &Vector2<f64>>> = if pass == 0 {
                Box::new(p.iter())
            } else {
                Box::new(p.iter().rev())
            };
            for q in iter {
                while hull.len() >= start + 2
                    && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], q) <= 0.0
                {
                    hull.pop();
                }
                hull.push(*q);
            }
            hull.pop(); // the last point of a chain is the first of the other
        }
        Self { corners: hull }
    }

    /// The corners, counter-clockwise in (north, east).
    pub fn corners(&self) -> &[Vector2<f64>] {
        &self.corners
    }

    /// The area, m².
    pub fn area_m2(&self) -> f64 {
        let n = self.corners.len();
        (0..n)
            .map(|i| {
                let (a, b) = (self.corners[i], self.corners[(i + 1) % n]);
                a.x * b.y - a.y * b.x
            })
            .sum::<f64>()
            * 0.5
    }

    /// Whether (north, east) lies in the footprint, its boundary included.
    pub fn contains(&self, north_m: f64, east_m: f64) -> bool {
        let n = self.corners.len();
        if n < 3 {
            return false;
        }
        (0..n).all(|i| {
            let (a, b) = (self.corners[i], self.corners[(i + 1) % n]);
            (b.x - a.x) * (east_m - a.y) - (b.y - a.y) * (north_m - a.x) >= 0.0
        })
    }

    /// The extent of the footprint along the line `origin + s · direction` (both in
    /// (north, east); `direction` need not be a unit vector, `s` is in metres along it): the
    /// interval [s_in, s_out] of the line inside the footprint, or `None` if the line misses it
    /// (or `direction` is zero). Cyrus-Beck clipping against each edge.
    pub fn extent_along(
        &self,
        origin: Vector2<f64>,
        direction: Vector2<f64>,
    ) -> Option<(f64, f64)> {
        let n = self.corners.len();
        let len = direction.norm();
        if n < 3 || len == 0.0 {
            return None;
        }
        let d = direction / len;
        let (mut s0, mut s1) = (f64::NEG_INFINITY, f64::INFINITY);
        for i in 0..n {
            let (a, b) = (self.corners[i], self.corners[(i + 1) % n]);
            let e = b - a;
            // inside: f(s) = e × (origin + s d − a) ≥ 0, linear in s
            let f0 = e.x * (origin.y - a.y) - e.y * (origin.x - a.x);
            let df = e.x * d.y - e.y * d.x;
            if df == 0.0 {
                if f0 < 0.0 {
                    return None;
                }
            } else if df > 0.0 {
                s0 = s0.max(-f0 / df);
            } else {
                s1 = s1.min(-f0 / df);
            }
        }
        (s0 <= s1).then_some((s0, s1))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The unit cube [0, 1]³, 12 triangles, outward-facing.
    pub(crate) fn unit_cube() -> Mesh {
        cube(1.0)
    }

    /// The cube [0, k]³, 12 triangles, outward-facing.
    pub(crate) fn cube(k: f64) -> Mesh {
        let v: Vec<Vector3<f64>> = (0..8)
            .map(|i| Vector3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64) * k)
            .collect();
        let t = vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ];
        Mesh::new(v, t).unwrap()
    }

    #[test]
    fn the_unit_cube_is_closed_and_its_footprint_is_the_unit_square() {
        let m = unit_cube();
        assert!(m.is_closed());
        let f = m.footprint();
        assert_eq!(f.corners().len(), 4);
        assert!((f.area_m2() - 1.0).abs() < 1e-15);
        assert!(f.contains(0.5, 0.5));
        assert!(f.contains(1.0, 0.0), "the boundary is inside");
        assert!(!f.contains(1.01, 0.5));
        let (a, b) = f
            .extent_along(Vector2::new(-2.0, 0.5), Vector2::new(3.0, 0.0))
            .unwrap();
        assert!(
            (a - 2.0).abs() < 1e-15 && (b - 3.0).abs() < 1e-15,
            "{a} {b}"
        );
        // the diagonal crosses √2 m of it
        let (a, b) = f
            .extent_along(Vector2::new(0.0, 0.0), Vector2::new(1.0, 1.0))
            .unwrap();
        assert!((b - a - 2f64.sqrt()).abs() < 1e-12, "{a} {b}");
        assert!(f
            .extent_along(Vector2::new(0.0, 2.0), Vector2::new(1.0, 0.0))
            .is_none());
    }

    #[test]
    fn each_validation_error_says_what_is_wrong() {
        let v = vec![Vector3::zeros(), Vector3::x(), Vector3::y()];
        let e = Mesh::new(vec![], vec![]).unwrap_err().to_string();
        assert!(e.contains("empty (0 vertices, 0 triangles)"), "{e}");
        let mut bad = v.clone();
        bad[1].y = f64::NAN;
        let e = Mesh::new(bad, vec![[0, 1, 2]]).unwrap_err().to_string();
        assert!(e.contains("vertex 1 is not finite"), "{e}");
        let e = Mesh::new(v.clone(), vec![[0, 1, 2], [0, 1, 7]])
            .unwrap_err()
            .to_string();
        assert!(e.contains("triangle 1 names vertex 7"), "{e}");
        let mut line = v.clone();
        line[2] = Vector3::new(0.5, 0.0, 0.0);
        let e = Mesh::new(line, vec![[0, 1, 2]]).unwrap_err();
        assert!(
            matches!(e, SiteError::DegenerateTriangle { index: 0, area_m2, .. } if area_m2 == 0.0),
            "{e}"
        );
        let scaled = |k: f64| {
            let m = unit_cube();
            m.map_vertices(|p| p * k)
        };
        let e = scaled(30_000.0)
            .check_hull_extent()
            .unwrap_err()
            .to_string();
        assert!(e.contains("a hull 30.000 km long — wrong units?"), "{e}");
        let e = scaled(0.03).check_hull_extent().unwrap_err().to_string();
        assert!(e.contains("a hull 3.000 cm long — wrong units?"), "{e}");
        assert!(scaled(30.0).check_hull_extent().is_ok());
    }

    #[test]
    fn an_open_mesh_is_refused_only_where_the_wire_passes() {
        let m = unit_cube();
        // drop the bottom face (z = 1: triangles 2 and 3)
        let t: Vec<[u32; 3]> = m
            .triangles()
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != 2 && *i != 3)
            .map(|(_, t)| *t)
            .collect();
        let open = Mesh::new(m.vertices().to_vec(), t).unwrap();
        assert!(!open.is_closed());
        assert_eq!(open.boundary_edges().len(), 4);
        let under = Corridor::Box {
            min_m: Vector3::new(-1.0, 0.2, 0.9),
            max_m: Vector3::new(2.0, 0.4, 1.5),
        };
        let e = open.check_closed_near(&under).unwrap_err().to_string();
        assert!(e.contains("open where the wire passes"), "{e}");
        assert!(e.contains("(2 such edges in the corridor)"), "{e}");
        let above = Corridor::Box {
            min_m: Vector3::new(-1.0, -1.0, -3.0),
            max_m: Vector3::new(2.0, 2.0, -0.5),
        };
        assert!(open.check_closed_near(&above).is_ok());
        let near = Corridor::Points {
            points: vec![Vector3::new(0.5, 0.5, 1.2)],
            radius_m: 0.6,
        };
        assert!(open.check_closed_near(&near).is_err());
        let far = Corridor::Points {
            points: vec![Vector3::new(0.5, 0.5, 1.2)],
            radius_m: 0.3,
        };
        assert!(open.check_closed_near(&far).is_ok());
        assert!(unit_cube().check_closed_near(&under).is_ok());
    }

    proptest::proptest! {
        /// The footprint of random points contains every point (to round-off) and is convex.
        #[test]
        fn footprint_contains_its_points(
            pts in proptest::collection::vec((-50.0..50.0f64, -50.0..50.0f64), 3..40)
        ) {
            let p: Vec<Vector2<f64>> = pts.iter().map(|&(x, y)| Vector2::new(x, y)).collect();
            let f = Footprint::of_points(p.clone());
            proptest::prop_assume!(f.corners().len() >= 3);
            for q in &p {
                let c = f.corners();
                let inside = (0..c.len()).all(|i| {
                    let (a, b) = (c[i], c[(i + 1) % c.len()]);
                    (b.x - a.x) * (q.y - a.y) - (b.y - a.y) * (q.x - a.x) >= -1e-9
                });
                proptest::prop_assert!(inside, "{q:?}");
            }
            proptest::prop_assert!(f.area_m2() > 0.0);
        }
    }
}

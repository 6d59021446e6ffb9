//! Clearance in 3D: the smallest distance from a bore's centreline to the hull mesh, minus the
//! hole's radius.
//!
//! The centreline is the polyline of the stations' positions (straight segments between
//! them, as [`crate::bore::BoreStation`]s are written). For each segment the exact closest
//! triangle is found ([`crate::site::distance::segment_triangle`], not sampled), and the
//! smallest over the polyline is the answer, with the centreline point, the mesh point and the
//! triangle. A centreline that meets the mesh has distance 0 ([`Contact::Meets`]); one that
//! lies wholly inside a closed mesh is found by a ray-parity test from its first point
//! ([`Contact::Inside`]). Both give a clearance ≤ −radius, never a positive one.
//!
//! **Spatial index.** The triangles' bounding boxes sit in an R*-tree ([`rstar`] 0.13, bulk
//! loaded), searched branch-and-bound: nodes in order of a lower bound of their distance to
//! the segment (the larger of the box-to-box gap and the midpoint's distance minus half the
//! segment), pruned against the best distance found so far over the whole polyline. rstar was
//! chosen because it is maintained (georust), small (three light dependencies), generic over
//! the point type (so nalgebra 0.35 needs no bridge: envelopes are `[f64; 3]`), and exposes its
//! nodes for a custom query. parry3d-f64 0.31 has a BVH and these distance queries, but works
//! in glamx types, not nalgebra 0.35, and pulls in a large tree; the `bvh` crate pins its own
//! nalgebra. [`clearance_brute`] is the reference the index is tested against. On a
//! 100 000-triangle hull and a 400-segment bore running close under it
//! (`benches/site_clearance.rs`) the indexed query takes about 9 ms and brute force about 6 s.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use nalgebra::Vector3;
use rstar::{RTree, RTreeNode, RTreeObject, AABB};

use crate::site::distance::{segment_meets_triangle, segment_triangle, SegmentTriangle};
use crate::site::mesh::Mesh;

/// The default radius of the hole around the centreline, m: 0.1 m. The paper's bit is about
/// 0.2 m across, and the wire and its pulling head fit within the hole it cuts, so the hull
/// is touched when the centreline comes within this radius of it.
pub const HOLE_RADIUS_M: f64 = 0.1;

/// How the centreline relates to the mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Contact {
    /// Outside: the clearance is the distance minus the hole radius.
    Outside,
    /// The centreline meets the mesh (passes through the hull's surface): distance 0.
    Meets,
    /// The centreline lies wholly inside the closed mesh (checked only for a closed mesh).
    Inside,
}

/// The clearance of a centreline from a mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clearance {
    /// The clearance, m: `distance_m − hole radius` outside, `−hole radius` where the
    /// centreline meets the mesh, `−distance_m − hole radius` inside it.
    pub clearance_m: f64,
    /// The smallest distance from the centreline to the mesh's surface, m.
    pub distance_m: f64,
    /// The closest point of the centreline (north, east, depth), m.
    pub centreline_m: Vector3<f64>,
    /// The closest point of the mesh, m.
    pub mesh_m: Vector3<f64>,
    /// The triangle it lies on.
    pub triangle: usize,
    /// The segment of the centreline (from point `segment` to point `segment + 1`; 0 for a
    /// single point).
    pub segment: usize,
    /// Outside, meeting or inside.
    pub contact: Contact,
}

/// A triangle's bounding box, as the R*-tree stores it.
#[derive(Debug, Clone)]
struct Leaf {
    index: u32,
    envelope: AABB<[f64; 3]>,
}

impl RTreeObject for Leaf {
    type Envelope = AABB<[f64; 3]>;
    fn envelope(&self) -> Self::Envelope {
        self.envelope
    }
}

/// A mesh with its R*-tree of triangles, for repeated clearance queries.
pub struct IndexedMesh {
    mesh: Mesh,
    tree: RTree<Leaf>,
    closed: bool,
}

impl std::fmt::Debug for IndexedMesh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IndexedMesh")
            .field("triangles", &self.mesh.triangles().len())
            .field("closed", &self.closed)
            .finish()
    }
}

/// A candidate of the branch-and-bound search: a node and a lower bound of its distance.
struct Candidate<'t> {
    bound: f64,
    node: &'t RTreeNode<Leaf>,
}

impl PartialEq for Candidate<'_> {
    fn eq(&self, other: &Self) -> bool {
        self.bound.total_cmp(&other.bound) == Ordering::Equal
    }
}
impl Eq for Candidate<'_> {}
impl PartialOrd for Candidate<'_> {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Candidate<'_> {
    /// Reversed, so that the max-heap pops the smallest bound first.
    fn cmp(&self, other: &Self) -> Ordering {
        other.bound.total_cmp(&self.bound)
    }
}

fn to3(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// A lower bound of the distance from the segment `p`-`q` to the box `env`.
fn lower_bound(p: &Vector3<f64>, q: &Vector3<f64>, env: &AABB<[f64; 3]>) -> f64 {
    let (lo, hi) = (env.lower(), env.upper());
    let (smin, smax) = (p.inf(q), p.sup(q));
    let gap2: f64 = (0..3)
        .map(|k| (lo[k] - smax[k]).max(smin[k] - hi[k]).max(0.0).powi(2))
        .sum();
    let mid = (p + q) * 0.5;
    let half = 0.5 * (q - p).norm();
    let mid_gap = env.distance_2(&to3(&mid)).sqrt() - half;
    gap2.sqrt().max(mid_gap)
}

/// The direction of the inside test's ray: upward, tilted by an irrational-looking amount so
/// that it does not run along the edges of a mesh built on axis-aligned sections.
fn ray_direction() -> Vector3<f64> {
    Vector3::new(0.001_732_05, 0.002_236_07, -1.0).normalize()
}

/// The closest of the segments of `polyline` to the triangles, by `nearest` (which takes a
/// segment and the best distance so far and returns a closer (triangle, pair) if any).
fn polyline_nearest(
    polyline: &[Vector3<f64>],
    mut nearest: impl FnMut(&Vector3<f64>, &Vector3<f64>, f64) -> Option<(usize, SegmentTriangle)>,
) -> Option<(usize, usize, SegmentTriangle)> {
    let mut best: Option<(usize, usize, SegmentTriangle)> = None;
    let pairs: Vec<(usize, &Vector3<f64>, &Vector3<f64>)> = match polyline.len() {
        0 => return None,
        1 => vec![(0, &polyline[0], &polyline[0])],
        _ => polyline
            .windows(2)
            .enumerate()
            .map(|(i, w)| (i, &w[0], &w[1]))
            .collect(),
    };
    for (i, p, q) in pairs {
        let bound = best.map_or(f64::INFINITY, |b| b.2.distance_m);
        if let Some((tri, c)) = nearest(p, q, bound) {
            best = Some((i, tri, c));
            if c.meets {
                break; // the first segment that meets the mesh
            }
        }
    }
    best
}

/// The clearance from the closest pair found, with the inside test `inside` of the first point.
fn clearance_of(
    found: (usize, usize, SegmentTriangle),
    hole_radius_m: f64,
    inside: impl FnOnce() -> bool,
) -> Clearance {
    let (segment, triangle, c) = found;
    let contact = if c.meets {
        Contact::Meets
    } else if inside() {
        Contact::Inside
    } else {
        Contact::Outside
    };
    let clearance_m = match contact {
        Contact::Outside => c.distance_m - hole_radius_m,
        Contact::Meets => -hole_radius_m,
        Contact::Inside => -c.distance_m - hole_radius_m,
    };
    Clearance {
        clearance_m,
        distance_m: c.distance_m,
        centreline_m: c.on_segment,
        mesh_m: c.on_triangle,
        triangle,
        segment,
        contact,
    }
}

impl IndexedMesh {
    /// Indexes `mesh` (bulk-loads the R*-tree of its triangles' boxes).
    pub fn new(mesh: Mesh) -> Self {
        let leaves: Vec<Leaf> = (0..mesh.triangles().len())
            .map(|i| {
                let [a, b, c] = mesh.triangle(i);
                Leaf {
                    index: i as u32,
                    envelope: AABB::from_corners(to3(&a.inf(&b).inf(&c)), to3(&a.sup(&b).sup(&c))),
                }
            })
            .collect();
        let closed = mesh.is_closed();
        Self {
            mesh,
            tree: RTree::bulk_load(leaves),
            closed,
        }
    }

    /// The mesh.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// Whether the mesh is closed (the inside test applies).
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// The triangle closest to the segment `p`-`q`, if one is closer than `bound` (m), with the
    /// closest pair: branch and bound over the R*-tree.
    pub fn nearest_to_segment(
        &self,
        p: &Vector3<f64>,
        q: &Vector3<f64>,
        bound: f64,
    ) -> Option<(usize, SegmentTriangle)> {
        let mut best_d = bound;
        let mut best = None;
        let mut heap = BinaryHeap::new();
        let root = self.tree.root();
        if lower_bound(p, q, &root.envelope()) >= best_d {
            return None;
        }
        for node in root.children() {
            heap.push(Candidate {
                bound: lower_bound(p, q, &node_envelope(node)),
                node,
            });
        }
        while let Some(Candidate { bound, node }) = heap.pop() {
            if bound >= best_d {
                break;
            }
            match node {
                RTreeNode::Leaf(leaf) => {
                    let c = segment_triangle(p, q, &self.mesh.triangle(leaf.index as usize));
                    if c.distance_m < best_d {
                        best_d = c.distance_m;
                        best = Some((leaf.index as usize, c));
                    }
                }
                RTreeNode::Parent(parent) => {
                    for child in parent.children() {
                        let b = lower_bound(p, q, &node_envelope(child));
                        if b < best_d {
                            heap.push(Candidate {
                                bound: b,
                                node: child,
                            });
                        }
                    }
                }
            }
        }
        best
    }

    /// Whether `p` is inside the mesh, by the parity of the crossings of an upward ray
    /// (tilted off the vertical by about 0.16°, so that it does not run along the edges of a
    /// mesh built on axis-aligned sections); meaningful for a closed mesh only.
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        let (lo, _) = self.mesh.bounding_box();
        let dir = ray_direction();
        let reach = ((p.z - lo.z).max(0.0) + 1.0) / -dir.z;
        let end = p + dir * reach;
        let env = AABB::from_corners(to3(&p.inf(&end)), to3(&p.sup(&end)));
        let hits = self
            .tree
            .locate_in_envelope_intersecting(env)
            .filter(|leaf| {
                segment_meets_triangle(p, &end, &self.mesh.triangle(leaf.index as usize)).is_some()
            })
            .count();
        hits % 2 == 1
    }

    /// The clearance of the centreline `polyline` (points in order; straight segments between
    /// them) with a hole of radius `hole_radius_m` (default [`HOLE_RADIUS_M`]); `None` for an
    /// empty polyline.
    ///
    /// ```
    /// use mudpen_core::site::clearance::{IndexedMesh, HOLE_RADIUS_M};
    /// use mudpen_core::site::mesh::Mesh;
    /// use nalgebra::Vector3;
    /// // one horizontal triangle 2 m above (shallower than) a straight centreline
    /// let tri = Mesh::new(
    ///     vec![Vector3::new(0.0, -5.0, 1.0), Vector3::new(10.0, 0.0, 1.0), Vector3::new(0.0, 5.0, 1.0)],
    ///     vec![[0, 1, 2]],
    /// )
    /// .unwrap();
    /// let line = [Vector3::new(-10.0, 0.0, 3.0), Vector3::new(20.0, 0.0, 3.0)];
    /// let c = IndexedMesh::new(tri).clearance(&line, HOLE_RADIUS_M).unwrap();
    /// assert!((c.distance_m - 2.0).abs() < 1e-12);
    /// assert!((c.clearance_m - 1.9).abs() < 1e-12);
    /// ```
    pub fn clearance(&self, polyline: &[Vector3<f64>], hole_radius_m: f64) -> Option<Clearance> {
        let found = polyline_nearest(polyline, |p, q, b| self.nearest_to_segment(p, q, b))?;
        Some(clearance_of(found, hole_radius_m, || {
            self.closed && self.contains(&polyline[0])
        }))
    }
}

fn node_envelope(node: &RTreeNode<Leaf>) -> AABB<[f64; 3]> {
    match node {
        RTreeNode::Leaf(l) => l.envelope,
        RTreeNode::Parent(p) => p.envelope(),
    }
}

/// [`IndexedMesh::clearance`] by brute force: every segment against every triangle, and the
/// inside test against every triangle. The reference the index is tested against (and the
/// benchmark's baseline).
pub fn clearance_brute(
    mesh: &Mesh,
    polyline: &[Vector3<f64>],
    hole_radius_m: f64,
) -> Option<Clearance> {
    let n = mesh.triangles().len();
    let found = polyline_nearest(polyline, |p, q, bound| {
        let mut best: Option<(usize, SegmentTriangle)> = None;
        let mut best_d = bound;
        for i in 0..n {
            let c = segment_triangle(p, q, &mesh.triangle(i));
            if c.distance_m < best_d {
                best_d = c.distance_m;
                best = Some((i, c));
            }
        }
        best
    })?;
    Some(clearance_of(found, hole_radius_m, || {
        let p = polyline[0];
        let (lo, _) = mesh.bounding_box();
        let dir = ray_direction();
        let end = p + dir * (((p.z - lo.z).max(0.0) + 1.0) / -dir.z);
        mesh.is_closed()
            && (0..n)
                .filter(|&i| segment_meets_triangle(&p, &end, &mesh.triangle(i)).is_some())
                .count()
                % 2
                == 1
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    use crate::site::mesh::tests::cube;

    #[test]
    fn under_the_unit_cube() {
        let m = IndexedMesh::new(cube(1.0));
        assert!(m.is_closed());
        let line = [Vector3::new(-1.0, 0.5, 1.5), Vector3::new(2.0, 0.5, 1.5)];
        let c = m.clearance(&line, HOLE_RADIUS_M).unwrap();
        assert_eq!(c.contact, Contact::Outside);
        assert!((c.distance_m - 0.5).abs() < 1e-15);
        assert!((c.clearance_m - 0.4).abs() < 1e-15);
        assert!((c.mesh_m.z - 1.0).abs() < 1e-15, "on the bottom face z = 1");
        assert!(
            (2..4).contains(&c.triangle),
            "a bottom triangle: {}",
            c.triangle
        );
        assert_eq!(c, clearance_brute(m.mesh(), &line, HOLE_RADIUS_M).unwrap());
    }

    #[test]
    fn a_bore_through_the_hull_has_no_positive_clearance() {
        let m = IndexedMesh::new(cube(1.0));
        let through = [
            Vector3::new(-1.0, 0.5, 1.5),
            Vector3::new(0.5, 0.5, 0.5),
            Vector3::new(2.0, 0.5, 1.5),
        ];
        let c = m.clearance(&through, 0.1).unwrap();
        assert_eq!(c.contact, Contact::Meets);
        assert_eq!(c.clearance_m, -0.1);
        assert_eq!(c.segment, 0, "the first segment that meets it");
        let inside = [Vector3::new(0.3, 0.5, 0.5), Vector3::new(0.7, 0.5, 0.6)];
        let c = m.clearance(&inside, 0.1).unwrap();
        assert_eq!(c.contact, Contact::Inside);
        assert!((c.distance_m - 0.3).abs() < 1e-15, "{}", c.distance_m);
        assert!((c.clearance_m + 0.4).abs() < 1e-15);
        // on the edge shared by the face x = 0's two triangles: either is the closest
        assert!((8..10).contains(&c.triangle), "{}", c.triangle);
        let b = clearance_brute(m.mesh(), &inside, 0.1).unwrap();
        assert_eq!(
            Clearance {
                triangle: c.triangle,
                ..b
            },
            c
        );
        assert!(m.clearance(&[], 0.1).is_none());
    }

    fn v3(r: f64) -> impl Strategy<Value = Vector3<f64>> {
        proptest::array::uniform3(-r..r).prop_map(Vector3::from)
    }

    /// A random soup of triangles (not closed), each at least slightly non-degenerate.
    fn soup() -> impl Strategy<Value = Mesh> {
        proptest::collection::vec((v3(20.0), v3(3.0), v3(3.0)), 1..60).prop_filter_map(
            "degenerate",
            |tris| {
                let mut v = Vec::new();
                let mut t = Vec::new();
                for (i, (a, da, db)) in tris.into_iter().enumerate() {
                    if da.cross(&db).norm() < 1e-2 {
                        return None;
                    }
                    v.extend([a, a + da, a + db]);
                    let k = 3 * i as u32;
                    t.push([k, k + 1, k + 2]);
                }
                Mesh::new(v, t).ok()
            },
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        /// The indexed search finds the brute force's distance (to 1e-9) on random meshes and
        /// polylines, and its reported points are that far apart.
        #[test]
        fn index_equals_brute_force(mesh in soup(), line in proptest::collection::vec(v3(25.0), 1..12)) {
            let idx = IndexedMesh::new(mesh.clone());
            let a = idx.clearance(&line, 0.1).unwrap();
            let b = clearance_brute(&mesh, &line, 0.1).unwrap();
            prop_assert!((a.distance_m - b.distance_m).abs() < 1e-9, "{} vs {}", a.distance_m, b.distance_m);
            prop_assert!((a.clearance_m - b.clearance_m).abs() < 1e-9);
            prop_assert_eq!(a.contact, b.contact);
            prop_assert!(((a.centreline_m - a.mesh_m).norm() - a.distance_m).abs() < 1e-12);
        }

        /// On a closed box, the clearance is the box's distance, signed: a point path inside it
        /// is inside, one outside is outside, and the distance is the analytic one.
        #[test]
        fn a_point_and_a_box(p in v3(3.0)) {
            let m = IndexedMesh::new(cube(2.0).map_vertices(|v| v - Vector3::new(1.0, 1.0, 1.0)));
            let c = m.clearance(&[p], 0.0).unwrap();
            let out = (p.abs() - Vector3::repeat(1.0)).map(|x| x.max(0.0)).norm();
            let inside = p.abs().max() < 1.0;
            let depth = 1.0 - p.abs().max();
            if inside {
                prop_assert_eq!(c.contact, Contact::Inside);
                prop_assert!((c.distance_m - depth).abs() < 1e-12);
            } else {
                prop_assert_eq!(c.contact, Contact::Outside);
                prop_assert!((c.distance_m - out).abs() < 1e-12);
            }
        }
    }
}

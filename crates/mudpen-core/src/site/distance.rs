//! Exact closest points between a segment and a triangle in 3D, and their building blocks:
//! point-triangle, segment-segment and segment-triangle intersection.
//!
//! The closest pair of a segment PQ and a triangle T either has its segment point at P or Q
//! (the point-triangle case), or its triangle point on an edge of T (the segment-segment case
//! against each edge), or the segment meets T (distance 0); if the segment runs parallel to
//! T's plane over its interior, an endpoint attains the same distance. So the minimum over
//! those cases is exact, not sampled. The formulas are Ericson's, *Real-Time Collision
//! Detection* (2005), §5.1.5 (closest point on a triangle, by Voronoi regions) and §5.1.9
//! (closest points of two segments), and Möller & Trumbore (1997) for the intersection.
//!
//! Hand-written: parry3d-f64 has these queries, but its 0.31 release works in glamx types
//! (not nalgebra 0.35) and brings a large tree of crates for four functions.

use nalgebra::Vector3;

/// The closest point to `p` on the triangle `[a, b, c]` (Ericson §5.1.5). Works for any
/// non-degenerate triangle; for a degenerate one it returns a point of its edges.
pub fn closest_point_on_triangle(p: &Vector3<f64>, tri: &[Vector3<f64>; 3]) -> Vector3<f64> {
    let [a, b, c] = tri;
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return *a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return *b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return *c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    a + ab * v + ac * w
}

/// The closest points of the segments `p1`-`q1` and `p2`-`q2` (Ericson §5.1.9): the parameters
/// (s, t) in [0, 1] and the points `p1 + s (q1 − p1)`, `p2 + t (q2 − p2)`. Either segment may
/// have zero length; for parallel segments one of the closest pairs is returned.
pub fn closest_points_segments(
    p1: &Vector3<f64>,
    q1: &Vector3<f64>,
    p2: &Vector3<f64>,
    q2: &Vector3<f64>,
) -> (f64, f64, Vector3<f64>, Vector3<f64>) {
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (a, e, f) = (d1.norm_squared(), d2.norm_squared(), d2.dot(&r));
    let (s, t) = if a == 0.0 && e == 0.0 {
        (0.0, 0.0)
    } else if a == 0.0 {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if e == 0.0 {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s = if denom > 0.0 {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    (s, t, p1 + d1 * s, p2 + d2 * t)
}

/// Where the segment `p`-`q` meets the triangle, if it does (Möller-Trumbore, edges and
/// endpoints included): the segment parameter s in [0, 1] and the point. A segment lying in the
/// triangle's plane is reported as not meeting it (its distance, 0, comes from the edge cases
/// of [`segment_triangle`]).
pub fn segment_meets_triangle(
    p: &Vector3<f64>,
    q: &Vector3<f64>,
    tri: &[Vector3<f64>; 3],
) -> Option<(f64, Vector3<f64>)> {
    let [a, b, c] = tri;
    let (e1, e2, dir) = (b - a, c - a, q - p);
    let h = dir.cross(&e2);
    let det = e1.dot(&h);
    if det == 0.0 {
        return None;
    }
    let inv = 1.0 / det;
    let sv = p - a;
    let u = sv.dot(&h) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let qv = sv.cross(&e1);
    let v = dir.dot(&qv) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let s = e2.dot(&qv) * inv;
    (0.0..=1.0).contains(&s).then(|| (s, p + dir * s))
}

/// The closest pair of a segment and a triangle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentTriangle {
    /// Their distance, m (0 where they meet).
    pub distance_m: f64,
    /// The segment parameter of the closest point, [0, 1].
    pub s: f64,
    /// The closest point on the segment.
    pub on_segment: Vector3<f64>,
    /// The closest point on the triangle.
    pub on_triangle: Vector3<f64>,
    /// Whether the segment meets the triangle.
    pub meets: bool,
}

/// The exact closest pair of the segment `p`-`q` and the triangle `tri` (see the module doc).
///
/// ```
/// use mudpen_core::site::distance::segment_triangle;
/// use nalgebra::Vector3;
/// let tri = [Vector3::zeros(), Vector3::x(), Vector3::y()];
/// // a segment 2 m above the triangle's plane, passing over it
/// let c = segment_triangle(&Vector3::new(-1.0, 0.2, -2.0), &Vector3::new(3.0, 0.2, -2.0), &tri);
/// assert!((c.distance_m - 2.0).abs() < 1e-15);
/// ```
pub fn segment_triangle(
    p: &Vector3<f64>,
    q: &Vector3<f64>,
    tri: &[Vector3<f64>; 3],
) -> SegmentTriangle {
    if let Some((s, x)) = segment_meets_triangle(p, q, tri) {
        return SegmentTriangle {
            distance_m: 0.0,
            s,
            on_segment: x,
            on_triangle: x,
            meets: true,
        };
    }
    let mut best = {
        let on_triangle = closest_point_on_triangle(p, tri);
        SegmentTriangle {
            distance_m: (p - on_triangle).norm(),
            s: 0.0,
            on_segment: *p,
            on_triangle,
            meets: false,
        }
    };
    let mut consider = |s: f64, on_segment: Vector3<f64>, on_triangle: Vector3<f64>| {
        let d = (on_segment - on_triangle).norm();
        if d < best.distance_m {
            best = SegmentTriangle {
                distance_m: d,
                s,
                on_segment,
                on_triangle,
                meets: false,
            };
        }
    };
    consider(1.0, *q, closest_point_on_triangle(q, tri));
    for k in 0..3 {
        let (s, _, x, y) = closest_points_segments(p, q, &tri[k], &tri[(k + 1) % 3]);
        consider(s, x, y);
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn tri() -> [Vector3<f64>; 3] {
        [Vector3::zeros(), Vector3::x(), Vector3::y()]
    }

    #[test]
    fn known_point_triangle_distances() {
        let t = tri();
        let c = closest_point_on_triangle(&Vector3::new(0.25, 0.25, 1.0), &t);
        assert!(
            (c - Vector3::new(0.25, 0.25, 0.0)).norm() < 1e-15,
            "over the face"
        );
        let c = closest_point_on_triangle(&Vector3::new(2.0, 2.0, 0.0), &t);
        assert!(
            (c - Vector3::new(0.5, 0.5, 0.0)).norm() < 1e-15,
            "off the hypotenuse"
        );
        let d = (Vector3::new(2.0, 2.0, 0.0) - c).norm();
        assert!((d - 1.5 * 2f64.sqrt()).abs() < 1e-15);
        let c = closest_point_on_triangle(&Vector3::new(-1.0, -2.0, 3.0), &t);
        assert_eq!(c, Vector3::zeros(), "the vertex region of a");
        let c = closest_point_on_triangle(&Vector3::new(0.5, -1.0, -1.0), &t);
        assert!((c - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-15, "edge ab");
    }

    #[test]
    fn a_segment_through_the_triangle_meets_it() {
        let c = segment_triangle(
            &Vector3::new(0.2, 0.3, -1.0),
            &Vector3::new(0.2, 0.3, 3.0),
            &tri(),
        );
        assert!(c.meets);
        assert_eq!(c.distance_m, 0.0);
        assert!((c.s - 0.25).abs() < 1e-15);
        assert!((c.on_triangle - Vector3::new(0.2, 0.3, 0.0)).norm() < 1e-15);
        // the segment x = 2, z = 1 along y: its closest triangle point is the vertex
        // b = (1, 0, 0), from (2, 0, 1) on the segment: distance √2
        let c = segment_triangle(
            &Vector3::new(2.0, -1.0, 1.0),
            &Vector3::new(2.0, 1.0, 1.0),
            &tri(),
        );
        assert!(!c.meets);
        assert!(
            (c.distance_m - 2f64.sqrt()).abs() < 1e-15,
            "{}",
            c.distance_m
        );
        assert!((c.on_triangle - Vector3::x()).norm() < 1e-15);
    }

    fn v3() -> impl Strategy<Value = Vector3<f64>> {
        proptest::array::uniform3(-3.0..3.0f64).prop_map(Vector3::from)
    }

    proptest! {
        /// The closest point on a triangle is at most as far as any point of the triangle (a
        /// barycentric grid of it), and the grid comes within its spacing of it.
        #[test]
        fn point_triangle_beats_sampling(p in v3(), a in v3(), b in v3(), c in v3()) {
            let t = [a, b, c];
            prop_assume!((b - a).cross(&(c - a)).norm() > 1e-3);
            let exact = (p - closest_point_on_triangle(&p, &t)).norm();
            let n = 60;
            let mut sampled = f64::INFINITY;
            for i in 0..=n {
                for j in 0..=n - i {
                    let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
                    sampled = sampled.min((a + (b - a) * u + (c - a) * v - p).norm());
                }
            }
            let h = (b - a).norm().max((c - a).norm()) / n as f64;
            prop_assert!(exact <= sampled + 1e-12, "{exact} > {sampled}");
            prop_assert!(sampled - exact <= 2.0 * h, "{sampled} - {exact} > 2 x {h}");
        }

        /// The segment-triangle distance is at most the distance of any point of the segment to
        /// the triangle, and sampling the segment finely comes within its spacing of it; the
        /// points it reports are that far apart.
        #[test]
        fn segment_triangle_beats_sampling(p in v3(), q in v3(), a in v3(), b in v3(), c in v3()) {
            let t = [a, b, c];
            prop_assume!((b - a).cross(&(c - a)).norm() > 1e-3);
            let exact = segment_triangle(&p, &q, &t);
            let n = 400;
            let sampled = (0..=n)
                .map(|k| {
                    let x = p + (q - p) * (k as f64 / n as f64);
                    (x - closest_point_on_triangle(&x, &t)).norm()
                })
                .fold(f64::INFINITY, f64::min);
            prop_assert!(exact.distance_m <= sampled + 1e-12, "{} > {sampled}", exact.distance_m);
            prop_assert!(sampled - exact.distance_m <= (q - p).norm() / n as f64 + 1e-12);
            let gap = (exact.on_segment - exact.on_triangle).norm();
            prop_assert!((gap - exact.distance_m).abs() < 1e-12);
            let on_seg = p + (q - p) * exact.s;
            prop_assert!((on_seg - exact.on_segment).norm() < 1e-9);
        }

        /// Closest points of two segments: no pair of sampled points is closer.
        #[test]
        fn segment_segment_beats_sampling(p1 in v3(), q1 in v3(), p2 in v3(), q2 in v3()) {
            let (_, _, x, y) = closest_points_segments(&p1, &q1, &p2, &q2);
            let exact = (x - y).norm();
            let n = 50;
            for i in 0..=n {
                for j in 0..=n {
                    let a = p1 + (q1 - p1) * (i as f64 / n as f64);
                    let b = p2 + (q2 - p2) * (j as f64 / n as f64);
                    prop_assert!(exact <= (a - b).norm() + 1e-12);
                }
            }
        }
    }
}

//! The separation of two bores: the least centre-to-centre distance between their
//! centrelines, and where it occurs on each (a lifting job's anti-collision measure).
//!
//! A centreline is the polyline of a bore's stations, in MD order. The least distance between
//! two polylines is the least over their segment pairs of the segments' closest points
//! ([`closest_points_segments`]). Pairs whose bounding boxes are already farther apart than the
//! best distance found are skipped, so the cost is near linear for bores that run side by side
//! and never more than the product of the segment counts.
//!
//! Hand-written: a closest-approach query of two polylines is a dozen lines over
//! [`closest_points_segments`]; the R*-tree the clearance uses ([`super::clearance`]) indexes
//! triangles of one fixed mesh, not a second path.

use nalgebra::Vector3;

use super::distance::closest_points_segments;
use super::measure::PathPoint;

/// Where two bores come closest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Approach {
    /// Centre-to-centre distance, m.
    pub distance_m: f64,
    /// The point on the first bore's centreline, site frame, m.
    pub point_a_m: Vector3<f64>,
    /// Its MD along the first bore, m.
    pub md_a_m: f64,
    /// The point on the second bore's centreline, m.
    pub point_b_m: Vector3<f64>,
    /// Its MD along the second bore, m.
    pub md_b_m: f64,
}

/// The axis-aligned box of a segment, grown by nothing.
fn bbox(p: &Vector3<f64>, q: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    (p.inf(q), p.sup(q))
}

/// The distance between two boxes (0 when they overlap).
fn box_gap(a: &(Vector3<f64>, Vector3<f64>), b: &(Vector3<f64>, Vector3<f64>)) -> f64 {
    let mut s = 0.0;
    for k in 0..3 {
        let d = (b.0[k] - a.1[k]).max(a.0[k] - b.1[k]).max(0.0);
        s += d * d;
    }
    s.sqrt()
}

/// The closest approach of two bores' centrelines (see the module doc); `None` when either has
/// fewer than one station. A bore of one station is a point.
pub fn closest_approach<A: PathPoint, B: PathPoint>(a: &[A], b: &[B]) -> Option<Approach> {
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let seg = |s: &[A], i: usize| -> (Vector3<f64>, Vector3<f64>, f64, f64) {
        let j = (i + 1).min(s.len() - 1);
        (
            s[i].position_m(),
            s[j].position_m(),
            s[i].md_m(),
            s[j].md_m(),
        )
    };
    let seg_b = |i: usize| -> (Vector3<f64>, Vector3<f64>, f64, f64) {
        let j = (i + 1).min(b.len() - 1);
        (
            b[i].position_m(),
            b[j].position_m(),
            b[i].md_m(),
            b[j].md_m(),
        )
    };
    let na = a.len().saturating_sub(1).max(1);
    let nb = b.len().saturating_sub(1).max(1);
    let boxes_b: Vec<_> = (0..nb)
        .map(|j| {
            let (p, q, _, _) = seg_b(j);
            bbox(&p, &q)
        })
        .collect();
    let mut best: Option<Approach> = None;
    for i in 0..na {
        let (p1, q1, m1, n1) = seg(a, i);
        let box_a = bbox(&p1, &q1);
        for (j, box_b) in boxes_b.iter().enumerate() {
            if best.is_some_and(|b| box_gap(&box_a, box_b) >= b.distance_m) {
                continue;
            }
            let (p2, q2, m2, n2) = seg_b(j);
            let (s, t, c1, c2) = closest_points_segments(&p1, &q1, &p2, &q2);
            let d = (c1 - c2).norm();
            if best.is_none_or(|b| d < b.distance_m) {
                best = Some(Approach {
                    distance_m: d,
                    point_a_m: c1,
                    md_a_m: m1 + s * (n1 - m1),
                    point_b_m: c2,
                    md_b_m: m2 + t * (n2 - m2),
                });
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::closest_approach;
    use crate::site::measure::Station;
    use nalgebra::Vector3;

    fn path(points: &[[f64; 3]]) -> Vec<Station> {
        let mut md = 0.0;
        let mut out: Vec<Station> = Vec::new();
        for p in points {
            let v = Vector3::from(*p);
            if let Some(last) = out.last() {
                md += (v - last.position_m).norm();
            }
            out.push(Station {
                md_m: md,
                position_m: v,
            });
        }
        out
    }

    /// Two parallel straight bores 8 m apart at different depths: the distance is the
    /// hypotenuse, by hand.
    #[test]
    fn parallel_bores_by_hand() {
        let a = path(&[[0.0, 0.0, 5.0], [50.0, 0.0, 5.0]]);
        let b = path(&[[0.0, 8.0, 11.0], [25.0, 8.0, 11.0], [50.0, 8.0, 11.0]]);
        let x = closest_approach(&a, &b).unwrap();
        assert!((x.distance_m - 10.0).abs() < 1e-12, "{}", x.distance_m);
    }

    /// Crossing bores at right angles, one 3 m above the other: 3 m at the crossing, with the
    /// MDs of the crossing point on each.
    #[test]
    fn crossing_bores_by_hand() {
        let a = path(&[[-20.0, 0.0, 4.0], [20.0, 0.0, 4.0]]);
        let b = path(&[[5.0, -30.0, 7.0], [5.0, 30.0, 7.0]]);
        let x = closest_approach(&a, &b).unwrap();
        assert!((x.distance_m - 3.0).abs() < 1e-12);
        assert!((x.md_a_m - 25.0).abs() < 1e-9 && (x.md_b_m - 30.0).abs() < 1e-9);
        assert!((x.point_a_m - Vector3::new(5.0, 0.0, 4.0)).norm() < 1e-9);
    }

    /// A seeded family of curved bores: the pruned search equals the exhaustive one, and no
    /// pair of points sampled on the two polylines is closer.
    #[test]
    fn pruning_never_changes_the_answer_on_a_seeded_family() {
        let mut rng = crate::seed::SplitMix64(17);
        let mut u = move || rand::Rng::random::<f64>(&mut rng);
        for _ in 0..40 {
            let mut wiggle = |n: usize, east: f64| -> Vec<[f64; 3]> {
                (0..n)
                    .map(|k| {
                        let x = k as f64 * 2.0;
                        [x, east + 3.0 * (0.2 * x + u()).sin(), 5.0 + 4.0 * u()]
                    })
                    .collect()
            };
            let a = path(&wiggle(30, 0.0));
            let b = path(&wiggle(25, 6.0));
            let fast = closest_approach(&a, &b).unwrap();
            let mut slow = f64::INFINITY;
            for i in 0..a.len() - 1 {
                for j in 0..b.len() - 1 {
                    let (_, _, c1, c2) = crate::site::distance::closest_points_segments(
                        &a[i].position_m,
                        &a[i + 1].position_m,
                        &b[j].position_m,
                        &b[j + 1].position_m,
                    );
                    slow = slow.min((c1 - c2).norm());
                }
            }
            assert!(
                (fast.distance_m - slow).abs() < 1e-12,
                "{} {slow}",
                fast.distance_m
            );
            assert!(((fast.point_a_m - fast.point_b_m).norm() - fast.distance_m).abs() < 1e-9);
        }
    }
}

//! The 3D clearance query of a bore under a 100 000-triangle hull: the R*-tree index
//! (`IndexedMesh::clearance`, with the index built beforehand, and the index build itself)
//! against brute force (`clearance_brute`, every segment against every triangle).
//!
//! The site is `generate_site(7)` with a ship-like hull of 500 sections × 100 points
//! (100 000 triangles). The bore is a 200 m polyline of 401 stations (0.5 m apart) along the
//! hull's centreline from stern to bow, 2 m below its deepest point under the hull and rising
//! to the mudline over the last 30 m at each end: the hard case for the index, since most of
//! the bore runs close under the hull.
//!
//! ```sh
//! cargo bench -p mudpen-core --bench site_clearance
//! ```
//!
//! Measured on the shared two-core development machine (criterion medians, other builds
//! running beside it): the indexed query 9.3 ms, the index build 66 ms, brute force 5.8 s;
//! the index answers about 600 times faster, and its build pays for itself on the first query.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use mudpen_core::site::clearance::{clearance_brute, IndexedMesh, HOLE_RADIUS_M};
use mudpen_core::site::generate::{generate_site, GeneratedSite, HullKind, SiteOptions};
use nalgebra::{Vector2, Vector3};

fn site() -> GeneratedSite {
    let options = SiteOptions {
        kind: Some(HullKind::Ship),
        sections: 500,
        section_points: 100,
        cell_m: 1.0,
    };
    generate_site(7, &options).expect("a valid generated site")
}

/// 401 stations over 200 m along the hull's heading through its keel origin.
fn bore(site: &GeneratedSite) -> Vec<Vector3<f64>> {
    let (_, hi) = site.mesh.bounding_box();
    let p = site.pose.position_m;
    let (s, c) = site.pose.heading_rad.sin_cos();
    let along = Vector2::new(c, s);
    let keel = hi.z + 2.0;
    (0..=400)
        .map(|i| {
            let k = -100.0 + 0.5 * i as f64;
            let q = Vector2::new(p.x, p.y) + along * k;
            let mud = site.true_depth_m(q.x, q.y); // the grid may end before the bore does
            let w = ((100.0 - k.abs()) / 30.0).min(1.0);
            Vector3::new(q.x, q.y, mud + w * (keel - mud).max(0.0))
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let site = site();
    assert_eq!(site.mesh.triangles().len(), 100_000);
    let line = bore(&site);
    let index = IndexedMesh::new(site.mesh.clone());
    let a = index.clearance(&line, HOLE_RADIUS_M).expect("a clearance");
    let b = clearance_brute(&site.mesh, &line, HOLE_RADIUS_M).expect("a clearance");
    assert!((a.distance_m - b.distance_m).abs() < 1e-9, "{a:?} vs {b:?}");
    println!(
        "clearance {:.4} m (distance {:.4} m) at segment {}, triangle {}",
        a.clearance_m, a.distance_m, a.segment, a.triangle
    );

    let mut g = c.benchmark_group("site_clearance");
    g.bench_function("indexed query (100k triangles, 400 segments)", |bch| {
        bch.iter(|| black_box(index.clearance(black_box(&line), HOLE_RADIUS_M)))
    });
    g.bench_function("index build (100k triangles)", |bch| {
        bch.iter(|| black_box(IndexedMesh::new(black_box(site.mesh.clone()))))
    });
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(30));
    g.bench_function("brute force (100k triangles, 400 segments)", |bch| {
        bch.iter(|| black_box(clearance_brute(&site.mesh, black_box(&line), HOLE_RADIUS_M)))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

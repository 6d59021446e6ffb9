//! One wire planned under a 100 000-triangle ship-like hull (issue 23, item 6), against the
//! same wire as a 2D wreck:
//! - `site_plan/mesh`: [`plan_wire`], the whole planning under the mesh (the wire frame, the
//!   closed-mesh check, the mudline resampled into the wire frame, the conservative profile of
//!   the mesh, the 2D planner, the replay and the 3D judge, and any retries);
//! - `site_plan/profile`: the same wire as a 2D wreck, the job [`plan_wire`] planned (its hull
//!   the mesh's profile, as a wreck file's `hull.profile`, under the same resampled mudline),
//!   planned by [`ValidWreckSpec::plan`];
//! - `site_plan/profile_flat`: that job on a flat seabed through the entry (the simple form).
//!
//! The wire is the first of [`generate_family`]'s seed 5 with a ship of 500 sections × 100
//! points (100 000 triangles).
//!
//! ```sh
//! cargo bench -p mudpen-io --bench site_plan
//! ```

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use mudpen_core::planner::ValidWreckSpec;
use mudpen_core::site::generate::{HullKind, SiteOptions};
use mudpen_io::site::family::{generate_family, FamilyOptions};
use mudpen_io::site::plan::plan_wire;

fn bench(c: &mut Criterion) {
    let options = FamilyOptions {
        site: SiteOptions {
            kind: Some(HullKind::Ship),
            sections: 500,
            section_points: 100,
            cell_m: 1.0,
        },
        wires: 1,
    };
    let family = generate_family(5, &options).expect("a family wire");
    assert_eq!(family.site.mesh.triangles().len(), 100_000);
    let wire = &family.wires[0].wire;
    let planned = plan_wire(wire).expect("a plan");
    let profile = planned.spec.clone();
    let flat = ValidWreckSpec::new(profile.clone().into_inner()).expect("a valid job");
    for (name, plan) in [
        ("profile", profile.plan().expect("a plan")),
        ("profile_flat", flat.plan().expect("a plan")),
    ] {
        eprintln!(
            "{name}: feasible {}, {} stages, {} candidates",
            plan.report.feasible,
            plan.report.schedule.len(),
            plan.candidates
        );
    }
    eprintln!(
        "mesh: feasible {}, {} stages, {} candidates, margins {:?}",
        planned.feasible,
        planned.report.schedule.len(),
        planned.candidates,
        planned.margins_m
    );
    let mut g = c.benchmark_group("site_plan");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    g.bench_function("mesh", |b| b.iter(|| plan_wire(black_box(wire)).unwrap()));
    g.bench_function("profile", |b| {
        b.iter(|| black_box(&profile).plan().unwrap())
    });
    g.bench_function("profile_flat", |b| {
        b.iter(|| black_box(&flat).plan().unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! A generated lifting job as a [`Job`]: the wires of
//! [`crate::site::family::generate_job_family`] at their stations, for the planner's job
//! family test (`tests/it/job.rs`).
//!
//! Its file form ([`Job::toml`]) is what a job file for these wires would say: the shared
//! tables of the first wire, each wire's station, side, entry and exit offsets from the keel
//! line, and its own clearance and stage budget as overrides. Nothing is read or written.

use std::path::PathBuf;

use mudpen_core::mwd::error_model::ErrorModel;
use nalgebra::{Vector2, Vector3};

use super::schema::{
    ConstraintsOverrideToml, Job, JobEntryToml, JobExitToml, JobFileToml, JobOptionsToml, JobWire,
    JobWireToml, Side,
};
use crate::site::family::JobFamily;

/// The job of `family`, drilled from the stern's wire to the bow's, with the family's
/// separation and the default survey error model.
pub fn job_of_family(family: &JobFamily) -> Job {
    let first = &family.wires[0].wire;
    let pose = &family.site.pose;
    let mut wires = Vec::with_capacity(family.wires.len());
    let mut tables = Vec::with_capacity(family.wires.len());
    for (k, f) in family.wires.iter().enumerate() {
        let name = format!("w{}", k + 1);
        let side = if f.from_starboard {
            Side::Starboard
        } else {
            Side::Port
        };
        let c = pose.to_site(&Vector3::new(f.station_m, 0.0, 0.0));
        let c = Vector2::new(c.x, c.y);
        let u = Vector2::new(f.wire.azimuth_rad.cos(), f.wire.azimuth_rad.sin());
        let at = |p: &Vector3<f64>| (Vector2::new(p.x, p.y) - c).dot(&u);
        let t = &f.wire.toml;
        tables.push(JobWireToml {
            name: name.clone(),
            station_m: f.station_m,
            side: side.name().into(),
            entry: JobEntryToml {
                offset_m: -at(&f.wire.entry_m),
                depth_below_mudline_m: Some(f.wire.entry_below_mudline_m),
                inclination_deg: t.entry.inclination_deg,
            },
            exit: JobExitToml {
                offset_m: at(&f.wire.exit_m),
                tolerance_m: t.exit.tolerance_m,
            },
            constraints: ConstraintsOverrideToml {
                clearance_m: Some(t.constraints.clearance_m),
                max_stages: Some(t.constraints.max_stages),
                ..Default::default()
            },
        });
        wires.push(JobWire {
            name,
            index: k,
            station_m: f.station_m,
            side,
            wire: f.wire.clone(),
        });
    }
    let t = &first.toml;
    let toml = JobFileToml {
        title: Some(format!(
            "generated job {}: {} wires",
            family.seed,
            wires.len()
        )),
        site: t.site.clone(),
        constants: t.constants.clone(),
        bit: t.bit.clone(),
        plate: t.plate.clone(),
        constraints: t.constraints.clone(),
        search: t.search.clone(),
        solver: t.solver.clone(),
        bore: t.bore.clone(),
        wire: t.wire.clone(),
        job: JobOptionsToml {
            separation_m: family.separation_m,
            order: None,
            min_separation_factor: None,
            survey_error: Default::default(),
        },
        wires: tables,
    };
    Job {
        path: PathBuf::from(format!("family-job-{}.toml", family.seed)),
        toml,
        site: first.site.clone(),
        order: (0..wires.len()).collect(),
        wires,
        separation_m: family.separation_m,
        min_separation_factor: None,
        error_model: ErrorModel::default(),
    }
}

//! The job file (`docs/job.md`): its serde types and their validation into a [`Job`].
//!
//! A job is a set of wires under the one hull of a site file. Each wire is given in the hull's
//! own terms: its lift station along the keel, the side its entry is on, and the horizontal
//! offsets of the entry and the exit target from the keel line. The wire then runs square to
//! the keel in plan (its azimuth is the heading ± 90°), from the entry side to the other. Each
//! wire becomes a wire file's [`Wire`] in memory, so that it is planned and judged exactly as
//! `mudpen plan WIRE.toml` plans one.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use mudpen_core::mwd::error_model::ErrorModel;
use mudpen_core::site::clearance::HOLE_RADIUS_M;
use nalgebra::Vector3;
use serde::Deserialize;

use crate::config::{
    base_dir_of, check, from_toml_str, read_text, BitTable, ConstantsToml, PlateToml,
    ScenarioError, SolverToml,
};
use crate::site::schema::{wire_in_site, WireEntryToml, WireExitToml, WireOptionsToml, WireToml};
use crate::site::{load_site, Site, Wire};
use crate::wreck::{BoreToml, ConstraintsToml, SearchToml};

/// A whole job file, as written.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobFileToml {
    /// Optional title.
    pub title: Option<String>,
    /// The site file, relative to the job file.
    pub site: String,
    /// `[constants]`, as in wire files.
    pub constants: Option<ConstantsToml>,
    /// `[bit]`, as in wire files.
    #[serde(default)]
    pub bit: BitTable,
    /// `[plate]`, as in wire files.
    pub plate: PlateToml,
    /// `[constraints]`: every wire's limits, unless the wire overrides them.
    pub constraints: ConstraintsToml,
    /// `[search]`, as in wire files.
    #[serde(default)]
    pub search: SearchToml,
    /// `[solver]`, as in wire files.
    #[serde(default)]
    pub solver: SolverToml,
    /// `[bore]`, as in wire files.
    #[serde(default)]
    pub bore: BoreToml,
    /// `[wire]`: the hole radius and the profile band, as in wire files.
    #[serde(default)]
    pub wire: WireOptionsToml,
    /// `[job]`: the separation and the drilling order.
    pub job: JobOptionsToml,
    /// `[[wires]]`: the wires, at least one.
    pub wires: Vec<JobWireToml>,
}

/// `[job]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobOptionsToml {
    /// The least centre-to-centre distance between any two bores, anywhere along them, m
    /// (finite, ≥ 0).
    pub separation_m: f64,
    /// The drilling order, by wire name; default the order of `[[wires]]`. Every wire once.
    pub order: Option<Vec<String>>,
    /// The least separation factor between any two bores (distance over the two 2σ
    /// position radii along it, `docs/error-model.md`); none required by default.
    pub min_separation_factor: Option<f64>,
    /// `[job.survey_error]`: the survey tool's error model, keys of
    /// [`ErrorModel::KEYS`] (degrees for angles); default the MWD-grade tool's 0.1° and 0.5°
    /// random errors.
    #[serde(default)]
    pub survey_error: BTreeMap<String, f64>,
}

/// The side of the hull a wire's entry is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Port (the hull frame's −y): the wire runs to starboard, azimuth heading + 90°.
    Port,
    /// Starboard (+y): the wire runs to port, azimuth heading − 90°.
    Starboard,
}

impl Side {
    /// The side's name in the job file.
    pub fn name(self) -> &'static str {
        match self {
            Side::Port => "port",
            Side::Starboard => "starboard",
        }
    }
}

/// `[[wires]]`: one wire of the job.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobWireToml {
    /// The wire's name (unique; the folder of its outputs).
    pub name: String,
    /// The lift station: distance along the keel from the hull frame's origin, bow positive,
    /// m. Within the hull's length.
    pub station_m: f64,
    /// The entry's side: "port" or "starboard".
    pub side: String,
    /// `[wires.entry]`.
    pub entry: JobEntryToml,
    /// `[wires.exit]`.
    pub exit: JobExitToml,
    /// `[wires.constraints]`: this wire's overrides of `[constraints]`, every key optional.
    #[serde(default)]
    pub constraints: ConstraintsOverrideToml,
}

/// `[wires.entry]`: the launch point on the entry side.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobEntryToml {
    /// Horizontal distance of the entry from the keel line, square to it, m (> 0).
    pub offset_m: f64,
    /// Depth of G below the mudline, m (≥ 0; default 1 m, a launch pit).
    pub depth_below_mudline_m: Option<f64>,
    /// Inclination, degrees (0 down, 90 horizontal).
    pub inclination_deg: f64,
}

/// `[wires.exit]`: the exit target on the far side.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobExitToml {
    /// Horizontal distance of the target from the keel line, square to it, m (> 0).
    pub offset_m: f64,
    /// The largest horizontal miss of the exit through the mudline, m (> 0).
    pub tolerance_m: f64,
}

/// `[wires.constraints]`: any of `[constraints]`' keys, for one wire.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstraintsOverrideToml {
    /// Overrides `constraints.clearance_m`.
    pub clearance_m: Option<f64>,
    /// Overrides `constraints.min_bend_radius_m`.
    pub min_bend_radius_m: Option<f64>,
    /// Overrides `constraints.bend_window_m`.
    pub bend_window_m: Option<f64>,
    /// Overrides `constraints.max_stages`.
    pub max_stages: Option<i64>,
    /// Overrides `constraints.propulsion_min_n`.
    pub propulsion_min_n: Option<f64>,
    /// Overrides `constraints.propulsion_max_n`.
    pub propulsion_max_n: Option<f64>,
}

impl ConstraintsOverrideToml {
    /// `base` with this wire's overrides.
    pub fn apply(&self, base: &ConstraintsToml) -> ConstraintsToml {
        ConstraintsToml {
            clearance_m: self.clearance_m.unwrap_or(base.clearance_m),
            min_bend_radius_m: self.min_bend_radius_m.unwrap_or(base.min_bend_radius_m),
            bend_window_m: self.bend_window_m.or(base.bend_window_m),
            max_stages: self.max_stages.unwrap_or(base.max_stages),
            propulsion_min_n: self.propulsion_min_n.unwrap_or(base.propulsion_min_n),
            propulsion_max_n: self.propulsion_max_n.unwrap_or(base.propulsion_max_n),
        }
    }
}

/// One wire of a validated job.
#[derive(Debug, Clone)]
pub struct JobWire {
    /// Its name.
    pub name: String,
    /// Its index in `[[wires]]`.
    pub index: usize,
    /// The lift station, m along the keel.
    pub station_m: f64,
    /// The entry's side.
    pub side: Side,
    /// The wire, as a wire file would give it.
    pub wire: Wire,
}

/// A validated job.
#[derive(Debug, Clone)]
pub struct Job {
    /// The job file.
    pub path: PathBuf,
    /// The file as written.
    pub toml: JobFileToml,
    /// The site.
    pub site: Site,
    /// The wires, in `[[wires]]` order.
    pub wires: Vec<JobWire>,
    /// The drilling order: indices into [`Job::wires`].
    pub order: Vec<usize>,
    /// The least centre-to-centre distance between bores, m.
    pub separation_m: f64,
    /// The least separation factor required, if any.
    pub min_separation_factor: Option<f64>,
    /// The survey tool's error model, for the position covariances.
    pub error_model: ErrorModel,
}

/// A scenario error: `key_path = value: message`.
fn invalid(key_path: String, value: String, message: String) -> anyhow::Error {
    ScenarioError::InvalidValue {
        key_path,
        value,
        message,
    }
    .into()
}

/// The hull's extent along its keel (the hull frame's x), m.
fn keel_extent(site: &Site) -> (f64, f64) {
    site.hull
        .mesh()
        .vertices()
        .iter()
        .map(|v| site.pose.to_hull(v).x)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        })
}

/// The wire file `w` of the job stands for: entry and exit placed square to the keel.
fn wire_toml(t: &JobFileToml, w: &JobWireToml, side: Side, site: &Site) -> WireToml {
    let h = site.pose.heading_rad;
    let on_keel = site.pose.to_site(&Vector3::new(w.station_m, 0.0, 0.0));
    // the horizontal direction from the entry side across the hull
    let across = match side {
        Side::Port => h + std::f64::consts::FRAC_PI_2,
        Side::Starboard => h - std::f64::consts::FRAC_PI_2,
    };
    let (n, e) = (across.cos(), across.sin());
    let at = |d: f64| (on_keel.x + d * n, on_keel.y + d * e);
    let (en, ee) = at(-w.entry.offset_m);
    let (xn, xe) = at(w.exit.offset_m);
    WireToml {
        title: Some(format!(
            "{}: wire {}",
            t.title.as_deref().unwrap_or("job"),
            w.name
        )),
        site: t.site.clone(),
        constants: t.constants.clone(),
        bit: t.bit.clone(),
        plate: t.plate.clone(),
        entry: WireEntryToml {
            north_m: en,
            east_m: ee,
            depth_below_mudline_m: Some(w.entry.depth_below_mudline_m.unwrap_or(1.0)),
            depth_m: None,
            azimuth_deg: across.to_degrees().rem_euclid(360.0),
            inclination_deg: w.entry.inclination_deg,
        },
        exit: WireExitToml {
            north_m: xn,
            east_m: xe,
            tolerance_m: w.exit.tolerance_m,
        },
        constraints: w.constraints.apply(&t.constraints),
        search: t.search.clone(),
        solver: t.solver.clone(),
        bore: t.bore.clone(),
        wire: t.wire.clone(),
    }
}

/// Checks one `[[wires]]` entry's own keys; `k` is its index.
fn check_wire(w: &JobWireToml, k: usize, keel: (f64, f64)) -> Result<Side> {
    let key = |s: &str| format!("wires[{k}].{s}");
    let side = match w.side.as_str() {
        "port" => Side::Port,
        "starboard" => Side::Starboard,
        other => {
            return Err(invalid(
                key("side"),
                format!("\"{other}\""),
                "expected \"port\" or \"starboard\"".into(),
            ))
        }
    };
    let p = format!("wires[{k}]");
    check(
        w.station_m.is_finite(),
        &p,
        "station_m",
        w.station_m,
        "a finite distance along the keel, m",
    )?;
    if !(keel.0 < w.station_m && w.station_m < keel.1) {
        return Err(invalid(
            key("station_m"),
            w.station_m.to_string(),
            format!(
                "the station lies outside the hull's length (the keel runs from {:.3} m to \
                 {:.3} m in the hull frame)",
                keel.0, keel.1
            ),
        ));
    }
    for (table, v) in [("entry", w.entry.offset_m), ("exit", w.exit.offset_m)] {
        check(
            v.is_finite() && v > 0.0,
            &format!("{p}.{table}"),
            "offset_m",
            v,
            "a finite distance from the keel line > 0 m",
        )?;
    }
    Ok(side)
}

/// The drilling order as indices, from `job.order` or the file's order.
fn drilling_order(t: &JobFileToml) -> Result<Vec<usize>> {
    let Some(order) = &t.job.order else {
        return Ok((0..t.wires.len()).collect());
    };
    let index: BTreeMap<&str, usize> = t
        .wires
        .iter()
        .enumerate()
        .map(|(k, w)| (w.name.as_str(), k))
        .collect();
    let mut out = Vec::with_capacity(order.len());
    for (k, name) in order.iter().enumerate() {
        let Some(&i) = index.get(name.as_str()) else {
            return Err(invalid(
                format!("job.order[{k}]"),
                format!("\"{name}\""),
                "no wire has that name".into(),
            ));
        };
        if out.contains(&i) {
            return Err(invalid(
                format!("job.order[{k}]"),
                format!("\"{name}\""),
                "the wire is listed twice".into(),
            ));
        }
        out.push(i);
    }
    if let Some(w) = t.wires.iter().enumerate().find(|(i, _)| !out.contains(i)) {
        return Err(ScenarioError::Conflict {
            key_path: "job.order".into(),
            message: format!(
                "wire \"{}\" (wires[{}]) is missing: list every wire once",
                w.1.name, w.0
            ),
        }
        .into());
    }
    Ok(out)
}

/// Checks the wires against each other: unique names, and stations at least a hole's
/// diameter apart (closer, the holes would cut each other under the keel). Wires closer than
/// the separation are allowed: the later one is planned beneath the earlier.
fn check_apart(t: &JobFileToml) -> Result<()> {
    let s = 2.0 * t.wire.hole_radius_m.unwrap_or(HOLE_RADIUS_M);
    for (j, b) in t.wires.iter().enumerate() {
        for (i, a) in t.wires[..j].iter().enumerate() {
            if a.name == b.name {
                return Err(invalid(
                    format!("wires[{j}].name"),
                    format!("\"{}\"", b.name),
                    format!("wires[{i}] has that name too"),
                ));
            }
            if (a.station_m - b.station_m).abs() < s {
                return Err(invalid(
                    format!("wires[{j}].station_m"),
                    b.station_m.to_string(),
                    format!(
                        "within a hole's diameter ({s} m) of wires[{i}] (\"{}\", station {} \
                         m): the wires overlap",
                        a.name, a.station_m
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Validates a parsed job file, with its site loaded. Errors name the key path and value.
fn validate(path: &Path, t: JobFileToml, site: Site) -> Result<Job> {
    check(
        t.job.separation_m.is_finite() && t.job.separation_m >= 0.0,
        "job",
        "separation_m",
        t.job.separation_m,
        "a finite distance >= 0 m",
    )?;
    if let Some(f) = t.job.min_separation_factor {
        check(
            f.is_finite() && f >= 0.0,
            "job",
            "min_separation_factor",
            f,
            "a finite factor >= 0",
        )?;
    }
    let mut error_model = ErrorModel::default();
    for (k, v) in &t.job.survey_error {
        error_model
            .set("job.survey_error", k, *v)
            .map_err(|e| anyhow::anyhow!("{e} (keys: {})", ErrorModel::KEYS.join(", ")))?;
    }
    if t.wires.is_empty() {
        return Err(ScenarioError::MissingKey {
            key_path: "wires".into(),
        }
        .into());
    }
    if let Some((k, w)) = t.wires.iter().enumerate().find(|(_, w)| {
        w.name.is_empty()
            || w.name
                .chars()
                .any(|c| !(c.is_ascii_alphanumeric() || "-_.".contains(c)))
    }) {
        return Err(invalid(
            format!("wires[{k}].name"),
            format!("\"{}\"", w.name),
            "expected letters, digits, '-', '_' or '.' (it names the wire's folder)".into(),
        ));
    }
    check_apart(&t)?;
    let order = drilling_order(&t)?;
    let keel = keel_extent(&site);
    let mut wires = Vec::with_capacity(t.wires.len());
    for (k, w) in t.wires.iter().enumerate() {
        let side = check_wire(w, k, keel)?;
        let wt = wire_toml(&t, w, side, &site);
        let wire = wire_in_site(path, wt, site.clone())
            .with_context(|| format!("wires[{k}] (\"{}\")", w.name))?;
        wires.push(JobWire {
            name: w.name.clone(),
            index: k,
            station_m: w.station_m,
            side,
            wire,
        });
    }
    Ok(Job {
        path: path.to_owned(),
        separation_m: t.job.separation_m,
        min_separation_factor: t.job.min_separation_factor,
        error_model,
        toml: t,
        site,
        wires,
        order,
    })
}

/// Reads and validates a job file and its site. Every error names the file, and the key path
/// and value.
pub fn load_job(path: &Path) -> Result<Job> {
    let text = read_text(path)?;
    let t: JobFileToml = from_toml_str(&text).with_context(|| path.display().to_string())?;
    let site_path = base_dir_of(path).join(&t.site);
    let site = load_site(&site_path)
        .with_context(|| format!("{}: site = \"{}\"", path.display(), t.site))?;
    validate(path, t, site).with_context(|| path.display().to_string())
}

/// Whether TOML text is a job file: it has `[[wires]]` and a `site` string.
pub fn is_job_toml(text: &str) -> bool {
    text.parse::<toml::Table>().is_ok_and(|t| {
        t.get("site").is_some_and(|s| s.is_str()) && t.get("wires").is_some_and(|w| w.is_array())
    })
}

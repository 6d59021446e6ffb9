//! The site file and the wire file (`docs/site.md`): their serde types and their validation
//! into a [`Site`] and a [`Wire`].
//!
//! The wire file reuses the wreck file's tables as they are (`[constants]`, `[bit]`,
//! `[plate]`, `[constraints]`, `[search]`, `[solver]`, `[bore]`), and the site file the
//! `[soils]` and `[seabed]` tables (layers' `top_depth_m` are depths below the mudline; in a
//! site file a layer may give its top as `horizon`, a grid of depths below the datum).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use mudpen_core::site::clearance::{IndexedMesh, HOLE_RADIUS_M};
use mudpen_core::site::grid::{Grid, Mudline};
use mudpen_core::site::pose::WreckPose;
use nalgebra::Vector3;
use serde::Deserialize;

use super::readers::{read_grid_as, read_mesh, GridValues};
use crate::config::{
    base_dir_of, check, from_toml_str, read_text, BitTable, ConstantsToml, PlateToml,
    ScenarioError, SeabedToml, SoilToml, Soils, SolverToml,
};
use crate::wreck::{BoreToml, ConstraintsToml, SearchToml};

/// A whole site file, as written.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteFileToml {
    /// `[site]`: the hull mesh, its pose and the mudline.
    pub site: SiteToml,
    /// `[soils.NAME]`: named user soils, as in wreck files.
    #[serde(default)]
    pub soils: BTreeMap<String, SoilToml>,
    /// `[seabed]`: a uniform soil or layers below the mudline, as in wreck files.
    pub seabed: SeabedToml,
}

/// `[site]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteToml {
    /// The datum depths are measured below (a name for the outputs, e.g. "LAT"). Default
    /// "datum".
    pub datum: Option<String>,
    /// The hull mesh file (`.stl` or `.obj`), relative to the site file, in the hull frame
    /// (x to the bow, y to starboard, z down, origin where the pose puts it).
    pub hull: String,
    /// The mesh's unit: "m" (default), "cm", "mm", "ft" or "in".
    pub units: Option<String>,
    /// `[site.pose]`: where the hull frame's origin is and how the hull lies.
    pub pose: PoseToml,
    /// `[site.mudline]`: a grid file or a flat depth.
    pub mudline: MudlineToml,
}

/// `[site.pose]` (the core's [`WreckPose`], in degrees).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseToml {
    /// North of the hull origin, m.
    pub north_m: f64,
    /// East of the hull origin, m.
    pub east_m: f64,
    /// Depth of the hull origin below the datum, m.
    pub depth_m: f64,
    /// Heading of the bow, degrees from north clockwise. Default 0.
    pub heading_deg: Option<f64>,
    /// Heel, degrees, positive lowers starboard; in (−90, 90). Default 0.
    pub heel_deg: Option<f64>,
    /// Trim, degrees, positive lowers the bow; in (−90, 90). Default 0.
    pub trim_deg: Option<f64>,
}

/// `[site.mudline]`: exactly one of `grid` and `flat_depth_m`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MudlineToml {
    /// A grid file (`.asc` ESRI ASCII grid, `.csv`/`.xyz` east, north, depth, or `.tif`/`.tiff`
    /// GeoTIFF), relative to the site file; depths below the datum, m (see `values`).
    pub grid: Option<String>,
    /// How the grid's values are read: "depth" (below the datum, down positive; the default)
    /// or "elevation" (above the datum, up positive: negated). Only with `grid`.
    pub values: Option<String>,
    /// A flat mudline at this depth below the datum, m.
    pub flat_depth_m: Option<f64>,
}

/// A whole wire file, as written.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WireToml {
    /// Optional title.
    pub title: Option<String>,
    /// The site file, relative to the wire file.
    pub site: String,
    /// `[constants]`, as in wreck files.
    pub constants: Option<ConstantsToml>,
    /// `[bit]`, as in wreck files.
    #[serde(default)]
    pub bit: BitTable,
    /// `[plate]`, as in wreck files.
    pub plate: PlateToml,
    /// `[entry]`: where the bit starts and where it points.
    pub entry: WireEntryToml,
    /// `[exit]`: the exit target on the mudline beyond the hull.
    pub exit: WireExitToml,
    /// `[constraints]`, as in wreck files; `clearance_m` is the 3D clearance from the hole's
    /// wall to the hull mesh.
    pub constraints: ConstraintsToml,
    /// `[search]`, as in wreck files.
    #[serde(default)]
    pub search: SearchToml,
    /// `[solver]`, as in wreck files.
    #[serde(default)]
    pub solver: SolverToml,
    /// `[bore]`, as in wreck files.
    #[serde(default)]
    pub bore: BoreToml,
    /// `[wire]`: the hole and the profile's band.
    #[serde(default)]
    pub wire: WireOptionsToml,
}

/// `[entry]` of a wire file, in the site frame.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WireEntryToml {
    /// North, m.
    pub north_m: f64,
    /// East, m.
    pub east_m: f64,
    /// Depth of G below the mudline, m (≥ 0; a pit below it). Either this or `depth_m`;
    /// default 1 m when neither is given.
    pub depth_below_mudline_m: Option<f64>,
    /// Depth of G below the datum, m, at or below the mudline.
    pub depth_m: Option<f64>,
    /// Azimuth of the wire, degrees from north clockwise.
    pub azimuth_deg: f64,
    /// Inclination, degrees (0 down, 90 horizontal), in [0, 180].
    pub inclination_deg: f64,
}

/// `[exit]` of a wire file: a point on the mudline beyond the hull.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WireExitToml {
    /// North, m.
    pub north_m: f64,
    /// East, m.
    pub east_m: f64,
    /// The largest horizontal miss of the exit through the mudline, m (> 0).
    pub tolerance_m: f64,
}

/// `[wire]`: optional settings of the hole and the planner's profile.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WireOptionsToml {
    /// Radius of the hole around the centreline, m, in (0, 2]. Default
    /// [`HOLE_RADIUS_M`] (0.1 m).
    pub hole_radius_m: Option<f64>,
    /// Margin added to the band each side of the wire's plane in which the hull's deepest
    /// point makes the 2D profile, and to the planner's clearance, m, in [0, 20]. Default
    /// [`DEFAULT_BAND_MARGIN_M`].
    pub band_margin_m: Option<f64>,
}

/// Default `wire.band_margin_m`, m: 0.5 m, a few times a steer stage's sideways drift, so
/// that the hull beside the wire's plane, within the reach of a drifting bore, is in the
/// profile; the plan is judged in 3D anyway, and retried with larger margins.
pub const DEFAULT_BAND_MARGIN_M: f64 = 0.5;

/// A validated site: the placed hull and the mudline.
#[derive(Debug, Clone)]
pub struct Site {
    /// The site file.
    pub path: PathBuf,
    /// `site.hull` as written.
    pub hull_file: String,
    /// The datum's name.
    pub datum: String,
    /// The pose.
    pub pose: WreckPose,
    /// The hull mesh placed in the site frame, indexed for exact clearance.
    pub hull: Arc<IndexedMesh>,
    /// The mudline (depths below the datum).
    pub mudline: Mudline,
    /// The grid's file, when the mudline is a grid.
    pub grid_path: Option<PathBuf>,
    /// `[soils]` and `[seabed]`, for the bore.
    pub soils: BTreeMap<String, SoilToml>,
    /// `[seabed]`; a layer given a `horizon` has a placeholder `top_depth_m` here (strictly
    /// between its neighbours'), which no steer stage uses: its top is its horizon.
    pub seabed: SeabedToml,
    /// The layers' horizons, one entry per layer of `seabed.layers` (`None`: its
    /// `top_depth_m` below the mudline); empty when no layer has one.
    pub horizons: Vec<Option<HorizonGrid>>,
}

/// A layer's top given as a grid of depths below the datum (`seabed.layers[i].horizon`).
#[derive(Debug, Clone)]
pub struct HorizonGrid {
    /// `horizon` as written.
    pub file: String,
    /// The grid's file.
    pub path: PathBuf,
    /// The grid (depths below the datum, after `site.mudline.values`).
    pub grid: Arc<Grid>,
}

/// Takes the `horizon` keys out of the site file's `[[seabed.layers]]` (`table`), putting a
/// placeholder `top_depth_m` in their place (strictly between the neighbours' tops, or 1 m
/// below the one before for the last ones), and returns them, one entry per layer (empty
/// when no layer has one). Errors name the key path.
fn take_horizons(table: &mut toml::Table) -> Result<Vec<Option<String>>> {
    let Some(layers) = table
        .get_mut("seabed")
        .and_then(|s| s.get_mut("layers"))
        .and_then(|l| l.as_array_mut())
    else {
        return Ok(Vec::new());
    };
    let mut horizons = Vec::with_capacity(layers.len());
    for (i, l) in layers.iter_mut().enumerate() {
        let Some(t) = l.as_table_mut() else {
            horizons.push(None);
            continue;
        };
        let Some(h) = t.remove("horizon") else {
            horizons.push(None);
            continue;
        };
        let key = format!("seabed.layers[{i}]");
        let Some(h) = h.as_str() else {
            bail!("{key}.horizon = {h}: expected a grid file name (a string)");
        };
        if i == 0 {
            bail!("{key}.horizon = \"{h}\": the first layer's top is the mudline: give a horizon from the second layer on");
        }
        if t.contains_key("top_depth_m") {
            bail!("{key}: give `top_depth_m` (below the mudline) or `horizon` (a grid below the datum), not both");
        }
        horizons.push(Some(h.to_owned()));
    }
    if horizons.iter().all(Option::is_none) {
        return Ok(Vec::new());
    }
    // placeholders: each run of horizon layers spread evenly between the fixed tops round it
    let top = |l: &toml::Value| {
        l.get("top_depth_m")
            .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
    };
    let mut i = 0;
    while i < layers.len() {
        if horizons[i].is_none() {
            i += 1;
            continue;
        }
        let lo = top(&layers[i - 1]).unwrap_or(0.0);
        let mut j = i;
        while j < layers.len() && horizons[j].is_some() {
            j += 1;
        }
        let hi = layers
            .get(j)
            .and_then(top)
            .unwrap_or(lo + (j - i + 1) as f64);
        for (k, l) in layers.iter_mut().enumerate().take(j).skip(i) {
            let f = (k - i + 1) as f64 / (j - i + 1) as f64;
            if let Some(t) = l.as_table_mut() {
                t.insert("top_depth_m".into(), toml::Value::Float(lo + f * (hi - lo)));
            }
        }
        i = j;
    }
    Ok(horizons)
}

/// A validated wire file, with its site.
#[derive(Debug, Clone)]
pub struct Wire {
    /// The wire file.
    pub path: PathBuf,
    /// The file as written (its shared tables are validated when the job is built).
    pub toml: WireToml,
    /// The site.
    pub site: Site,
    /// The entry (north, east, depth below the datum), m.
    pub entry_m: Vector3<f64>,
    /// The entry's depth below the mudline, m.
    pub entry_below_mudline_m: f64,
    /// The wire's azimuth, rad.
    pub azimuth_rad: f64,
    /// The exit target (north, east, mudline depth below the datum), m.
    pub exit_m: Vector3<f64>,
    /// The hole radius, m.
    pub hole_radius_m: f64,
    /// The profile band's margin, m.
    pub band_margin_m: f64,
}

/// Whether TOML text is a wire file: it has a top-level `site` string.
pub fn is_wire_toml(text: &str) -> bool {
    text.parse::<toml::Table>()
        .is_ok_and(|t| t.get("site").is_some_and(|s| s.is_str()))
}

fn metres_per(units: &str) -> Option<f64> {
    Some(match units {
        "m" => 1.0,
        "cm" => 0.01,
        "mm" => 0.001,
        "ft" => 0.3048,
        "in" => 0.0254,
        _ => return None,
    })
}

/// `values` of the table `table` (`site.mudline`): "depth" (default) or "elevation", and only
/// beside a grid file (`has_grid`).
fn grid_values(values: Option<&str>, table: &str, has_grid: bool) -> Result<GridValues> {
    let bad = |message: &str| ScenarioError::InvalidValue {
        key_path: format!("{table}.values"),
        value: format!("\"{}\"", values.unwrap_or_default()),
        message: message.into(),
    };
    Ok(match values {
        None => GridValues::Depth,
        Some(_) if !has_grid => Err(bad("`values` says how a grid file is read: give `grid`"))?,
        Some("depth") => GridValues::Depth,
        Some("elevation") => GridValues::Elevation,
        Some(_) => Err(bad("expected \"depth\" or \"elevation\""))?,
    })
}

/// Reads and validates a site file: its mesh and grid files are read relative to it. Every
/// error names the file, and the key path and value.
pub fn load_site(path: &Path) -> Result<Site> {
    let text = read_text(path)?;
    let mut table: toml::Table =
        from_toml_str(&text).with_context(|| path.display().to_string())?;
    let horizon_files = take_horizons(&mut table).with_context(|| path.display().to_string())?;
    let t: SiteFileToml = if horizon_files.is_empty() {
        from_toml_str(&text)
    } else {
        from_toml_str(&table.to_string())
    }
    .with_context(|| path.display().to_string())?;
    let s = &t.site;
    let base = base_dir_of(path);
    // the seabed is validated again with the wire's job; here, so that its errors name this file
    let soils = Soils::from_toml(&t.soils, "soils").with_context(|| path.display().to_string())?;
    t.seabed
        .to_core("seabed", &soils)
        .with_context(|| path.display().to_string())?;
    if !t.seabed.geology_change.is_empty() {
        bail!(
            "{}: seabed.geology_change: a bore's seabed does not change in time",
            path.display()
        );
    }
    let units = s.units.as_deref().unwrap_or("m");
    let scale = metres_per(units).ok_or_else(|| ScenarioError::InvalidValue {
        key_path: "site.units".into(),
        value: format!("\"{units}\""),
        message: "expected \"m\", \"cm\", \"mm\", \"ft\" or \"in\"".into(),
    });
    let scale = scale.with_context(|| path.display().to_string())?;
    let pose = site_pose(&s.pose).with_context(|| path.display().to_string())?;
    let mesh_path = base.join(&s.hull);
    let hull = read_mesh(&mesh_path, scale)
        .with_context(|| format!("{}: site.hull = \"{}\"", path.display(), s.hull))?;
    let placed = pose.place(&hull);
    let m = &s.mudline;
    let values = grid_values(m.values.as_deref(), "site.mudline", m.grid.is_some())
        .with_context(|| path.display().to_string())?;
    let (mudline, grid_path) = site_mudline(m, base, values, path)?;
    let horizons = site_horizons(horizon_files, base, values, path)?;
    Ok(Site {
        path: path.to_owned(),
        hull_file: s.hull.clone(),
        datum: s.datum.clone().unwrap_or_else(|| "datum".into()),
        pose,
        hull: Arc::new(IndexedMesh::new(placed)),
        mudline,
        grid_path,
        soils: t.soils,
        seabed: t.seabed,
        horizons,
    })
}

/// The wreck's pose of `[site.pose]`, checked (errors name `site.pose`'s keys).
fn site_pose(p: &PoseToml) -> Result<WreckPose> {
    let heading = p.heading_deg.unwrap_or(0.0);
    check(
        heading.is_finite(),
        "site.pose",
        "heading_deg",
        heading,
        "a finite heading, degrees",
    )?;
    for (key, v) in [("heel_deg", p.heel_deg), ("trim_deg", p.trim_deg)] {
        let v = v.unwrap_or(0.0);
        check(
            v.is_finite() && v.abs() < 90.0,
            "site.pose",
            key,
            v,
            "an angle in (-90, 90) degrees",
        )?;
    }
    let pose = WreckPose {
        position_m: Vector3::new(p.north_m, p.east_m, p.depth_m),
        heading_rad: p.heading_deg.unwrap_or(0.0).to_radians(),
        heel_rad: p.heel_deg.unwrap_or(0.0).to_radians(),
        trim_rad: p.trim_deg.unwrap_or(0.0).to_radians(),
    };
    pose.validate().map_err(|e| anyhow::anyhow!("site.{e}"))?;
    Ok(pose)
}

/// The mudline of `[site.mudline]` (a grid read relative to `base`, or a flat depth) and the
/// grid's path; errors name the site file `path` and the key.
fn site_mudline(
    m: &MudlineToml,
    base: &Path,
    values: GridValues,
    path: &Path,
) -> Result<(Mudline, Option<PathBuf>)> {
    Ok(match (&m.grid, m.flat_depth_m) {
        (Some(g), None) => {
            let gp = base.join(g);
            let grid: Grid = read_grid_as(&gp, values)
                .with_context(|| format!("{}: site.mudline.grid = \"{g}\"", path.display()))?;
            (Mudline::Grid(Arc::new(grid)), Some(gp))
        }
        (None, Some(d)) => {
            check(
                d.is_finite(),
                "site.mudline",
                "flat_depth_m",
                d,
                "a finite depth below the datum, m",
            )
            .with_context(|| path.display().to_string())?;
            (Mudline::Flat { depth_m: d }, None)
        }
        _ => bail!(
            "{}: site.mudline: give exactly one of `grid` (a grid file) and `flat_depth_m`",
            path.display()
        ),
    })
}

/// The layers' horizon grids (`seabed.layers[i].horizon`, read relative to `base`); errors
/// name the site file `path` and the key.
fn site_horizons(
    files: Vec<Option<String>>,
    base: &Path,
    values: GridValues,
    path: &Path,
) -> Result<Vec<Option<HorizonGrid>>> {
    let mut horizons = Vec::with_capacity(files.len());
    for (i, h) in files.into_iter().enumerate() {
        horizons.push(match h {
            None => None,
            Some(file) => {
                let hp = base.join(&file);
                let grid = read_grid_as(&hp, values).with_context(|| {
                    format!(
                        "{}: seabed.layers[{i}].horizon = \"{file}\"",
                        path.display()
                    )
                })?;
                Some(HorizonGrid {
                    file,
                    path: hp,
                    grid: Arc::new(grid),
                })
            }
        });
    }
    Ok(horizons)
}

/// Reads and validates a wire file and its site. The entry must lie in the soil (at or below
/// the mudline) and outside the hull, the exit target on the mudline outside the hull's
/// footprint. Errors name the file, the key path and the value.
pub fn load_wire(path: &Path) -> Result<Wire> {
    let text = read_text(path)?;
    let t: WireToml = from_toml_str(&text).with_context(|| path.display().to_string())?;
    let site_path = base_dir_of(path).join(&t.site);
    let site = load_site(&site_path)
        .with_context(|| format!("{}: site = \"{}\"", path.display(), t.site))?;
    wire_in_site(path, t, site)
}

/// Validates a wire file's text already parsed, `t`, with its site already loaded (a job's
/// wires share one site): [`load_wire`] without the reading. Errors name `path`.
pub fn wire_in_site(path: &Path, t: WireToml, site: Site) -> Result<Wire> {
    let file = || path.display().to_string();
    let e = &t.entry;
    let finite = |k: &str, v: f64, p: &str| check(v.is_finite(), p, k, v, "a finite number");
    finite("north_m", e.north_m, "entry").with_context(file)?;
    finite("east_m", e.east_m, "entry").with_context(file)?;
    finite("azimuth_deg", e.azimuth_deg, "entry").with_context(file)?;
    finite("north_m", t.exit.north_m, "exit").with_context(file)?;
    finite("east_m", t.exit.east_m, "exit").with_context(file)?;
    let grid_file = site
        .grid_path
        .as_deref()
        .unwrap_or(site.path.as_path())
        .display();
    let mud = |n: f64, e: f64, key: &str| {
        site.mudline.depth_at(n, e).map_err(|err| {
            anyhow::anyhow!(
                "{}: {key}.north_m = {n}, {key}.east_m = {e}: the mudline is not known at the \
                 {key} ({grid_file}): {err}",
                file()
            )
        })
    };
    let m0 = mud(e.north_m, e.east_m, "entry")?;
    let (depth, below) = entry_depth(e, m0).with_context(file)?;
    let entry_m = Vector3::new(e.north_m, e.east_m, depth);
    if site.hull.is_closed() && site.hull.contains(&entry_m) {
        bail!(
            "{}: entry = (north {}, east {}, depth {depth:.3}) m: the entry is inside the hull",
            file(),
            e.north_m,
            e.east_m
        );
    }
    let x = &t.exit;
    check(
        x.tolerance_m.is_finite() && x.tolerance_m > 0.0,
        "exit",
        "tolerance_m",
        x.tolerance_m,
        "a finite tolerance > 0 m",
    )
    .with_context(file)?;
    if site.hull.mesh().footprint().contains(x.north_m, x.east_m) {
        bail!(
            "{}: exit = (north {}, east {}) m: the exit target is under the hull's footprint: \
             expected a target beyond the hull",
            file(),
            x.north_m,
            x.east_m
        );
    }
    let exit_m = Vector3::new(x.north_m, x.east_m, mud(x.north_m, x.east_m, "exit")?);
    let w = &t.wire;
    let hole = w.hole_radius_m.unwrap_or(HOLE_RADIUS_M);
    check(
        hole.is_finite() && hole > 0.0 && hole <= 2.0,
        "wire",
        "hole_radius_m",
        hole,
        "a radius in (0, 2] m",
    )
    .with_context(file)?;
    let band = w.band_margin_m.unwrap_or(DEFAULT_BAND_MARGIN_M);
    check(
        band.is_finite() && (0.0..=20.0).contains(&band),
        "wire",
        "band_margin_m",
        band,
        "a margin in [0, 20] m",
    )
    .with_context(file)?;
    Ok(Wire {
        path: path.to_owned(),
        azimuth_rad: e.azimuth_deg.to_radians(),
        toml: t,
        site,
        entry_m,
        entry_below_mudline_m: below,
        exit_m,
        hole_radius_m: hole,
        band_margin_m: band,
    })
}

/// The entry's depth below the datum and below the mudline (at depth `m0` there), m, from
/// `depth_below_mudline_m` or `depth_m` (default 1 m below the mudline); refused above the
/// mudline.
fn entry_depth(e: &WireEntryToml, m0: f64) -> Result<(f64, f64)> {
    let (depth, below) = match (e.depth_below_mudline_m, e.depth_m) {
        (Some(_), Some(_)) => {
            bail!("entry: give one of `depth_below_mudline_m` and `depth_m`, not both")
        }
        (Some(b), None) => (m0 + b, b),
        (None, Some(d)) => (d, d - m0),
        (None, None) => (m0 + 1.0, 1.0),
    };
    if !(below.is_finite() && below >= 0.0) {
        let key = if e.depth_m.is_some() {
            "entry.depth_m"
        } else {
            "entry.depth_below_mudline_m"
        };
        let value = e.depth_m.or(e.depth_below_mudline_m).unwrap_or(f64::NAN);
        bail!(
            "{key} = {value}: the entry is above the mudline ({m0:.3} m below the datum \
             there): expected an entry at or below it"
        );
    }
    Ok((depth, below))
}

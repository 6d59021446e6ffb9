//! A seeded family of wires under generated sites, feasible by construction (issue 23): for
//! the planner's tests and benchmark.
//!
//! **The site** is [`generate_site`]'s (a barge or a ship-like hull 30-120 m long, 8-25 m in
//! beam, heeled 0-15°, trimmed 0-5°, buried 0.5-4 m in a scour pit on a sloping mudline), its
//! grid widened by [`GRID_WIDENING_M`] each side (sampling the same generating mudline on the
//! same lattice, so the grid is unchanged where it was) so that it covers the long, shallow
//! exits of the wires. The seabed is one soil (`paper-a` or `middle`), or a soft top layer
//! (`soft` or `paper-a`) over a stiffer one (`paper-a`, `middle` or `hard`) 1.2-3.5 m below the
//! mudline. The bit has the V1 constants and a 30° plate of 0.025 m².
//!
//! **A wire** crosses square to the keel at a random station (within 35 % of the length of
//! midships), from a random side. Its entry lies on that line, in a launch pit 0-1.5 m below
//! the mudline, dipping 10-25° below horizontal toward the hull. Around it a **witness
//! schedule** is built and simulated with the wire's own bore (the wire frame's job under the
//! resampled mudline, [`replay_wire`]): drops (0-2 steers down), a tangent, builds until the
//! bore rises at 10-25°, and a drill to the mudline. Every steer has a random propulsion in
//! the limits, lowered until its deflection fits the bend budget; drills between steers are
//! longer than the bend window. The entry is moved along the line (a few fixed-point steps)
//! until the tangent reaches the depth of the hull's deepest point in the band plus a random
//! 0.5-1.5 m, plus the hole and the profile's margin, 1-4 m before the hull.
//!
//! **Feasible by construction.** The witness is replayed under the site ([`replay_wire`]) and
//! measured by the wire's own judge: its 3D clearance to the mesh and the planner's 2D
//! clearance on its conservative profile (less the hole and the margin). The wire's required
//! clearance is the smaller of the two less a random slack of [`SLACK_M`], and its exit target
//! is where the witness comes up through the mudline beyond the hull. The stage budget is the
//! witness's stages plus 6 (at least 25). The finished wire is replayed once more with the
//! witness, and the draw is kept only if [`replay_wire`] calls it feasible; otherwise (and
//! for a witness that surfaces early, never rises, or passes the hull with less than
//! [`MIN_CLEARANCE_M`]) the wire is drawn again. The same seed and options give the same
//! wires.
//!
//! Hand-written: the wires are specific to this bit and this site model.

use std::f64::consts::{FRAC_PI_2, PI};
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{bail, Result};
use mudpen_core::bore::{BoreStage, Detail, ValidBoreSpec};
use mudpen_core::crossing::{steer_within_bend, SteerLimits};
use mudpen_core::planner::commanded;
use mudpen_core::site::clearance::{IndexedMesh, HOLE_RADIUS_M};
use mudpen_core::site::generate::{generate_site, GeneratedSite, SiteOptions};
use mudpen_core::site::grid::{Grid, GridSpec, Mudline};
use mudpen_core::site::separation::closest_approach;
use nalgebra::{Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::plan::{replay_wire, SitePlan};
use super::schema::{
    Site, Wire, WireEntryToml, WireExitToml, WireOptionsToml, WireToml, DEFAULT_BAND_MARGIN_M,
};
use crate::config::{LayerToml, PlateToml, SeabedToml, SoilRef};
use crate::wreck::ConstraintsToml;

/// The slack taken off the witness's clearance for the required clearance, m (drawn in this
/// range; its least value covers the millimetre the wire frame's resampled mudline can move
/// between the measuring replay and the final one).
pub const SLACK_M: (f64, f64) = (0.02, 0.3);
/// The smallest required clearance of a family wire, m.
pub const MIN_CLEARANCE_M: f64 = 0.3;
/// How much the generated site's grid is widened each side, m.
pub const GRID_WIDENING_M: f64 = 60.0;
/// The exit tolerance of every family wire, m.
pub const EXIT_TOLERANCE_M: f64 = 0.5;
const MIN_BEND_RADIUS_M: f64 = 10.0;
const BEND_WINDOW_M: f64 = 3.0;
const PROPULSION_MIN_N: f64 = 1500.0;
const PROPULSION_MAX_N: f64 = 30000.0;
/// Draws of a wire before the generator gives up on a site.
pub const DRAWS: usize = 60;

/// What to generate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FamilyOptions {
    /// The site's hull and grid.
    pub site: SiteOptions,
    /// Wires per site. Default 2.
    pub wires: usize,
}

impl Default for FamilyOptions {
    fn default() -> Self {
        Self {
            site: SiteOptions::default(),
            wires: 2,
        }
    }
}

/// One wire of the family, with its witness.
#[derive(Debug, Clone)]
pub struct FamilyWire {
    /// The wire (in memory: its paths name the seed and are never read).
    pub wire: Wire,
    /// The witness schedule, as `schedule.csv` would command it.
    pub witness: Vec<BoreStage>,
    /// The witness replayed under the finished wire: feasible.
    pub replay: SitePlan,
    /// The station of the crossing along the hull (hull frame x, m; + to the bow).
    pub station_m: f64,
    /// Whether the entry is on the starboard side.
    pub from_starboard: bool,
    /// The slack between the witness's clearance and the required clearance, m.
    pub slack_m: f64,
}

/// A generated site and its wires.
#[derive(Debug, Clone)]
pub struct SiteFamily {
    /// The seed.
    pub seed: u64,
    /// The site (with the widened grid).
    pub site: GeneratedSite,
    /// The wires.
    pub wires: Vec<FamilyWire>,
}

/// The wires of one site: the drawn site, as a [`Site`], and its random stream.
struct Ctx {
    seed: u64,
    generated: GeneratedSite,
    site: Site,
}

/// `site` with its grid widened by [`GRID_WIDENING_M`] each side, on the same lattice.
fn widened(mut site: GeneratedSite) -> Result<GeneratedSite> {
    let s = site.grid.spec().clone();
    let k = (GRID_WIDENING_M / s.cell_north_m.min(s.cell_east_m)).ceil() as usize;
    let (rows, cols) = (s.rows + 2 * k, s.cols + 2 * k);
    let n0 = s.origin_north_m - k as f64 * s.cell_north_m;
    let e0 = s.origin_east_m - k as f64 * s.cell_east_m;
    let values = (0..rows)
        .flat_map(|r| (0..cols).map(move |c| (r, c)))
        .map(|(r, c)| {
            site.true_depth_m(
                n0 + r as f64 * s.cell_north_m,
                e0 + c as f64 * s.cell_east_m,
            )
        })
        .collect();
    let grid = Grid::new(GridSpec {
        origin_north_m: n0,
        origin_east_m: e0,
        rows,
        cols,
        values,
        ..s
    })?;
    site.grid = Arc::new(grid);
    Ok(site)
}

/// The seabed of a family site (see the module doc).
fn draw_seabed(rng: &mut Xoshiro256PlusPlus) -> SeabedToml {
    let name = |s: &str| SoilRef::Name(s.to_owned());
    let pick =
        |rng: &mut Xoshiro256PlusPlus, from: &[&str]| name(from[rng.random_range(0..from.len())]);
    if rng.random_bool(0.5) {
        return SeabedToml {
            soil: Some(pick(rng, &["paper-a", "middle"])),
            layers: None,
            geology_change: Vec::new(),
        };
    }
    let top = pick(rng, &["soft", "paper-a"]);
    let depth = (rng.random_range(1.2..3.5f64) * 1000.0).round() / 1000.0;
    let below = pick(rng, &["paper-a", "middle", "hard"]);
    SeabedToml {
        soil: None,
        layers: Some(vec![
            LayerToml {
                top_depth_m: 0.0,
                soil: top,
            },
            LayerToml {
                top_depth_m: depth,
                soil: below,
            },
        ]),
        geology_change: Vec::new(),
    }
}

/// The in-memory [`Site`] of a generated site.
fn site_of(seed: u64, g: &GeneratedSite, seabed: SeabedToml) -> Site {
    Site {
        path: PathBuf::from(format!("family-site-{seed}.toml")),
        hull_file: format!("family-hull-{seed}.stl"),
        datum: "datum".into(),
        pose: g.pose,
        hull: Arc::new(IndexedMesh::new(g.mesh.clone())),
        mudline: Mudline::Grid(Arc::clone(&g.grid)),
        grid_path: None,
        soils: Default::default(),
        seabed,
        horizons: Vec::new(),
    }
}

/// One wire's geometry and limits, as drawn.
#[derive(Debug, Clone, Copy)]
struct WireDraw {
    entry: Vector2<f64>,
    below_m: f64,
    azimuth_deg: f64,
    inclination_deg: f64,
    exit: Vector2<f64>,
    clearance_m: f64,
    max_stages: i64,
}

/// The wire of `d` under `ctx`'s site; an error for what [`super::load_wire`] would refuse of
/// a drawn wire (the entry inside the hull or off the grid, the exit under the hull's
/// footprint or off the grid), so that the draw is made again.
fn make_wire(ctx: &Ctx, k: usize, d: &WireDraw) -> Result<Wire> {
    let site = &ctx.site;
    let m0 = site.mudline.depth_at(d.entry.x, d.entry.y)?;
    let entry_m = Vector3::new(d.entry.x, d.entry.y, m0 + d.below_m);
    if site.hull.contains(&entry_m) {
        bail!("family wire {k}: entry = {entry_m:?}: the entry is inside the hull");
    }
    if site.hull.mesh().footprint().contains(d.exit.x, d.exit.y) {
        bail!(
            "family wire {k}: exit = {:?}: the exit target is under the hull",
            d.exit
        );
    }
    let exit_m = Vector3::new(
        d.exit.x,
        d.exit.y,
        site.mudline.depth_at(d.exit.x, d.exit.y)?,
    );
    let toml = WireToml {
        title: Some(format!("family site {} wire {k}", ctx.seed)),
        site: site.path.display().to_string(),
        constants: None,
        bit: Default::default(),
        plate: PlateToml {
            guiding_angle_deg: 30.0,
            area_m2: Some(0.025),
        },
        entry: WireEntryToml {
            north_m: d.entry.x,
            east_m: d.entry.y,
            depth_below_mudline_m: Some(d.below_m),
            depth_m: None,
            azimuth_deg: d.azimuth_deg,
            inclination_deg: d.inclination_deg,
        },
        exit: WireExitToml {
            north_m: d.exit.x,
            east_m: d.exit.y,
            tolerance_m: EXIT_TOLERANCE_M,
        },
        constraints: ConstraintsToml {
            clearance_m: d.clearance_m,
            min_bend_radius_m: MIN_BEND_RADIUS_M,
            bend_window_m: Some(BEND_WINDOW_M),
            max_stages: d.max_stages,
            propulsion_min_n: PROPULSION_MIN_N,
            propulsion_max_n: PROPULSION_MAX_N,
        },
        search: Default::default(),
        solver: Default::default(),
        bore: Default::default(),
        wire: WireOptionsToml::default(),
    };
    Ok(Wire {
        path: PathBuf::from(format!("family-site-{}-wire-{k}.toml", ctx.seed)),
        azimuth_rad: d.azimuth_deg.to_radians(),
        toml,
        site: site.clone(),
        entry_m,
        entry_below_mudline_m: d.below_m,
        exit_m,
        hole_radius_m: HOLE_RADIUS_M,
        band_margin_m: DEFAULT_BAND_MARGIN_M,
    })
}

/// A steer of toolface `toolface_rad` at propulsion `f` appended to `sched`, its propulsion
/// lowered (at most 8 times) until its deflection fits the bend budget of one steer a window
/// ([`steer_within_bend`]).
fn witness_steer(
    bore: &ValidBoreSpec,
    sched: &mut Vec<BoreStage>,
    toolface_rad: f64,
    f: f64,
) -> Result<()> {
    let limits = SteerLimits {
        min_bend_radius_m: MIN_BEND_RADIUS_M,
        bend_window_m: BEND_WINDOW_M,
        propulsion_min_n: PROPULSION_MIN_N,
    };
    Ok(steer_within_bend(bore, sched, toolface_rad, f, &limits)?)
}

/// A draw's outcome: the value, or why the draw makes none (it is drawn again).
type Drawn<T> = std::result::Result<T, &'static str>;

/// The random parts of a witness, drawn once per wire.
#[derive(Debug, Clone)]
struct WitnessDraw {
    drops: usize,
    lateral_rad: f64,
    /// Propulsions of up to 2 drops then up to 8 builds, N.
    forces_n: Vec<f64>,
    /// Drills between steers, m.
    spacings_m: Vec<f64>,
    /// Depth below the hull's deepest point in the band (plus the hole and the margin) the
    /// builds aim the bore's bottom at, m.
    under_m: f64,
    /// How much shallower than that the builds start, m.
    early_m: f64,
    /// How far before the hull they start, m.
    before_m: f64,
    /// Extra tangent past that point, as a share of the hull's width along the wire.
    extra_share: f64,
    rise_rad: f64,
}

fn draw_witness(rng: &mut Xoshiro256PlusPlus) -> WitnessDraw {
    let lateral_rad = if rng.random_bool(0.5) {
        0.0
    } else {
        rng.random_range(-0.15..0.15)
    };
    WitnessDraw {
        drops: rng.random_range(0..=2),
        lateral_rad,
        forces_n: (0..10)
            .map(|_| {
                rng.random_range(PROPULSION_MIN_N..=PROPULSION_MAX_N)
                    .round()
            })
            .collect(),
        spacings_m: (0..10)
            .map(|_| rng.random_range(BEND_WINDOW_M + 0.2..BEND_WINDOW_M + 3.0))
            .map(|l: f64| (l * 1000.0).ceil() / 1000.0)
            .collect(),
        under_m: rng.random_range(0.5..1.5),
        early_m: rng.random_range(0.0..2.5),
        before_m: rng.random_range(1.0..6.0),
        extra_share: rng.random_range(0.0..0.3),
        rise_rad: rng.random_range(10.0f64..25.0).to_radians(),
    }
}

/// The drops of the witness (drop steers with the drills between them, no tangent yet).
fn witness_drops(bore: &ValidBoreSpec, wd: &WitnessDraw) -> Result<Vec<BoreStage>> {
    let mut sched = Vec::new();
    for k in 0..wd.drops {
        if k > 0 {
            sched.push(BoreStage::Drill {
                length_m: wd.spacings_m[k - 1],
            });
        }
        witness_steer(bore, &mut sched, PI - wd.lateral_rad, wd.forces_n[k])?;
    }
    Ok(sched)
}

/// The rest of the witness after `sched` (the drops and the tangent): builds until the bore
/// rises at the drawn angle, then a drill to the mudline; `None` when it surfaces during the
/// builds or never rises.
fn witness_builds(
    bore: &ValidBoreSpec,
    mut sched: Vec<BoreStage>,
    wd: &WitnessDraw,
) -> Result<Drawn<Vec<BoreStage>>> {
    for k in 0..8 {
        if k > 0 {
            sched.push(BoreStage::Drill {
                length_m: wd.spacings_m[2 + k - 1],
            });
        }
        witness_steer(bore, &mut sched, wd.lateral_rad, wd.forces_n[2 + k])?;
        let run = bore.run(&sched, Detail::StageEnds)?;
        if run.surfaced.is_some() {
            return Ok(Err("the witness surfaces during the builds"));
        }
        if -run.end.axis().z >= wd.rise_rad.sin() {
            break;
        }
    }
    let run = bore.run(&sched, Detail::StageEnds)?;
    let t = run.end.axis();
    if -t.z < 0.05 {
        return Ok(Err("the witness does not rise"));
    }
    // long enough to come up through the mudline however it lies: the run is cut there
    let below = bore.mudline().depth_below(&run.end.position_m).max(0.0);
    sched.push(BoreStage::Drill {
        length_m: (3.0 * below / -t.z + 20.0).ceil(),
    });
    let run = bore.run(&sched, Detail::StageEnds)?;
    if run.surfaced.is_none() {
        return Ok(Err("the witness does not come up through the mudline"));
    }
    Ok(Ok(run.stages.iter().map(commanded).collect()))
}

/// The wire frame's bore and profile of the wire `d` (a replay of a short drill).
fn probe(ctx: &Ctx, d: &WireDraw) -> Result<(ValidBoreSpec, f64, f64)> {
    let w = make_wire(ctx, 0, d)?;
    let p = replay_wire(&w, &[BoreStage::Drill { length_m: 0.5 }])?;
    Ok((
        p.spec.bore().clone(),
        p.spec.hull.deepest_m(),
        p.spec.hull.extent().0,
    ))
}

/// Places the entry (see the module doc) and builds the witness of `d` and `wd`: the wire
/// draw with its entry moved, and the witness; `None` for a draw that makes none.
fn place_and_build(
    ctx: &Ctx,
    mut d: WireDraw,
    line: (Vector2<f64>, Vector2<f64>, f64, f64),
    wd: &WitnessDraw,
) -> Result<Drawn<(WireDraw, Vec<BoreStage>)>> {
    let (p, u, s0, s1) = line;
    let mut dist = 15.0;
    for _ in 0..12 {
        d.entry = p + u * (s0 - dist);
        let (bore, deepest, x0) = probe(ctx, &d)?;
        let z_req = deepest + wd.under_m + HOLE_RADIUS_M + DEFAULT_BAND_MARGIN_M - wd.early_m;
        let mut sched = witness_drops(&bore, wd)?;
        let run = bore.run(&sched, Detail::StageEnds)?;
        let t = run.end.axis();
        if run.surfaced.is_some() || t.z < 5f64.to_radians().sin() {
            return Ok(Err("the drops surface or level off"));
        }
        let e = run.end.position_m;
        let l1 = ((z_req - e.z) / t.z).max(0.0);
        let shift = e.x + t.x * l1 - (x0 - wd.before_m);
        // the hull's start is known to a profile bin (0.25 m)
        if shift.abs() > 0.3 {
            dist += shift;
            if !(2.0..=120.0).contains(&dist) {
                return Ok(Err("no entry reaches the hull's depth before it"));
            }
            continue;
        }
        let extra = wd.extra_share * (s1 - s0);
        let tangent = ((l1 + extra / t.x.max(0.5)) * 1000.0).ceil() / 1000.0;
        sched.push(BoreStage::Drill {
            length_m: tangent.max(0.001),
        });
        return Ok(witness_builds(&bore, sched, wd)?.map(|s| (d, s)));
    }
    Ok(Err("the entry's placement does not settle"))
}

/// Draws wire `k` of the site once; `Ok(Err(why))` when the draw makes no feasible wire.
fn draw_wire(
    ctx: &Ctx,
    k: usize,
    station: Option<f64>,
    rng: &mut Xoshiro256PlusPlus,
) -> Result<Drawn<FamilyWire>> {
    let g = &ctx.generated;
    let drawn_station = rng.random_range(-0.35..=0.35) * g.hull.length_m;
    let station_m = station.unwrap_or(drawn_station);
    let from_starboard = rng.random_bool(0.5);
    // the wire points across the hull: to port from the starboard side
    let side = if from_starboard { -1.0 } else { 1.0 };
    let az = (g.pose.heading_rad + side * FRAC_PI_2).rem_euclid(2.0 * PI);
    let azimuth_deg = (az.to_degrees() * 1000.0).round() / 1000.0;
    let u = Vector2::new(
        azimuth_deg.to_radians().cos(),
        azimuth_deg.to_radians().sin(),
    );
    let c = g.pose.to_site(&Vector3::new(station_m, 0.0, 0.0));
    let p = Vector2::new(c.x, c.y);
    let Some((s0, s1)) = ctx.site.hull.mesh().footprint().extent_along(p, u) else {
        return Ok(Err("the line misses the footprint"));
    };
    let below_m = if rng.random_bool(0.3) {
        0.0
    } else {
        (rng.random_range(0.5..1.5f64) * 1000.0).round() / 1000.0
    };
    let dip_deg: f64 = rng.random_range(10.0..25.0);
    let wd = draw_witness(rng);
    let slack_m = rng.random_range(SLACK_M.0..SLACK_M.1);
    let draft = WireDraw {
        entry: p,
        below_m,
        azimuth_deg,
        inclination_deg: ((90.0 - dip_deg) * 1000.0).round() / 1000.0,
        exit: p + u * (s1 + 20.0),
        clearance_m: wd.under_m,
        max_stages: 40,
    };
    let (mut d, witness) = match place_and_build(ctx, draft, (p, u, s0, s1), &wd)? {
        Ok(x) => x,
        Err(why) => return Ok(Err(why)),
    };
    // measure the witness with a wide band (a deeper, more conservative profile than the
    // finished wire's), then set the clearance and the exit from its measures
    d.clearance_m = 4.0;
    let measured = replay_wire(&make_wire(ctx, k, &d)?, &witness)?;
    let (Some(exit), Some(c2d)) = (measured.judge.exit_point_m, measured.report.clearance_min_m)
    else {
        return Ok(Err("the witness has no exit beyond the hull"));
    };
    if !measured.judge.in_soil {
        return Ok(Err("the witness leaves the soil"));
    }
    let c2d = c2d - HOLE_RADIUS_M - DEFAULT_BAND_MARGIN_M;
    let required = ((measured.judge.clearance_m.min(c2d) - slack_m) * 1000.0).floor() / 1000.0;
    if !(MIN_CLEARANCE_M..4.0).contains(&required) {
        return Ok(Err("the witness's clearance is out of range"));
    }
    d.clearance_m = required;
    d.exit = Vector2::new(exit[0], exit[1]);
    d.max_stages = (witness.len() as i64 + 6).max(25);
    let wire = make_wire(ctx, k, &d)?;
    let replay = replay_wire(&wire, &witness)?;
    if !replay.feasible {
        return Ok(Err("the finished wire's witness replays infeasible"));
    }
    Ok(Ok(FamilyWire {
        wire,
        witness,
        replay,
        station_m,
        from_starboard,
        slack_m,
    }))
}

/// The site of `seed` and its wires (see the module doc). Errors for invalid `options`, or
/// when [`DRAWS`] draws of a wire make none (the options cannot make a family; the error
/// gives the last draw's failure). A draw that fails (a wire off the grid, or an entry in the
/// hull) is drawn again, as one that makes no feasible witness is.
pub fn generate_family(seed: u64, options: &FamilyOptions) -> Result<SiteFamily> {
    let (ctx, mut rng) = site_ctx(seed, &options.site)?;
    let stations = vec![None; options.wires];
    let wires = draw_wires(&ctx, &mut rng, &stations, None)?;
    Ok(SiteFamily {
        seed,
        site: ctx.generated,
        wires,
    })
}

/// The site of `seed` (widened) and the family's random stream, after the seabed's draw.
fn site_ctx(seed: u64, options: &SiteOptions) -> Result<(Ctx, Xoshiro256PlusPlus)> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x5eed_f00d_5173_0023);
    let generated = widened(generate_site(seed, options)?)?;
    let seabed = draw_seabed(&mut rng);
    let ctx = Ctx {
        seed,
        site: site_of(seed, &generated, seabed),
        generated,
    };
    Ok((ctx, rng))
}

/// One wire per entry of `stations` (a fixed station, or `None` for a drawn one), each drawn
/// up to [`DRAWS`] times. With `separation_m`, a draw whose witness comes closer than that to
/// an earlier wire's witness (centre to centre, [`closest_approach`]) is drawn again.
fn draw_wires(
    ctx: &Ctx,
    rng: &mut Xoshiro256PlusPlus,
    stations: &[Option<f64>],
    separation_m: Option<f64>,
) -> Result<Vec<FamilyWire>> {
    let seed = ctx.seed;
    let mut wires: Vec<FamilyWire> = Vec::with_capacity(stations.len());
    for (k, &station) in stations.iter().enumerate() {
        let mut found = None;
        let mut why: std::collections::BTreeMap<String, usize> = Default::default();
        for _ in 0..DRAWS {
            match draw_wire(ctx, k, station, rng) {
                Ok(Ok(w)) => {
                    let too_close = separation_m.is_some_and(|s| {
                        wires.iter().any(|o| {
                            closest_approach(&o.replay.stations, &w.replay.stations)
                                .is_some_and(|a| a.distance_m < s)
                        })
                    });
                    if too_close {
                        *why.entry("the witness comes too close to an earlier one".into())
                            .or_default() += 1;
                        continue;
                    }
                    found = Some(w);
                    break;
                }
                Ok(Err(r)) => *why.entry(r.to_owned()).or_default() += 1,
                Err(e) => *why.entry(format!("{e:#}")).or_default() += 1,
            }
        }
        let Some(w) = found else {
            bail!(
                "family seed {seed}, wire {k}: {DRAWS} draws made no feasible wire ({why:?}): \
                 the options cannot make this family"
            );
        };
        wires.push(w);
    }
    Ok(wires)
}

/// What lifting job to generate ([`generate_job_family`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JobFamilyOptions {
    /// The site's hull and grid.
    pub site: SiteOptions,
    /// The range of the wire count, drawn uniformly and capped by what the hull's length
    /// holds at [`Self::min_spacing_m`]. Default 2-12.
    pub wires: (usize, usize),
    /// The least centre-to-centre distance of any two bores, m. Default 2 m.
    pub separation_m: f64,
    /// The stations' spacing along the keel: the widest spacing that fits 70 % of the hull's
    /// length, at most [`Self::max_spacing_m`]. Default at most 8 m.
    pub max_spacing_m: f64,
    /// The least spacing, m. Default 4 m (twice the default separation).
    pub min_spacing_m: f64,
}

impl Default for JobFamilyOptions {
    fn default() -> Self {
        Self {
            site: SiteOptions::default(),
            wires: (2, 12),
            separation_m: 2.0,
            max_spacing_m: 8.0,
            min_spacing_m: 4.0,
        }
    }
}

/// A generated lifting job: a site and its wires at evenly spaced stations along the keel,
/// each with its witness, every two witnesses at least the separation apart.
#[derive(Debug, Clone)]
pub struct JobFamily {
    /// The seed.
    pub seed: u64,
    /// The site (with the widened grid).
    pub site: GeneratedSite,
    /// The wires, by station from the stern.
    pub wires: Vec<FamilyWire>,
    /// The stations' spacing, m.
    pub spacing_m: f64,
    /// The job's least separation, m.
    pub separation_m: f64,
}

/// The lifting job of `seed` (issue 24's family): the site as [`generate_family`]'s, then a
/// wire count n drawn in `options.wires`, capped so that n stations at the least spacing fit
/// 70 % of the hull's length; the stations are centred on midships at the widest spacing
/// that fits, at most the largest. Each wire is drawn at its station (entry side at random)
/// as a family wire is, feasible by construction, and again while its witness comes within
/// the separation of an earlier wire's: the witnesses are a feasible job, every wire
/// feasible with the others in place. Errors for invalid options or a wire that
/// [`DRAWS`] draws do not make.
pub fn generate_job_family(seed: u64, options: &JobFamilyOptions) -> Result<JobFamily> {
    let (lo, hi) = options.wires;
    if !(2 <= lo && lo <= hi) {
        bail!(
            "job family: wires = {:?}: a range of at least 2 wires",
            options.wires
        );
    }
    if !(options.separation_m >= 0.0
        && options.min_spacing_m > options.separation_m
        && options.max_spacing_m >= options.min_spacing_m)
    {
        bail!(
            "job family: separation {} m, spacing {}-{} m: the spacing must exceed the \
             separation",
            options.separation_m,
            options.min_spacing_m,
            options.max_spacing_m
        );
    }
    let (ctx, mut rng) = site_ctx(seed, &options.site)?;
    let span = 0.7 * ctx.generated.hull.length_m;
    let fits = 1 + (span / options.min_spacing_m).floor() as usize;
    let n = rng.random_range(lo..=hi).min(fits).max(2);
    let spacing_m = (span / (n - 1) as f64).min(options.max_spacing_m);
    if spacing_m < options.min_spacing_m {
        bail!(
            "job family seed {seed}: a hull of {:.1} m holds no 2 wires {} m apart",
            ctx.generated.hull.length_m,
            options.min_spacing_m
        );
    }
    let mid = 0.5 * (n - 1) as f64;
    let stations: Vec<Option<f64>> = (0..n).map(|k| Some((k as f64 - mid) * spacing_m)).collect();
    let wires = draw_wires(&ctx, &mut rng, &stations, Some(options.separation_m))?;
    Ok(JobFamily {
        seed,
        site: ctx.generated,
        wires,
        spacing_m,
        separation_m: options.separation_m,
    })
}

//! A seeded generator of threading crossings: feasible by construction, or infeasible by the
//! planner's geometric bound.
//!
//! A **feasible** crossing is built around a *witness*: a random schedule within the limits
//! (drops, a tangent, builds, each steer at a random propulsion in the limits, each drill
//! between steers longer than the bend window so that no two steers share one, every steer's
//! deflection within the bend budget), simulated with the stage dynamics and run to the seabed.
//! A box hull with bilge radius (beam 8-25 m, random bilge, list and north offset) is put above
//! the witness's path with at least the required clearance (its keel is the deepest that keeps
//! the clearance, minus a random slack), and the exit target is the witness's surfacing point.
//! The witness therefore threads it: the generator checks that with the planner's own judge.
//!
//! An **infeasible** crossing starts from a feasible one, moves the hull to start 0.5 m after
//! the entry and deepens it until the geometric bound
//! ([`crate::planner::bound::geometric_radius_bound`], with the steers' translation and the
//! stage budget, from the planner's own capacity table [`capacity_of`]) is tighter than the
//! minimum bend radius by a random factor. That bound is proven for every schedule the judge
//! accepts, so no schedule threads it.
//!
//! A **hardened** crossing ([`hardened`]) is a feasible one made harder, a realistic job the
//! planner may or may not be able to thread.
//!
//! The same seed and options give the same crossing. Used by the planner's tests and by
//! `benches/planner.rs`. Hand-written: the crossings are specific to this bit.

pub mod hardened;

pub use hardened::{generate_hardened, Hardened, Hardening};

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::bore::{BoreSpec, BoreStage, Detail, ValidBoreSpec};
use crate::error::StageError;
use crate::params::{BitConstants, GuidingPlate};
use crate::planner::bound::geometric_radius_bound;
use crate::planner::search::capacity_of;
use crate::planner::{clearance_min, BoreReport, ExitKind, HullProfile, SearchOptions, WreckSpec};
use crate::soil::{Layer, Soil};
use crate::stage::SolverOptions;

/// The seabed of a generated crossing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeabedKind {
    /// One soil, drawn from the presets `paper-a` and `middle`.
    Uniform,
    /// A soft top layer (`soft` or `paper-a`) over a stiffer one (`paper-a`, `middle` or
    /// `hard`), the boundary 1.2-3.5 m down.
    Layered,
    /// One stiff clay, the preset `middle` (C = 50 kPa, φ = 25°). The V1 constants hardly
    /// steer in it (no deflection below about 3 kN of propulsion), and with them the
    /// generator finds no crossing; the shipped calibrated constants turn 2-5° a steer.
    Stiff,
}

/// What to generate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeneratorOptions {
    /// The bit's constants (the shipped calibrated set, or [`BitConstants::V1`]).
    pub constants: BitConstants,
    /// The guiding plate.
    pub plate: GuidingPlate,
    /// The seabed.
    pub seabed: SeabedKind,
    /// Feasible (with a witness) or infeasible (by the geometric bound).
    pub feasible: bool,
}

impl GeneratorOptions {
    /// The V1 reference constants, α = 30°, plate area 0.025 m².
    pub fn v1(seabed: SeabedKind, feasible: bool) -> Self {
        Self {
            constants: BitConstants::V1,
            plate: GuidingPlate {
                guiding_angle_rad: 30f64.to_radians(),
                area_m2: 0.025,
            },
            seabed,
            feasible,
        }
    }
}

/// A generated crossing.
#[derive(Debug, Clone, PartialEq)]
pub struct Crossing {
    /// The seed it was generated from.
    pub seed: u64,
    /// The job.
    pub wreck: WreckSpec,
    /// The witness schedule that threads it (feasible crossings), as drilled.
    pub witness: Option<Vec<BoreStage>>,
    /// For an infeasible crossing, its geometric bound, m (< the minimum bend radius).
    pub geometric_radius_m: Option<f64>,
}

/// Limits shared by every generated crossing: the V1-scale job of the shipped examples.
const MIN_BEND_RADIUS_M: f64 = 10.0;
const BEND_WINDOW_M: f64 = 3.0;
const PROPULSION_MIN_N: f64 = 1500.0;
const PROPULSION_MAX_N: f64 = 3500.0;
const EXIT_TOLERANCE_M: f64 = 0.5;

fn soil(name: &str) -> Soil {
    Soil::preset(name).expect("a preset soil")
}

/// A random steer within the limits whose deflection fits the bend budget (at most 8 tries at
/// lower propulsions), appended to `sched`.
fn witness_steer(
    bore: &ValidBoreSpec,
    sched: &mut Vec<BoreStage>,
    toolface_rad: f64,
    rng: &mut Xoshiro256PlusPlus,
) -> Result<(), StageError> {
    let f = rng
        .random_range(PROPULSION_MIN_N..=PROPULSION_MAX_N)
        .round();
    let limits = SteerLimits {
        min_bend_radius_m: MIN_BEND_RADIUS_M,
        bend_window_m: BEND_WINDOW_M,
        propulsion_min_n: PROPULSION_MIN_N,
    };
    steer_within_bend(bore, sched, toolface_rad, f, &limits)
}

/// The limits a generated witness's steers keep to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteerLimits {
    /// The wire's minimum bend radius, m.
    pub min_bend_radius_m: f64,
    /// The window over which the bend is measured, m.
    pub bend_window_m: f64,
    /// The least propulsion of a steer, N.
    pub propulsion_min_n: f64,
}

/// A steer of toolface `toolface_rad` at propulsion `propulsion_n` appended to `sched` (run
/// from `bore`'s entry), its propulsion lowered (at most 8 times, rounded to 1 N, never below
/// the least) until its deflection fits 98 % of the bend budget of one steer a window
/// (window / radius); at the least propulsion it is kept whatever it deflects. The witness
/// steers of the crossing and site generators.
pub fn steer_within_bend(
    bore: &ValidBoreSpec,
    sched: &mut Vec<BoreStage>,
    toolface_rad: f64,
    propulsion_n: f64,
    limits: &SteerLimits,
) -> Result<(), StageError> {
    let cap = limits.bend_window_m / limits.min_bend_radius_m * 0.98;
    let min = limits.propulsion_min_n;
    let mut f = propulsion_n;
    for _ in 0..8 {
        sched.push(BoreStage::Steer {
            toolface_rad,
            propulsion_n: f,
        });
        let run = bore.run(sched, Detail::StageEnds)?;
        let theta = run.stages.last().map_or(0.0, |r| r.deflection_rad);
        if theta <= cap || f <= min {
            return Ok(());
        }
        sched.pop();
        f = (f * 0.8 * cap / theta).max(min).round();
    }
    sched.push(BoreStage::Steer {
        toolface_rad,
        propulsion_n: min,
    });
    Ok(())
}

/// Generates the crossing of `seed` (see the module doc). It retries internally until the
/// draw makes a crossing, so every seed gives one.
pub fn generate(seed: u64, opts: &GeneratorOptions) -> Result<Crossing, StageError> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    for _attempt in 0..200 {
        if let Some(c) = attempt(seed, opts, &mut rng)? {
            return Ok(c);
        }
    }
    // unreachable in practice: 200 draws without a crossing means the options cannot make one
    Err(StageError::Param(crate::error::ParamError::new(
        "crossing.seed",
        seed as f64,
        "a seed whose draws make a crossing (200 tries failed)",
    )))
}

fn attempt(
    seed: u64,
    opts: &GeneratorOptions,
    rng: &mut Xoshiro256PlusPlus,
) -> Result<Option<Crossing>, StageError> {
    let layers = draw_seabed(opts.seabed, rng);
    let bore = draw_bore(opts, layers, rng)?;
    let Some(sched) = draw_witness(&bore, rng)? else {
        return Ok(None);
    };
    let dense = bore.run(&sched, Detail::Stations)?;
    let Some(out) = dense.surfaced else {
        return Ok(None);
    };
    let exit = out.position_m;
    let length = exit.x - bore.entry_m.x;
    if !(12.0..=80.0).contains(&length) {
        return Ok(None);
    }
    // the hull above the witness
    let beam = rng.random_range(8.0..25.0f64).min(length - 2.0);
    if beam < 8.0 {
        return Ok(None);
    }
    let centre =
        rng.random_range(bore.entry_m.x + 1.0 + 0.5 * beam..exit.x - 1.0 - 0.5 * beam + 1e-9);
    let bilge = rng.random_range(0.3..2.0f64).min(0.5 * beam);
    let list = rng.random_range(-5.0f64..5.0).to_radians();
    let clearance = rng.random_range(0.5..1.5);
    let shape = HullProfile::boxed_listed(centre, beam, 0.0, bilge, list);
    let step = SearchOptions::default().clearance_step_m;
    let Some(room) = clearance_min(&dense.stations, &shape, step) else {
        return Ok(None);
    };
    let slack = rng.random_range(0.0..0.3);
    let keel = room - clearance - slack;
    if keel < 0.3 {
        return Ok(None); // a hull that barely reaches the seabed: not a threading job
    }
    let hull = HullProfile::boxed_listed(centre, beam, keel, bilge, list);
    let drilled: Vec<BoreStage> = dense.stages.iter().map(|r| r.stage).collect();
    let mut wreck = WreckSpec {
        bore: bore.into_inner(),
        hull,
        exit_m: Vector3::new(exit.x, exit.y, 0.0),
        exit_tolerance_m: EXIT_TOLERANCE_M,
        exit_kind: ExitKind::Seabed,
        clearance_m: clearance,
        min_bend_radius_m: MIN_BEND_RADIUS_M,
        bend_window_m: BEND_WINDOW_M,
        max_stages: (drilled.len() + 6).max(25),
        propulsion_min_n: PROPULSION_MIN_N,
        propulsion_max_n: PROPULSION_MAX_N,
        search: SearchOptions::default(),
    };
    if opts.feasible {
        let report = BoreReport::assess(&wreck, drilled.clone(), dense);
        if !report.feasible {
            return Ok(None); // e.g. the witness surfaced under the hull: draw again
        }
        return Ok(Some(Crossing {
            seed,
            wreck,
            witness: Some(drilled),
            geometric_radius_m: None,
        }));
    }
    let section = Section {
        beam,
        keel,
        bilge,
        list,
    };
    let Some(r) = deepen(&mut wreck, section, rng)? else {
        return Ok(None);
    };
    Ok(Some(Crossing {
        seed,
        wreck,
        witness: None,
        geometric_radius_m: Some(r),
    }))
}

/// The seabed of a crossing: one soil, two layers with a boundary at 1.2-3.5 m, or the stiff
/// clay.
fn draw_seabed(kind: SeabedKind, rng: &mut Xoshiro256PlusPlus) -> Vec<Layer> {
    match kind {
        SeabedKind::Uniform => vec![Layer {
            top_depth_m: 0.0,
            soil: soil(["paper-a", "middle"][rng.random_range(0..2)]),
        }],
        SeabedKind::Layered => vec![
            Layer {
                top_depth_m: 0.0,
                soil: soil(["soft", "paper-a"][rng.random_range(0..2)]),
            },
            Layer {
                top_depth_m: rng.random_range(1.2..3.5),
                soil: soil(["paper-a", "middle", "hard"][rng.random_range(0..3)]),
            },
        ],
        SeabedKind::Stiff => vec![Layer {
            top_depth_m: 0.0,
            soil: soil("middle"),
        }],
    }
}

/// The bore of a crossing: an entry at the seabed (3 in 10) or 0.5-1.5 m below it, dipping
/// 8-25° along north.
fn draw_bore(
    opts: &GeneratorOptions,
    layers: Vec<Layer>,
    rng: &mut Xoshiro256PlusPlus,
) -> Result<ValidBoreSpec, StageError> {
    let entry_tvd = if rng.random_bool(0.3) {
        0.0
    } else {
        rng.random_range(0.5..1.5)
    };
    let dip0: f64 = rng.random_range(8.0f64..25.0).to_radians();
    let bore = BoreSpec {
        constants: opts.constants,
        plate: opts.plate,
        layers,
        entry_m: Vector3::new(0.0, 0.0, entry_tvd),
        entry_inc_rad: std::f64::consts::FRAC_PI_2 - dip0,
        entry_azi_rad: 0.0,
        solver: SolverOptions {
            output_interval_s: Some(0.01),
            ..SolverOptions::default()
        },
        drill_station_spacing_m: 0.5,
    };
    Ok(ValidBoreSpec::new(bore)?)
}

/// The witness schedule: drops, a tangent, builds until it rises 6-20°, and a drill to the
/// seabed; `None` when it comes out during the build or never rises.
fn draw_witness(
    bore: &ValidBoreSpec,
    rng: &mut Xoshiro256PlusPlus,
) -> Result<Option<Vec<BoreStage>>, StageError> {
    let mut sched = Vec::new();
    let lateral = if rng.random_bool(0.5) {
        0.0
    } else {
        rng.random_range(-0.25..0.25)
    };
    let spacing =
        |rng: &mut Xoshiro256PlusPlus| rng.random_range(BEND_WINDOW_M + 0.2..BEND_WINDOW_M + 3.0);
    let drops = rng.random_range(0..=2);
    for k in 0..drops {
        witness_steer(bore, &mut sched, std::f64::consts::PI - lateral, rng)?;
        let len = if k + 1 < drops {
            spacing(rng)
        } else {
            rng.random_range(BEND_WINDOW_M + 0.2..14.0)
        };
        sched.push(BoreStage::Drill { length_m: len });
    }
    if drops == 0 {
        sched.push(BoreStage::Drill {
            length_m: rng.random_range(3.0..14.0),
        });
    }
    let rise: f64 = rng.random_range(6.0f64..20.0).to_radians();
    let mut builds = 0;
    loop {
        witness_steer(bore, &mut sched, lateral, rng)?;
        builds += 1;
        let run = bore.run(&sched, Detail::StageEnds)?;
        if run.surfaced.is_some() {
            return Ok(None); // came out during the build: draw again
        }
        if -run.end.axis().z >= rise.sin() || builds >= 8 {
            break;
        }
        sched.push(BoreStage::Drill {
            length_m: spacing(rng),
        });
    }
    let run = bore.run(&sched, Detail::StageEnds)?;
    let t = run.end.axis();
    if t.z >= -1e-3 {
        return Ok(None);
    }
    sched.push(BoreStage::Drill {
        length_m: run.end.position_m.z.max(0.0) / -t.z,
    });
    Ok(Some(sched))
}

/// A listed box hull's section: its beam, keel, bilge radius and list angle.
#[derive(Debug, Clone, Copy)]
struct Section {
    beam: f64,
    keel: f64,
    bilge: f64,
    list: f64,
}

/// Makes a feasible crossing infeasible: a stage budget of 8-14 (the bound allows each steer
/// its translation, so a smaller budget leaves it less room), and the hull, moved to start
/// 0.5 m after the entry, deepened until the geometric bound is below the bend limit.
/// Returns the bound's radius, or `None` to draw again.
fn deepen(
    wreck: &mut WreckSpec,
    section: Section,
    rng: &mut Xoshiro256PlusPlus,
) -> Result<Option<f64>, StageError> {
    let Section {
        beam,
        keel,
        bilge,
        list,
    } = section;
    wreck.max_stages = rng.random_range(8..=14);
    let factor = rng.random_range(0.8..0.97);
    let start = wreck.bore.entry_m;
    let axis = crate::bore::entry_pose(&wreck.bore).axis();
    // A bound below the limit needs the hull close to the entry: further away, a bore could
    // turn vertical before it and dive as deep as it likes. Move it to start 0.5 m after it.
    let centre = start.x + 0.5 + 0.5 * beam;
    // the steers' translation comes from the capacity table; the bisection uses the table at
    // the feasible hull's depth, and the final crossing is checked with its own table
    let capacity = capacity_of(wreck)?;
    let radius_at = |w: &WreckSpec, extra: f64| {
        let mut v = w.clone();
        v.hull = HullProfile::boxed_listed(centre, beam, keel + extra, bilge, list);
        geometric_radius_bound(&v, &start, &axis, &capacity)
    };
    let goal = factor * MIN_BEND_RADIUS_M;
    let (mut lo, mut hi) = (0.0, 60.0);
    if radius_at(wreck, hi) > goal {
        return Ok(None);
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if radius_at(wreck, mid) > goal {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    wreck.hull = HullProfile::boxed_listed(centre, beam, keel + hi, bilge, list);
    let r = geometric_radius_bound(wreck, &start, &axis, &capacity_of(wreck)?);
    if r >= MIN_BEND_RADIUS_M {
        return Ok(None); // the deeper table moved the bound: draw again
    }
    Ok(Some(r))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 9, cause 6 (moved here from the planner's tests, which no longer import the
    /// generator): generated infeasible crossings (hull deepened until the geometric bound is
    /// below the limit) are ruled out by the geometry, and the reason says so.
    #[test]
    fn generated_infeasible_crossings_are_ruled_out_by_the_geometry() {
        for seed in [1000, 1001] {
            let c = generate(seed, &GeneratorOptions::v1(SeabedKind::Uniform, false)).unwrap();
            let p = crate::planner::plan(&c.wreck).unwrap();
            assert!(!p.report.feasible);
            assert_eq!(
                p.bounds.binding,
                crate::planner::bound::Binding::Geometry,
                "{}",
                p.report.reason
            );
            assert!(p.bounds.geometric_radius_m < c.wreck.min_bend_radius_m);
            assert!(
                p.report.reason.contains("the geometry binds"),
                "{}",
                p.report.reason
            );
            assert!(p.report.reason.contains("(bound)"), "{}", p.report.reason);
            assert!(
                !p.report.reason.contains(" m (estimate)"),
                "{}",
                p.report.reason
            );
        }
    }

    /// Same seed, same crossing; feasible ones are threaded by their witness, infeasible ones
    /// are ruled out by the bound.
    #[test]
    fn seeded_and_sound() {
        for seed in 0..4 {
            // (the stiff seabed with the V1 constants, which barely steer there, makes no
            // crossing; it is tested with the shipped constants in tests/it/field.rs)
            for seabed in [SeabedKind::Uniform, SeabedKind::Layered] {
                let o = GeneratorOptions::v1(seabed, true);
                let a = generate(seed, &o).unwrap();
                assert_eq!(a, generate(seed, &o).unwrap());
                let w = a.witness.as_ref().unwrap();
                let run = crate::bore::run_bore(&a.wreck.bore, w, Detail::Stations).unwrap();
                let r = BoreReport::assess(&a.wreck, w.clone(), run);
                assert!(r.feasible, "seed {seed}: {}", r.reason);
                let bad = generate(seed, &GeneratorOptions::v1(seabed, false)).unwrap();
                assert!(bad.geometric_radius_m.unwrap() < MIN_BEND_RADIUS_M);
            }
        }
    }

    /// (Moved here from the planner's tests, which do not import the generator.) The geometric
    /// bound is a bound, also close to the entry: each generated feasible
    /// crossing's hull is replaced by a short one just after the entry, its bottom put right above
    /// the witness's path with the required clearance, and the stage budget cut to the witness's
    /// own stages. The witness still threads it, so it bends at least as tightly as the bound says
    /// every schedule must. Regression (issue 9): the same bound without the steers' translation
    /// (an empty capacity table: T = 0) is beaten by some witnesses, as the old estimate was.
    #[test]
    fn the_geometric_bound_holds_for_witnesses() {
        use crate::bore::Detail;
        use crate::planner::{bound, clearance_min, search, BoreReport, HullProfile};
        let (mut bare_beaten, mut total) = (0, 0);
        for seed in 0..12 {
            for seabed in [SeabedKind::Uniform, SeabedKind::Layered] {
                let c = generate(seed, &GeneratorOptions::v1(seabed, true)).unwrap();
                let witness = c.witness.as_ref().unwrap();
                let mut w = c.wreck.clone();
                let dense = crate::bore::run_bore(&w.bore, witness, Detail::Stations).unwrap();
                let kappa = crate::bore::stage_bend_curvature(&dense.stages, w.bend_window_m);
                for (offset, beam) in [(0.3, 2.0), (1.0, 4.0), (3.0, 6.0)] {
                    let centre = w.bore.entry_m.x + offset + 0.5 * beam;
                    let shape = HullProfile::boxed(centre, beam, 0.0, 0.2);
                    let room = clearance_min(&dense.stations, &shape, 0.01).unwrap();
                    w.hull = HullProfile::boxed(centre, beam, room - w.clearance_m, 0.2);
                    w.max_stages = witness.len();
                    let judged = BoreReport::assess(&w, witness.clone(), dense.clone());
                    if !judged.feasible {
                        continue; // e.g. the hull pokes above the seabed
                    }
                    let cap = search::capacity_of(&w).unwrap();
                    let pose = crate::bore::entry_pose(&w.bore);
                    let r = bound::geometric_radius_bound(&w, &pose.position_m, &pose.axis(), &cap);
                    let bare =
                        bound::geometric_radius_bound(&w, &pose.position_m, &pose.axis(), &[]);
                    total += 1;
                    if 1.0 / kappa > bare * (1.0 + 1e-9) {
                        bare_beaten += 1;
                    }
                    assert!(
                        1.0 / kappa <= r * (1.0 + 1e-9),
                        "seed {seed} {seabed:?} {offset}: witness {} m > bound {r} m",
                        1.0 / kappa
                    );
                }
            }
        }
        assert!(total >= 30, "{total}");
        assert!(
            bare_beaten >= 1,
            "no witness beats the bound without translation"
        );
    }
}

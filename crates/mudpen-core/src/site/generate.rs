//! Seeded site geometry: closed hull meshes (a barge, a ship-like hull), posed on a sloping,
//! scoured mudline. For the site's tests and the clearance benchmark
//! (`benches/site_clearance.rs`).
//!
//! **Hulls** ([`hull_mesh`], in the hull frame of [`crate::site::pose`]: x to the bow, y to
//! starboard, z down, the origin on the keel midships). Every section across the hull is a
//! rectangle with rounded bilges: keel at z = 0, deck at z = −depth, sides at y = ±beam/2, the
//! bottom corners rounded with the bilge radius. A **barge** has the same section along its
//! length. A **ship** narrows toward a fine bow (half-beam × √(1 − u²), u = 2x/L from −1 at
//! the stern to 1 at the bow) and a fuller stern (× √(1 − u⁴)), to 6 % of the beam at the
//! ends, and its keel rises over the last fifth toward each end, to half the depth. Sections
//! are joined by quads split in two, and each end is capped by a fan from the section's
//! centre, so the mesh is closed (watertight) by construction. `sections` × `section_points`
//! set its resolution: 2 · points · (sections − 1) + 2 · points triangles (500 × 100 gives
//! 100 000).
//!
//! **Sites** ([`generate_site`]): a hull 30-120 m long, 8-25 m in beam, heeled 0-15° and
//! trimmed 0-5° either way, at a random heading, its keel origin buried 0.5-4 m below the
//! mudline; the mudline a plane 10-60 m below the datum sloping up to 1:20 in a random
//! direction, with an elliptic scour pit 0.5-3 m deep around the wreck (aligned with it,
//! reaching 5-15 m beyond its ends and sides, the depression (1 − r²)² in the pit's elliptic
//! radius r). The same seed and options give the same site.
//!
//! Hand-written: the shapes are the salvage cases this crate judges.

use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::Arc;

use nalgebra::{Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::site::error::SiteError;
use crate::site::grid::{Grid, GridSpec, Mudline};
use crate::site::mesh::Mesh;
use crate::site::pose::WreckPose;

/// The shape of a generated hull.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HullKind {
    /// A box with rounded bilges, the same section along its length.
    Barge,
    /// A ship-like hull with a fine bow and a fuller stern.
    Ship,
}

/// The dimensions and resolution of a generated hull.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HullParams {
    /// The shape.
    pub kind: HullKind,
    /// Length, m.
    pub length_m: f64,
    /// Beam, m.
    pub beam_m: f64,
    /// Depth from keel to deck, m.
    pub depth_m: f64,
    /// Bilge radius, m: in (0, min(beam/2, depth)).
    pub bilge_m: f64,
    /// Number of sections along the length, at least 2.
    pub sections: usize,
    /// Number of points around each section, at least 8.
    pub section_points: usize,
}

/// One section's points (y, z), counter-clockwise from the starboard deck edge seen from the
/// bow: down the side, round the bilge, across the bottom, up the port side, across the deck.
fn section(half_beam: f64, depth: f64, bilge: f64, n: usize) -> Vec<Vector2<f64>> {
    let (b, d, r) = (half_beam, depth, bilge);
    let lengths = [
        d - r,
        FRAC_PI_2 * r,
        2.0 * (b - r),
        FRAC_PI_2 * r,
        d - r,
        2.0 * b,
    ];
    let total: f64 = lengths.iter().sum();
    let point = |seg: usize, t: f64| -> Vector2<f64> {
        match seg {
            0 => Vector2::new(b, -d + t * (d - r)),
            1 => {
                let a = t * FRAC_PI_2;
                Vector2::new(b - r + r * a.cos(), -r + r * a.sin())
            }
            2 => Vector2::new(b - r - t * 2.0 * (b - r), 0.0),
            3 => {
                let a = FRAC_PI_2 + t * FRAC_PI_2;
                Vector2::new(-(b - r) + r * a.cos(), -r + r * a.sin())
            }
            4 => Vector2::new(-b, -r - t * (d - r)),
            _ => Vector2::new(-b + t * 2.0 * b, -d),
        }
    };
    // each part gets its share of the n points (the shares telescope to n), at least its
    // first point (a corner)
    let mut pts = Vec::with_capacity(n + 6);
    let mut done = 0.0;
    for (seg, len) in lengths.iter().enumerate() {
        let share = |x: f64| (n as f64 * x / total).round() as usize;
        let k = (share(done + len) - share(done)).max(1);
        done += len;
        pts.extend((0..k).map(|i| point(seg, i as f64 / k as f64)));
    }
    pts
}

/// The width and depth factors of a ship's section at u = 2x/L in [−1, 1] (1 at the bow).
fn ship_scale(u: f64) -> (f64, f64) {
    let w = if u > 0.0 {
        (1.0 - u * u).max(0.0).sqrt()
    } else {
        (1.0 - u.powi(4)).max(0.0).sqrt()
    };
    let rise = ((u.abs() - 0.8) / 0.2).clamp(0.0, 1.0);
    (w.max(0.06), 1.0 - 0.5 * rise)
}

/// Checks a hull's parameters ([`SiteError::Param`]).
fn check_hull(p: &HullParams) -> Result<(), SiteError> {
    let err = |name, value, expected| {
        Err(SiteError::Param {
            name,
            value,
            expected,
        })
    };
    for (name, v) in [
        ("hull.length_m", p.length_m),
        ("hull.beam_m", p.beam_m),
        ("hull.depth_m", p.depth_m),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return err(name, v, "a finite length > 0 m");
        }
    }
    if !(p.bilge_m > 0.0 && p.bilge_m < (0.5 * p.beam_m).min(p.depth_m)) {
        return err(
            "hull.bilge_m",
            p.bilge_m,
            "a radius in (0, min(beam/2, depth)) m",
        );
    }
    if p.sections < 2 {
        return err("hull.sections", p.sections as f64, "at least 2 sections");
    }
    if p.section_points < 8 {
        return err(
            "hull.section_points",
            p.section_points as f64,
            "at least 8 points",
        );
    }
    Ok(())
}

/// The closed mesh of a hull in the hull frame (see the module doc).
pub fn hull_mesh(p: &HullParams) -> Result<Mesh, SiteError> {
    check_hull(p)?;
    let base = section(0.5 * p.beam_m, p.depth_m, p.bilge_m, p.section_points);
    let n = base.len();
    let mut vertices = Vec::with_capacity(p.sections * n + 2);
    for i in 0..p.sections {
        let u = -1.0 + 2.0 * i as f64 / (p.sections - 1) as f64;
        let (w, d) = match p.kind {
            HullKind::Barge => (1.0, 1.0),
            HullKind::Ship => ship_scale(u),
        };
        let x = 0.5 * u * p.length_m;
        vertices.extend(
            base.iter()
                .map(|q| Vector3::new(x, q.x * w, -p.depth_m + (q.y + p.depth_m) * d)),
        );
    }
    let mut triangles = Vec::with_capacity(2 * n * p.sections);
    let id = |i: usize, j: usize| (i * n + j % n) as u32;
    for i in 0..p.sections - 1 {
        for j in 0..n {
            triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    for (end, i) in [(0usize, 0usize), (1, p.sections - 1)] {
        let ring = &vertices[i * n..(i + 1) * n];
        let centre = ring.iter().sum::<Vector3<f64>>() / n as f64;
        let c = vertices.len() as u32;
        vertices.push(centre);
        for j in 0..n {
            let (a, b) = (id(i, j), id(i, j + 1));
            triangles.push(if end == 0 { [c, b, a] } else { [c, a, b] });
        }
    }
    Mesh::new(vertices, triangles)
}

/// What to generate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SiteOptions {
    /// The hull's shape; `None` draws one.
    pub kind: Option<HullKind>,
    /// Sections along the hull (its resolution). Default 60.
    pub sections: usize,
    /// Points around each section. Default 40.
    pub section_points: usize,
    /// The bathymetry grid's cell size, m. Default 1 m, about a multibeam survey's.
    pub cell_m: f64,
}

impl Default for SiteOptions {
    fn default() -> Self {
        Self {
            kind: None,
            sections: 60,
            section_points: 40,
            cell_m: 1.0,
        }
    }
}

/// The scour pit around a wreck: an elliptic depression aligned with its heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScourPit {
    /// Centre (north, east), m.
    pub centre_m: Vector2<f64>,
    /// Direction of the long axis, rad from north clockwise.
    pub heading_rad: f64,
    /// Semi-axes (along, across), m.
    pub semi_axes_m: (f64, f64),
    /// Depth at the centre, m.
    pub depth_m: f64,
}

impl ScourPit {
    /// How much deeper the mudline is at (north, east), m: depth · (1 − r²)² inside the
    /// ellipse (r its elliptic radius), 0 outside.
    pub fn depression_m(&self, north_m: f64, east_m: f64) -> f64 {
        let (s, c) = self.heading_rad.sin_cos();
        let (dn, de) = (north_m - self.centre_m.x, east_m - self.centre_m.y);
        let (along, across) = (dn * c + de * s, -dn * s + de * c);
        let r2 = (along / self.semi_axes_m.0).powi(2) + (across / self.semi_axes_m.1).powi(2);
        if r2 < 1.0 {
            self.depth_m * (1.0 - r2).powi(2)
        } else {
            0.0
        }
    }
}

/// A generated site.
#[derive(Debug, Clone)]
pub struct GeneratedSite {
    /// The hull's dimensions.
    pub hull: HullParams,
    /// The hull mesh in the hull frame.
    pub hull_mesh: Mesh,
    /// The wreck's pose.
    pub pose: WreckPose,
    /// The hull mesh in the site frame.
    pub mesh: Mesh,
    /// The mudline's grid.
    pub grid: Arc<Grid>,
    /// The plane under the pit: depth at the wreck's centre, m.
    pub base_depth_m: f64,
    /// The plane's gradient [∂z/∂north, ∂z/∂east], m/m (at most 1/20 in magnitude).
    pub slope: [f64; 2],
    /// The scour pit.
    pub pit: ScourPit,
    /// The keel origin's depth below the mudline, m.
    pub burial_m: f64,
}

impl GeneratedSite {
    /// The mudline (the grid, shared).
    pub fn mudline(&self) -> Mudline {
        Mudline::Grid(Arc::clone(&self.grid))
    }

    /// The generating mudline at (north, east): the plane plus the pit, m (the grid samples it
    /// at its nodes).
    pub fn true_depth_m(&self, north_m: f64, east_m: f64) -> f64 {
        mudline_depth(self.base_depth_m, self.slope, &self.pit, north_m, east_m)
    }
}

/// The generating mudline: the plane through `base_depth_m` at the pit's centre with
/// gradient `slope`, plus the pit's depression, m.
fn mudline_depth(
    base_depth_m: f64,
    slope: [f64; 2],
    pit: &ScourPit,
    north_m: f64,
    east_m: f64,
) -> f64 {
    let c = pit.centre_m;
    base_depth_m
        + slope[0] * (north_m - c.x)
        + slope[1] * (east_m - c.y)
        + pit.depression_m(north_m, east_m)
}

/// A hull drawn from the module doc's ranges.
fn draw_hull(rng: &mut Xoshiro256PlusPlus, options: &SiteOptions) -> HullParams {
    let kind = options.kind.unwrap_or(if rng.random_bool(0.5) {
        HullKind::Barge
    } else {
        HullKind::Ship
    });
    let length_m = rng.random_range(30.0..=120.0);
    let beam_m = rng.random_range(8.0..=25.0f64).min(0.45 * length_m);
    let depth_m = rng.random_range(0.35..=0.6) * beam_m;
    let bilge_m = rng.random_range(0.5..=0.4 * (0.5 * beam_m).min(depth_m));
    HullParams {
        kind,
        length_m,
        beam_m,
        depth_m,
        bilge_m,
        sections: options.sections,
        section_points: options.section_points,
    }
}

/// The grid sampling `depth` over the square of half-side `half_m` about `centre`.
fn sample_grid(
    centre: Vector2<f64>,
    half_m: f64,
    cell_m: f64,
    depth: impl Fn(f64, f64) -> f64,
) -> Result<Grid, SiteError> {
    let n = (2.0 * half_m / cell_m).ceil() as usize + 1;
    let (n0, e0) = (centre.x - half_m, centre.y - half_m);
    let values = (0..n)
        .flat_map(|r| (0..n).map(move |c| (r, c)))
        .map(|(r, c)| depth(n0 + r as f64 * cell_m, e0 + c as f64 * cell_m))
        .collect();
    Grid::new(GridSpec {
        origin_east_m: e0,
        origin_north_m: n0,
        cell_east_m: cell_m,
        cell_north_m: cell_m,
        rows: n,
        cols: n,
        values,
    })
}

/// A seeded site (see the module doc); errors only for invalid `options` (a resolution below
/// the minimum, a cell size that is not finite and > 0).
pub fn generate_site(seed: u64, options: &SiteOptions) -> Result<GeneratedSite, SiteError> {
    if !(options.cell_m.is_finite() && options.cell_m > 0.0) {
        return Err(SiteError::Param {
            name: "site.cell_m",
            value: options.cell_m,
            expected: "a finite cell size > 0 m",
        });
    }
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let hull = draw_hull(&mut rng, options);
    let hull_mesh = hull_mesh(&hull)?;
    let sign = |rng: &mut Xoshiro256PlusPlus| if rng.random_bool(0.5) { 1.0 } else { -1.0 };
    let heading_rad = rng.random_range(0.0..2.0 * PI);
    let heel_rad = sign(&mut rng) * rng.random_range(0.0..=15f64.to_radians());
    let trim_rad = sign(&mut rng) * rng.random_range(0.0..=5f64.to_radians());
    let burial_m = rng.random_range(0.5..=4.0);
    let centre = Vector2::new(
        rng.random_range(-100.0..100.0),
        rng.random_range(-100.0..100.0),
    );
    let base_depth_m = rng.random_range(10.0..=60.0);
    let (slope_mag, slope_dir) = (
        rng.random_range(0.0..=0.05),
        rng.random_range(0.0..2.0 * PI),
    );
    let slope = [slope_mag * slope_dir.cos(), slope_mag * slope_dir.sin()];
    let pit = ScourPit {
        centre_m: centre,
        heading_rad,
        semi_axes_m: (
            0.5 * hull.length_m + rng.random_range(5.0..=15.0),
            0.5 * hull.beam_m + rng.random_range(5.0..=15.0),
        ),
        depth_m: rng.random_range(0.5..=3.0),
    };
    let half_m = 0.75 * hull.length_m + 30.0;
    let grid = sample_grid(centre, half_m, options.cell_m, |n, e| {
        mudline_depth(base_depth_m, slope, &pit, n, e)
    })?;
    let pose = WreckPose {
        position_m: Vector3::new(
            centre.x,
            centre.y,
            grid.depth_at(centre.x, centre.y)? + burial_m,
        ),
        heading_rad,
        heel_rad,
        trim_rad,
    };
    let site = GeneratedSite {
        hull,
        mesh: pose.place(&hull_mesh),
        hull_mesh,
        pose,
        grid: Arc::new(grid),
        base_depth_m,
        slope,
        pit,
        burial_m,
    };
    Ok(site)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_hulls_are_closed_valid_and_the_size_asked() {
        for kind in [HullKind::Barge, HullKind::Ship] {
            let p = HullParams {
                kind,
                length_m: 60.0,
                beam_m: 14.0,
                depth_m: 6.0,
                bilge_m: 1.5,
                sections: 30,
                section_points: 24,
            };
            let m = hull_mesh(&p).unwrap();
            assert!(m.is_closed(), "{kind:?}");
            m.check_hull_extent().unwrap();
            let (lo, hi) = m.bounding_box();
            assert!((hi.x - lo.x - 60.0).abs() < 1e-9 && (lo.x + 30.0).abs() < 1e-9);
            assert!((hi.z).abs() < 1e-12, "keel at z = 0: {}", hi.z);
            assert!((lo.z + 6.0).abs() < 1e-12, "deck at z = -depth: {}", lo.z);
            // a ship's widest section is the one nearest midships
            let tol = if kind == HullKind::Barge { 1e-9 } else { 0.01 };
            assert!((hi.y - 7.0).abs() < tol, "{kind:?} beam {}", hi.y);
            let n = m.vertices().len() - 2;
            assert_eq!(m.triangles().len(), 2 * n / 30 * 29 + 2 * n / 30);
        }
        let big = HullParams {
            kind: HullKind::Ship,
            length_m: 100.0,
            beam_m: 20.0,
            depth_m: 9.0,
            bilge_m: 2.0,
            sections: 500,
            section_points: 100,
        };
        assert_eq!(hull_mesh(&big).unwrap().triangles().len(), 100_000);
    }

    #[test]
    fn a_ship_is_finer_at_the_bow_than_at_the_stern() {
        let (bow, _) = ship_scale(0.9);
        let (stern, _) = ship_scale(-0.9);
        assert!(bow < stern, "{bow} vs {stern}");
        assert_eq!(ship_scale(0.0), (1.0, 1.0));
        let (w, d) = ship_scale(1.0);
        assert!(w == 0.06 && (d - 0.5).abs() < 1e-15, "{w} {d}");
    }

    #[test]
    fn bad_hull_parameters_are_named() {
        let mut p = HullParams {
            kind: HullKind::Barge,
            length_m: 40.0,
            beam_m: 10.0,
            depth_m: 5.0,
            bilge_m: 6.0,
            sections: 4,
            section_points: 16,
        };
        let e = hull_mesh(&p).unwrap_err().to_string();
        assert!(e.contains("hull.bilge_m = 6"), "{e}");
        p.bilge_m = 1.0;
        p.section_points = 3;
        assert!(hull_mesh(&p)
            .unwrap_err()
            .to_string()
            .contains("hull.section_points"));
    }

    #[test]
    fn sites_are_seeded_and_within_their_ranges() {
        let opt = SiteOptions::default();
        for seed in 0..12 {
            let s = generate_site(seed, &opt).unwrap();
            assert_eq!(s.mesh, generate_site(seed, &opt).unwrap().mesh, "seeded");
            let h = &s.hull;
            assert!((30.0..=120.0).contains(&h.length_m) && (8.0..=25.0).contains(&h.beam_m));
            assert!(s.pose.heel_rad.abs() <= 15f64.to_radians());
            assert!(s.pose.trim_rad.abs() <= 5f64.to_radians());
            assert!((s.slope[0].hypot(s.slope[1])) <= 0.05);
            s.pose.validate().unwrap();
            assert!(s.mesh.is_closed());
            // the keel origin lies `burial_m` below the gridded mudline
            let p = s.pose.position_m;
            let m = s.grid.depth_at(p.x, p.y).unwrap();
            assert!((p.z - m - s.burial_m).abs() < 1e-9);
            // the grid covers the hull's footprint with a margin, and samples the generator
            let (lo, hi) = s.mesh.bounding_box();
            s.grid
                .check_covers(lo.x - 10.0, hi.x + 10.0, lo.y - 10.0, hi.y + 10.0)
                .unwrap();
            let (n, e) = s.grid.node_position(7, 11);
            assert!((s.grid.node(7, 11) - s.true_depth_m(n, e)).abs() < 1e-12);
            // the pit is deepest at the wreck
            let c = s.pit.centre_m;
            let d_pit = s.true_depth_m(c.x, c.y) - s.base_depth_m;
            assert!((d_pit - s.pit.depth_m).abs() < 1e-12);
        }
        assert_ne!(
            generate_site(1, &opt).unwrap().mesh,
            generate_site(2, &opt).unwrap().mesh
        );
    }
}

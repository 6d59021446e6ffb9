//! The geometry the glb is made of: the site frame turned into the Y-up frame of glTF and
//! WebGL, per-corner normals, the bore's tube and the markers' sphere. The viewer builds the
//! same shapes in JavaScript from the same constants ([`ViewConstants`]), which the page
//! receives from here.

use nalgebra::Vector3;

use super::scene::SitePoint;

/// The constants that size and shape what the viewer and the glb draw, declared once here
/// and written into the page.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ViewConstants {
    /// The tube's radius as a fraction of the scene's diagonal: 1/200 reads as a thick line at
    /// any zoom without hiding the clearance to the hull.
    pub tube_radius_fraction: f64,
    /// The tube's sides: 8 looks round under Lambert shading.
    pub tube_sides: usize,
    /// A marker sphere's radius as a fraction of the scene's diagonal (1/100: bigger than
    /// the tube so the marker stands out on it).
    pub sphere_radius_fraction: f64,
    /// The sphere's bands from pole to pole.
    pub sphere_rings: usize,
    /// The sphere's segments around.
    pub sphere_segments: usize,
    /// Faces meeting at a vertex at more than this angle (deg) keep their own normals
    /// there: the hull's edges stay sharp, the mudline's grid smooth.
    pub crease_angle_deg: f64,
}

/// The constants in force.
pub(crate) const VIEW: ViewConstants = ViewConstants {
    tube_radius_fraction: 1.0 / 200.0,
    tube_sides: 8,
    sphere_radius_fraction: 1.0 / 100.0,
    sphere_rings: 8,
    sphere_segments: 12,
    crease_angle_deg: 40.0,
};

/// The site frame (north, east, down) → the Y-up right-handed frame of glTF and WebGL:
/// x = east, y = up = −down, z = south = −north. A proper rotation (determinant +1), so a
/// triangle keeps its winding. The viewer's `siteToGl` is the same map.
pub(crate) fn site_to_gl(p: SitePoint, origin: SitePoint) -> Vector3<f64> {
    Vector3::new(p[1] - origin[1], -(p[2] - origin[2]), -(p[0] - origin[0]))
}

/// A triangle mesh ready to write: positions and unit normals per vertex, optional colours,
/// and triangles.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Buffers {
    /// Positions, GL frame, relative to the scene's centre (m).
    pub positions: Vec<[f32; 3]>,
    /// Unit normals.
    pub normals: Vec<[f32; 3]>,
    /// Linear-light RGBA per vertex, or empty.
    pub colours: Vec<[f32; 4]>,
    /// Triangles, indices into the vertices.
    pub indices: Vec<u32>,
}

impl Buffers {
    fn push(&mut self, p: Vector3<f64>, n: Vector3<f64>) {
        self.positions.push([p.x as f32, p.y as f32, p.z as f32]);
        self.normals.push([n.x as f32, n.y as f32, n.z as f32]);
    }
}

/// `vertices` and `triangles` with a normal per triangle corner: the area-weighted mean of
/// the normals of the faces at that vertex that are within the crease angle of this face.
/// Every corner gets its own vertex (three per triangle).
pub(crate) fn shaded(vertices: &[Vector3<f64>], triangles: &[[u32; 3]]) -> Buffers {
    // Area-weighted face normals (the cross product's length is twice the area).
    let faces: Vec<Vector3<f64>> = triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| vertices[i as usize]);
            (b - a).cross(&(c - a))
        })
        .collect();
    let units: Vec<Option<Vector3<f64>>> = faces.iter().map(|f| f.try_normalize(0.0)).collect();
    let mut at_vertex = vec![Vec::new(); vertices.len()];
    for (f, t) in triangles.iter().enumerate() {
        for &v in t {
            at_vertex[v as usize].push(f);
        }
    }
    let cos_crease = VIEW.crease_angle_deg.to_radians().cos();
    let mut out = Buffers::default();
    for (f, t) in triangles.iter().enumerate() {
        let own = units[f].unwrap_or_else(Vector3::y);
        for &v in t {
            let sum: Vector3<f64> = at_vertex[v as usize]
                .iter()
                .filter(|&&g| units[g].is_some_and(|n| n.dot(&own) >= cos_crease))
                .map(|&g| faces[g])
                .sum();
            out.push(vertices[v as usize], sum.try_normalize(0.0).unwrap_or(own));
        }
        let base = out.indices.len() as u32;
        out.indices.extend([base, base + 1, base + 2]);
    }
    out
}

/// The unit tangents of a polyline: along the chord through each point's neighbours,
/// the previous tangent where points coincide.
fn tangents(points: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    let n = points.len();
    let mut last = Vector3::x();
    (0..n)
        .map(|i| {
            let d = points[(i + 1).min(n - 1)] - points[i.saturating_sub(1)];
            last = d.try_normalize(1e-12).unwrap_or(last);
            last
        })
        .collect()
}

/// A tube of `radius` (m) round `points` (GL frame), open at its ends, with `colours[i]` on
/// the ring at `points[i]`. Its frame is carried along by parallel transport, so it does not
/// twist. `(points.len() − 1) × sides × 2` triangles.
pub(crate) fn tube(points: &[Vector3<f64>], colours: &[[f32; 4]], radius: f64) -> Buffers {
    let sides = VIEW.tube_sides;
    let ts = tangents(points);
    let mut normal = ts[0].cross(&Vector3::y());
    if normal.norm() < 1e-6 {
        normal = ts[0].cross(&Vector3::x());
    }
    let mut out = Buffers::default();
    for (i, (&p, &t)) in points.iter().zip(&ts).enumerate() {
        normal = (normal - t * normal.dot(&t))
            .try_normalize(1e-12)
            .unwrap_or_else(|| t.cross(&Vector3::z()).normalize());
        let binormal = t.cross(&normal);
        for j in 0..sides {
            let a = std::f64::consts::TAU * j as f64 / sides as f64;
            let n = normal * a.cos() + binormal * a.sin();
            out.push(p + n * radius, n);
            out.colours.push(colours[i]);
        }
    }
    for i in 0..points.len() as u32 - 1 {
        let s = sides as u32;
        for j in 0..s {
            let k = (j + 1) % s;
            let (a, b, c, d) = (i * s + j, (i + 1) * s + j, (i + 1) * s + k, i * s + k);
            out.indices.extend([a, b, c, a, c, d]);
        }
    }
    out
}

/// A sphere of `radius` (m) at the origin: `rings × segments × 2` triangles (those at the
/// poles degenerate), as the viewer's `sphere` draws it.
pub(crate) fn sphere(radius: f64) -> Buffers {
    let (rings, segs) = (VIEW.sphere_rings as u32, VIEW.sphere_segments as u32);
    let mut out = Buffers::default();
    for r in 0..=rings {
        let polar = std::f64::consts::PI * f64::from(r) / f64::from(rings);
        for s in 0..=segs {
            let az = std::f64::consts::TAU * f64::from(s) / f64::from(segs);
            let n = Vector3::new(polar.sin() * az.cos(), polar.cos(), -polar.sin() * az.sin());
            out.push(n * radius, n);
        }
    }
    for r in 0..rings {
        for s in 0..segs {
            let (a, b) = (r * (segs + 1) + s, (r + 1) * (segs + 1) + s);
            out.indices.extend([a, b, b + 1, a, b + 1, a + 1]);
        }
    }
    out
}

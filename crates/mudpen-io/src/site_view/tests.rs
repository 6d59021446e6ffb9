//! Tests of the site view: the scene's validation, the geometry, the glb (by hand and with
//! the `gltf` crate), the page's self-containment and escaping, and the page in headless
//! Chromium (skipped, saying why, where `chromium` is not installed).

use nalgebra::{Matrix3, Vector3};

use super::geometry::{self, VIEW};
use super::*;

// ---- the demo scene ----

/// Where the demo site sits: UTM-sized coordinates, so every test also checks recentring.
const FAR: [f64; 3] = [6_200_000.0, 450_000.0, 0.0];

/// The demo hull: a box 20 m long (north), 6 m wide (east), its deck at 17.5 m and its keel
/// at 21.5 m below datum; 8 vertices, 12 outward-wound triangles.
fn hull(at: [f64; 3]) -> SceneMesh {
    let mut v = Vec::new();
    for n in [-10.0, 10.0] {
        for e in [-3.0, 3.0] {
            for d in [17.5, 21.5] {
                v.push([at[0] + n, at[1] + e, at[2] + d]);
            }
        }
    }
    // Vertex index = 4 n + 2 e + d (each 0 or 1).
    let quads = [
        [0, 2, 6, 4], // deck (d = 0), seen from above
        [1, 5, 7, 3], // keel
        [0, 4, 5, 1], // west side (e = 0)
        [2, 3, 7, 6], // east side
        [0, 1, 3, 2], // south end (n = 0)
        [4, 6, 7, 5], // north end
    ];
    let triangles = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    SceneMesh::new("hull", v, triangles, Rgba::rgb(120, 128, 140)).unwrap()
}

/// The demo mudline's depth (m): 20 m, sloping down to the north and east.
fn mud_depth(n: f64, e: f64) -> f64 {
    20.0 + 0.04 * n + 0.02 * e
}

/// The demo mudline: an 11 × 9 grid over 50 m × 40 m, 160 triangles, translucent sand.
fn mudline(at: [f64; 3]) -> SceneMesh {
    let (cols, rows) = (11u32, 9u32);
    let mut v = Vec::new();
    for i in 0..cols {
        for j in 0..rows {
            let (n, e) = (-25.0 + 5.0 * f64::from(i), -20.0 + 5.0 * f64::from(j));
            v.push([at[0] + n, at[1] + e, at[2] + mud_depth(n, e)]);
        }
    }
    let mut triangles = Vec::new();
    for i in 0..cols - 1 {
        for j in 0..rows - 1 {
            let a = i * rows + j;
            triangles.push([a, a + rows, a + rows + 1]);
            triangles.push([a, a + rows + 1, a + 1]);
        }
    }
    let sand = Rgba::rgb(194, 160, 110).with_opacity(0.35);
    SceneMesh::new("mudline", v, triangles, sand).unwrap()
}

/// The demo bore's points (site frame, relative to the site) and clearances: athwartships
/// from the west to the east mudline, 1 m under the keel at its deepest.
fn bore_points() -> (Vec<[f64; 3]>, Vec<f64>) {
    let mut points = Vec::new();
    let mut clearance = Vec::new();
    for k in 0..=40 {
        let e = -18.0 + 36.0 * f64::from(k) / 40.0;
        let s = e / 18.0;
        let d = mud_depth(0.0, e) + (22.5 - mud_depth(0.0, e)) * (1.0 - s * s);
        // Distance to the box hull's cross-section (|e| ≤ 3, 17.5 ≤ d ≤ 21.5).
        let de = (e.abs() - 3.0).max(0.0);
        let dd = (d - 21.5).max(17.5 - d).max(0.0);
        points.push([0.0, e, d]);
        clearance.push((de * de + dd * dd).sqrt());
    }
    (points, clearance)
}

/// The demo scene at `at`: hull, mudline, the bore (required clearance 2 m) and its entry,
/// exit and closest point.
fn demo_scene(at: [f64; 3]) -> Scene {
    let (points, clearance) = bore_points();
    let shift = |p: [f64; 3]| [p[0] + at[0], p[1] + at[1], p[2] + at[2]];
    let points: Vec<_> = points.into_iter().map(shift).collect();
    let closest = (0..clearance.len())
        .min_by(|&a, &b| clearance[a].total_cmp(&clearance[b]))
        .unwrap();
    let mut scene = Scene::new("Demo site: box hull, sloping mudline, one bore");
    scene.meshes = vec![hull(at), mudline(at)];
    scene.markers = vec![
        Marker::new("entry", "entry", points[0], Rgba::rgb(110, 50, 190)).unwrap(),
        Marker::new("exit", "exit", points[40], Rgba::rgb(240, 130, 0)).unwrap(),
        Marker::new(
            "closest",
            format!("least clearance {:.2} m", clearance[closest]),
            points[closest],
            Rgba::rgb(230, 0, 150),
        )
        .unwrap(),
    ];
    let line = SceneLine::new(
        "bore",
        points,
        clearance,
        ColourMap::clearance(2.0).unwrap(),
    )
    .unwrap();
    scene.lines = vec![line];
    scene
}

/// The triangles the viewer must draw for `scene`, from the view constants.
fn expected_triangles(scene: &Scene) -> usize {
    let meshes: usize = scene.meshes.iter().map(|m| m.triangles().len()).sum();
    let lines: usize = scene
        .lines
        .iter()
        .map(|l| (l.points().len() - 1) * VIEW.tube_sides * 2)
        .sum();
    meshes + lines + scene.markers.len() * VIEW.sphere_rings * VIEW.sphere_segments * 2
}

// ---- the scene's data ----

#[test]
fn parts_refuse_what_cannot_be_drawn_naming_the_part() {
    let bad_vertex = SceneMesh::new("m", vec![[0.0, f64::NAN, 0.0]], vec![], Rgba::rgb(0, 0, 0));
    assert!(matches!(
        bad_vertex,
        Err(SceneError::NonFinite {
            list: "vertices",
            index: 0,
            ..
        })
    ));
    let out_of_range = SceneMesh::new("m", vec![[0.0; 3]; 3], vec![[0, 1, 3]], Rgba::rgb(0, 0, 0));
    let err = out_of_range.unwrap_err();
    assert_eq!(
        err,
        SceneError::VertexOutOfRange {
            part: "m".into(),
            triangle: 0,
            vertex: 3,
            vertices: 3
        }
    );
    assert!(err.to_string().contains("names vertex 3"), "{err}");
    let map = ColourMap::clearance(1.0).unwrap();
    let line =
        |p: usize, v: usize| SceneLine::new("b", vec![[0.0; 3]; p], vec![0.0; v], map.clone());
    assert!(matches!(
        line(1, 1),
        Err(SceneError::TooFewPoints { points: 1, .. })
    ));
    assert!(matches!(
        line(3, 2),
        Err(SceneError::ValueCount {
            points: 3,
            values: 2,
            ..
        })
    ));
    assert!(line(2, 2).is_ok());
    let inf = SceneLine::new("b", vec![[0.0; 3]; 2], vec![0.0, f64::INFINITY], map);
    assert!(matches!(
        inf,
        Err(SceneError::NonFinite {
            list: "values",
            index: 1,
            ..
        })
    ));
    let far = Marker::new("x", "x", [0.0, 0.0, f64::INFINITY], Rgba::rgb(0, 0, 0));
    assert!(matches!(
        far,
        Err(SceneError::NonFinite {
            list: "position",
            ..
        })
    ));
    let stop = |value| ColourStop {
        value,
        colour: CLEARANCE_RED,
    };
    assert!(ColourMap::new("c", vec![]).is_err());
    assert!(ColourMap::new("c", vec![stop(1.0), stop(0.0)]).is_err());
    assert!(ColourMap::new("c", vec![stop(0.0), stop(0.0), stop(1.0)]).is_ok());
}

#[test]
fn the_clearance_map_is_red_below_the_requirement_then_yellow_green_blue() {
    let map = ColourMap::clearance(2.0).unwrap();
    assert_eq!(map.colour(-1.0), CLEARANCE_RED);
    assert_eq!(map.colour(1.99), CLEARANCE_RED);
    assert_eq!(map.colour(2.0), CLEARANCE_YELLOW);
    assert_eq!(map.colour(4.0), CLEARANCE_GREEN);
    assert_eq!(map.colour(6.0), CLEARANCE_BLUE);
    assert_eq!(map.colour(60.0), CLEARANCE_BLUE);
    // Halfway from yellow to green.
    let mid = map.colour(3.0);
    assert_eq!(mid.r, 145);
    assert_eq!(mid.g, 190);
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            ColourMap::clearance(bad),
            Err(SceneError::RequiredClearance { .. })
        ));
    }
    assert_eq!(Rgba::rgb(255, 0, 0).linear(), [1.0, 0.0, 0.0, 1.0]);
    assert!((Rgba::rgb(128, 0, 0).linear()[0] - 0.2158).abs() < 1e-3);
}

// ---- geometry ----

#[test]
fn the_site_frame_maps_to_y_up_by_a_proper_rotation_with_down_down() {
    let o = [1.0, 2.0, 3.0];
    let cols = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        .map(|u| geometry::site_to_gl([u[0] + o[0], u[1] + o[1], u[2] + o[2]], o));
    let m = Matrix3::from_columns(&cols);
    assert!((m * m.transpose() - Matrix3::identity()).norm() < 1e-15);
    assert!((m.determinant() - 1.0).abs() < 1e-15);
    // North is −z, east +x, deeper is lower.
    assert_eq!(cols[0], Vector3::new(0.0, 0.0, -1.0));
    assert_eq!(cols[1], Vector3::new(1.0, 0.0, 0.0));
    assert_eq!(cols[2], Vector3::new(0.0, -1.0, 0.0));
}

#[test]
fn shading_keeps_the_box_sharp_and_the_flat_grid_smooth() {
    let gl = |m: &SceneMesh| -> Vec<Vector3<f64>> {
        m.vertices()
            .iter()
            .map(|&p| geometry::site_to_gl(p, [0.0; 3]))
            .collect()
    };
    let h = hull([0.0; 3]);
    let b = geometry::shaded(&gl(&h), h.triangles());
    assert_eq!(b.positions.len(), 36);
    assert_eq!(b.indices.len(), 36);
    for n in &b.normals {
        // Each normal is a face's: one axis, unit length.
        let mut a = n.map(f32::abs);
        a.sort_by(f32::total_cmp);
        assert_eq!(a, [0.0, 0.0, 1.0], "{n:?}");
    }
    // The hull's deck (site depth 17.5 m, the top) faces up: outward winding.
    let deck = (0..12)
        .find(|&t| b.positions[3 * t..3 * t + 3].iter().all(|p| p[1] == -17.5))
        .unwrap();
    assert_eq!(b.normals[3 * deck], [0.0, 1.0, 0.0]);
    let flat = SceneMesh::new(
        "flat",
        vec![
            [0.0, 0.0, 5.0],
            [1.0, 0.0, 5.0],
            [1.0, 1.0, 5.0],
            [0.0, 1.0, 5.0],
        ],
        vec![[0, 1, 2], [0, 2, 3]],
        Rgba::rgb(0, 0, 0),
    )
    .unwrap();
    let g = geometry::shaded(&gl(&flat), flat.triangles());
    assert!(g
        .normals
        .iter()
        .all(|n| n[0] == 0.0 && n[1].abs() == 1.0 && n[2] == 0.0));
}

#[test]
fn the_tube_rings_the_line_at_its_radius_and_the_sphere_has_its_triangle_count() {
    let (points, clearance) = bore_points();
    let gl: Vec<_> = points
        .iter()
        .map(|&p| geometry::site_to_gl(p, [0.0; 3]))
        .collect();
    let colours = vec![[1.0f32; 4]; gl.len()];
    let t = geometry::tube(&gl, &colours, 0.2);
    assert_eq!(t.indices.len() / 3, (gl.len() - 1) * VIEW.tube_sides * 2);
    assert_eq!(t.positions.len(), gl.len() * VIEW.tube_sides);
    assert_eq!(t.colours.len(), t.positions.len());
    for (k, p) in t.positions.iter().enumerate() {
        let c = gl[k / VIEW.tube_sides];
        let r = (Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) - c).norm();
        assert!((r - 0.2).abs() < 1e-5, "vertex {k} at {r} m");
    }
    assert!(t.indices.iter().all(|&i| (i as usize) < t.positions.len()));
    assert!(clearance.iter().any(|&c| c < 2.0) && clearance.iter().any(|&c| c > 6.0));
    let s = geometry::sphere(0.5);
    assert_eq!(
        s.indices.len() / 3,
        VIEW.sphere_rings * VIEW.sphere_segments * 2
    );
    assert!(s.positions.iter().all(|p| {
        let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        (r - 0.5).abs() < 1e-6
    }));
}

mod glb_bytes;
mod page;

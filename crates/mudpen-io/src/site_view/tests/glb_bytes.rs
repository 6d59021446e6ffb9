//! The glb, read back by hand (container, alignment, bounds of every accessor, min/max) and
//! with the `gltf` crate.

use serde_json::Value;

use super::super::glb::{CHUNK_BIN, CHUNK_JSON, MAGIC};
use super::{demo_scene, FAR};
use crate::site_view::{scene_glb, Scene};

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

/// The JSON and the BIN chunk of a glb, after checking its header and chunk layout.
fn split(glb: &[u8]) -> (Value, Vec<u8>) {
    assert_eq!(u32_at(glb, 0), MAGIC);
    assert_eq!(&glb[0..4], b"glTF");
    assert_eq!(u32_at(glb, 4), 2);
    assert_eq!(u32_at(glb, 8) as usize, glb.len());
    assert_eq!(glb.len() % 4, 0);
    let json_len = u32_at(glb, 12) as usize;
    assert_eq!(u32_at(glb, 16), CHUNK_JSON);
    assert_eq!(json_len % 4, 0);
    let json_bytes = &glb[20..20 + json_len];
    let json: Value = serde_json::from_slice(json_bytes).expect("the JSON chunk parses");
    // Padding is spaces, after the JSON's closing brace.
    let end = json_bytes.iter().rposition(|&b| b == b'}').unwrap();
    assert!(json_bytes[end + 1..].iter().all(|&b| b == b' '));
    let at = 20 + json_len;
    if at == glb.len() {
        return (json, Vec::new());
    }
    let bin_len = u32_at(glb, at) as usize;
    assert_eq!(u32_at(glb, at + 4), CHUNK_BIN);
    assert_eq!(bin_len % 4, 0);
    assert_eq!(at + 8 + bin_len, glb.len(), "nothing after the BIN chunk");
    (json, glb[at + 8..].to_vec())
}

fn component_bytes(accessor: &Value) -> usize {
    let per = match accessor["type"].as_str().unwrap() {
        "SCALAR" => 1,
        "VEC3" => 3,
        "VEC4" => 4,
        other => panic!("unexpected accessor type {other}"),
    };
    assert!([5125, 5126].contains(&accessor["componentType"].as_u64().unwrap()));
    4 * per
}

/// The accessor's elements as `f64` (both component types here are 4 bytes).
fn read(json: &Value, bin: &[u8], index: usize) -> Vec<Vec<f64>> {
    let a = &json["accessors"][index];
    let v = &json["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
    let (view_at, view_len) = (
        v["byteOffset"].as_u64().unwrap() as usize,
        v["byteLength"].as_u64().unwrap() as usize,
    );
    assert_eq!(view_at % 4, 0, "view aligned");
    assert!(view_at + view_len <= json["buffers"][0]["byteLength"].as_u64().unwrap() as usize);
    let offset = a.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
    let (size, count) = (component_bytes(a), a["count"].as_u64().unwrap() as usize);
    assert!(
        offset + size * count <= view_len,
        "accessor {index} overruns its view"
    );
    let float = a["componentType"] == 5126;
    (0..count)
        .map(|i| {
            (0..size / 4)
                .map(|k| {
                    let at = view_at + offset + i * size + 4 * k;
                    let word = u32_at(bin, at);
                    if float {
                        f64::from(f32::from_bits(word))
                    } else {
                        f64::from(word)
                    }
                })
                .collect()
        })
        .collect()
}

/// Every primitive's indices are below its vertex count and its POSITION min/max are the
/// data's.
fn check_primitive(json: &Value, bin: &[u8], p: &Value) {
    let pos_index = p["attributes"]["POSITION"].as_u64().unwrap() as usize;
    let positions = read(json, bin, pos_index);
    for (name, attr) in p["attributes"].as_object().unwrap() {
        let n = read(json, bin, attr.as_u64().unwrap() as usize).len();
        assert_eq!(n, positions.len(), "{name} count");
    }
    let indices = read(json, bin, p["indices"].as_u64().unwrap() as usize);
    assert_eq!(indices.len() % 3, 0);
    assert!(indices.iter().all(|i| (i[0] as usize) < positions.len()));
    let a = &json["accessors"][pos_index];
    for k in 0..3 {
        let lo = positions.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
        let hi = positions
            .iter()
            .map(|p| p[k])
            .fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(a["min"][k].as_f64().unwrap(), lo);
        assert_eq!(a["max"][k].as_f64().unwrap(), hi);
    }
}

/// With `MUDPEN_SITE_VIEW_GLB=path`, the demo's glb is also written there (to check it with
/// another reader, e.g. the Khronos glTF validator).
#[test]
fn the_glb_container_and_every_accessor_are_well_formed() {
    let scene = demo_scene(FAR);
    let glb = scene_glb(&scene);
    if let Some(to) = std::env::var_os("MUDPEN_SITE_VIEW_GLB") {
        std::fs::write(to, &glb).unwrap();
    }
    let (json, bin) = split(&glb);
    assert_eq!(json["asset"]["version"], "2.0");
    let declared = json["buffers"][0]["byteLength"].as_u64().unwrap() as usize;
    assert!(declared <= bin.len() && bin.len() < declared + 4);
    // Every accessor within its view, every view within the buffer.
    for i in 0..json["accessors"].as_array().unwrap().len() {
        read(&json, &bin, i);
    }
    let meshes = json["meshes"].as_array().unwrap();
    // Hull, mudline, bore and three markers.
    assert_eq!(meshes.len(), 6);
    for m in meshes {
        for p in m["primitives"].as_array().unwrap() {
            check_primitive(&json, &bin, p);
        }
    }
    let mat = |i: usize| {
        &json["materials"][meshes[i]["primitives"][0]["material"].as_u64().unwrap() as usize]
    };
    assert_eq!(mat(0)["alphaMode"], "OPAQUE");
    assert_eq!(mat(1)["alphaMode"], "BLEND");
    assert!(meshes[2]["primitives"][0]["attributes"]["COLOR_0"].is_u64());
    let origin = &json["scenes"][0]["extras"]["origin_site_m"];
    assert_eq!(origin[0].as_f64().unwrap(), FAR[0]);
    assert_eq!(origin[1].as_f64().unwrap(), FAR[1]);
}

#[test]
fn an_empty_scene_is_a_valid_glb_without_a_bin_chunk() {
    let glb = scene_glb(&Scene::new("nothing"));
    let (json, bin) = split(&glb);
    assert!(bin.is_empty());
    assert!(json.get("buffers").is_none());
    let doc = gltf::Gltf::from_slice(&glb).expect("gltf reads the empty scene");
    assert_eq!(doc.scenes().next().unwrap().name(), Some("nothing"));
}

/// The demo hull's 8 corners as the glb must hold them: GL frame, relative to the scene's
/// centre, which is computed here from the demo's extent by hand.
fn hull_corners_gl(at: [f64; 3]) -> Vec<[f32; 3]> {
    // Extent: mudline north ±25 m and east ±20 m; depth from the deck (17.5 m) to the
    // mudline's deepest corner (20 + 1.0 + 0.4 = 21.4) or the keel (21.5) or the bore (22.5).
    let centre = [at[0], at[1], at[2] + 0.5 * (17.5 + 22.5)];
    let mut out = Vec::new();
    for n in [-10.0, 10.0] {
        for e in [-3.0, 3.0] {
            for d in [17.5, 21.5] {
                let p: [f64; 3] = [
                    at[0] + n - centre[0],
                    at[1] + e - centre[1],
                    at[2] + d - centre[2],
                ];
                out.push([p[1] as f32, -p[2] as f32, -p[0] as f32]);
            }
        }
    }
    out
}

#[test]
fn the_gltf_crate_reads_the_glb_back_with_down_as_down_and_far_sites_recentred() {
    let scene = demo_scene(FAR);
    let glb = scene_glb(&scene);
    let doc = gltf::Gltf::from_slice(&glb).expect("gltf reads and validates the glb");
    let blob = doc.blob.as_deref().expect("a BIN chunk");
    let hull = doc.meshes().find(|m| m.name() == Some("hull")).unwrap();
    let prim = hull.primitives().next().unwrap();
    let reader = prim.reader(|_| Some(blob));
    let positions: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
    assert_eq!(positions.len(), 36);
    let corners = hull_corners_gl(FAR);
    for p in &positions {
        assert!(
            corners
                .iter()
                .any(|c| (0..3).all(|k| (c[k] - p[k]).abs() < 1e-5)),
            "{p:?} is no corner of the hull"
        );
    }
    // The deck (17.5 m) is above the keel (21.5 m): y is up.
    let y = |d: f64| (-(d - 20.0)) as f32;
    assert!(positions.iter().any(|p| (p[1] - y(17.5)).abs() < 1e-5));
    assert!(positions
        .iter()
        .all(|p| p[1] >= y(21.5) - 1e-5 && p[1] <= y(17.5) + 1e-5));
    let indices: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
    assert_eq!(indices.len(), 36);
    let bore = doc.meshes().find(|m| m.name() == Some("bore")).unwrap();
    let bore_prim = bore.primitives().next().unwrap();
    assert!(bore_prim.reader(|_| Some(blob)).read_colors(0).is_some());
    assert_eq!(
        bore_prim.material().alpha_mode(),
        gltf::material::AlphaMode::Opaque
    );
    let names: Vec<_> = doc
        .nodes()
        .filter_map(|n| n.name().map(String::from))
        .collect();
    assert_eq!(
        names,
        ["hull", "mudline", "bore", "entry", "exit", "closest"]
    );
    let entry = doc.nodes().find(|n| n.name() == Some("entry")).unwrap();
    // The entry: west end of the bore on the mudline, 18 m west of the centre.
    let t = entry.transform().decomposed().0;
    assert!((t[0] + 18.0).abs() < 1e-5 && t[2].abs() < 1e-5, "{t:?}");
}

#[test]
fn a_site_far_from_the_origin_keeps_its_detail() {
    // The same scene at the datum's origin and 6 200 km north: the same f32 positions.
    let near = gltf_positions(&demo_scene([0.0; 3]));
    let far = gltf_positions(&demo_scene(FAR));
    assert_eq!(near.len(), far.len());
    let worst = near
        .iter()
        .zip(&far)
        .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-6, "{worst} m");
}

fn gltf_positions(scene: &Scene) -> Vec<[f32; 3]> {
    let glb = scene_glb(scene);
    let doc = gltf::Gltf::from_slice(&glb).unwrap();
    let blob = doc.blob.as_deref().unwrap();
    doc.meshes()
        .flat_map(|m| m.primitives().collect::<Vec<_>>())
        .flat_map(|p| {
            p.reader(|_| Some(blob))
                .read_positions()
                .unwrap()
                .collect::<Vec<_>>()
        })
        .collect()
}

//! The scene as binary glTF 2.0 (`.glb`): the container and its JSON written here.
//!
//! Layout: a 12-byte header (`glTF`, version 2, total length), a JSON chunk padded with
//! spaces and a BIN chunk padded with zeros, each a multiple of 4 bytes. One buffer view per
//! accessor, every one 4-byte aligned (all data is `f32` or `u32`).

use serde_json::{json, Value};

use super::geometry::{self, Buffers, VIEW};
use super::scene::{Rgba, Scene};

/// The glb header's magic, `glTF` read as a little-endian `u32`.
pub(crate) const MAGIC: u32 = 0x4654_6C67;
/// The JSON chunk's type, `JSON`.
pub(crate) const CHUNK_JSON: u32 = 0x4E4F_534A;
/// The BIN chunk's type, `BIN\0`.
pub(crate) const CHUNK_BIN: u32 = 0x004E_4942;
/// `ARRAY_BUFFER`: a buffer view of vertex attributes.
const ARRAY_BUFFER: u32 = 34962;
/// `ELEMENT_ARRAY_BUFFER`: a buffer view of indices.
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
/// The component type `FLOAT`.
const FLOAT: u32 = 5126;
/// The component type `UNSIGNED_INT`.
const UNSIGNED_INT: u32 = 5125;
/// The primitive mode `TRIANGLES`.
const TRIANGLES: u32 = 4;

/// The binary chunk as it grows, with the buffer views and accessors that describe it.
#[derive(Default)]
struct Bin {
    bytes: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Bin {
    /// Appends `data` as a buffer view for `target` and returns the view's index.
    fn view(&mut self, data: impl Iterator<Item = [u8; 4]>, target: u32) -> usize {
        let offset = self.bytes.len();
        self.bytes.extend(data.flatten());
        self.views.push(json!({
            "buffer": 0,
            "byteOffset": offset,
            "byteLength": self.bytes.len() - offset,
            "target": target,
        }));
        self.views.len() - 1
    }

    /// Appends a `FLOAT` accessor of `type_` over `rows`; with `bounds`, its `min` and `max`.
    fn floats<const N: usize>(&mut self, rows: &[[f32; N]], type_: &str, bounds: bool) -> usize {
        let view = self.view(rows.iter().flatten().map(|c| c.to_le_bytes()), ARRAY_BUFFER);
        let mut accessor = json!({
            "bufferView": view,
            "componentType": FLOAT,
            "count": rows.len(),
            "type": type_,
        });
        if bounds {
            let fold = |f: fn(f32, f32) -> f32, start: f32| {
                (0..N)
                    .map(|k| rows.iter().map(|r| r[k]).fold(start, f))
                    .collect::<Vec<f32>>()
            };
            accessor["min"] = json!(fold(f32::min, f32::INFINITY));
            accessor["max"] = json!(fold(f32::max, f32::NEG_INFINITY));
        }
        self.accessors.push(accessor);
        self.accessors.len() - 1
    }

    /// Appends a `SCALAR` `UNSIGNED_INT` index accessor.
    fn indices(&mut self, indices: &[u32]) -> usize {
        let view = self.view(
            indices.iter().map(|i| i.to_le_bytes()),
            ELEMENT_ARRAY_BUFFER,
        );
        self.accessors.push(json!({
            "bufferView": view,
            "componentType": UNSIGNED_INT,
            "count": indices.len(),
            "type": "SCALAR",
        }));
        self.accessors.len() - 1
    }

    /// The attributes and indices of `b` as a triangle primitive's JSON, without material.
    fn primitive(&mut self, b: &Buffers) -> Value {
        let mut attributes = json!({
            "POSITION": self.floats(&b.positions, "VEC3", true),
            "NORMAL": self.floats(&b.normals, "VEC3", false),
        });
        if !b.colours.is_empty() {
            attributes["COLOR_0"] = json!(self.floats(&b.colours, "VEC4", false));
        }
        json!({ "attributes": attributes, "indices": self.indices(&b.indices), "mode": TRIANGLES })
    }
}

/// A material of `colour` (linear baseColorFactor), matte, blended when translucent.
fn material(name: &str, colour: Rgba) -> Value {
    json!({
        "name": name,
        "pbrMetallicRoughness": {
            "baseColorFactor": colour.linear(),
            "metallicFactor": 0.0,
            "roughnessFactor": 1.0,
        },
        "alphaMode": if colour.is_translucent() { "BLEND" } else { "OPAQUE" },
        "doubleSided": true,
    })
}

/// The glTF document of `scene` and its binary chunk.
struct Document {
    bin: Bin,
    meshes: Vec<Value>,
    materials: Vec<Value>,
    nodes: Vec<Value>,
}

impl Document {
    /// Adds a mesh of one primitive, its material and a node, named `name`.
    fn add(&mut self, name: &str, primitive: Value, colour: Rgba, node: Value) {
        let mut primitive = primitive;
        primitive["material"] = json!(self.materials.len());
        self.materials.push(material(name, colour));
        let mut node = node;
        node["name"] = json!(name);
        node["mesh"] = json!(self.meshes.len());
        self.meshes
            .push(json!({ "name": name, "primitives": [primitive] }));
        self.nodes.push(node);
    }

    /// Every mesh, line and marker of `scene`, relative to `origin`.
    fn build(scene: &Scene) -> (Self, [f64; 3]) {
        let (origin, size) = scene.centre_and_size();
        let mut doc = Self {
            bin: Bin::default(),
            meshes: Vec::new(),
            materials: Vec::new(),
            nodes: Vec::new(),
        };
        for m in &scene.meshes {
            let vertices: Vec<_> = m
                .vertices()
                .iter()
                .map(|&p| geometry::site_to_gl(p, origin))
                .collect();
            let primitive = doc
                .bin
                .primitive(&geometry::shaded(&vertices, m.triangles()));
            doc.add(m.name(), primitive, m.colour(), json!({}));
        }
        for l in &scene.lines {
            let points: Vec<_> = l
                .points()
                .iter()
                .map(|&p| geometry::site_to_gl(p, origin))
                .collect();
            let map = l.colour_map();
            let colours: Vec<_> = l.values().iter().map(|&v| map.colour(v).linear()).collect();
            let radius = VIEW.tube_radius_fraction * size;
            let primitive = doc
                .bin
                .primitive(&geometry::tube(&points, &colours, radius));
            doc.add(l.name(), primitive, Rgba::rgb(255, 255, 255), json!({}));
        }
        if !scene.markers.is_empty() {
            // One sphere's data, shared by every marker's mesh (each with its own material).
            let sphere = doc
                .bin
                .primitive(&geometry::sphere(VIEW.sphere_radius_fraction * size));
            for mk in &scene.markers {
                let t = geometry::site_to_gl(mk.position(), origin);
                let node = json!({
                    "translation": [t.x as f32, t.y as f32, t.z as f32],
                    "extras": { "label": mk.label() },
                });
                doc.add(mk.name(), sphere.clone(), mk.colour(), node);
            }
        }
        (doc, origin)
    }
}

/// The glTF JSON of `scene` (see [`super::scene_glb`] for the frame) and its BIN chunk.
fn gltf_json(scene: &Scene) -> (Value, Vec<u8>) {
    let (doc, origin) = Document::build(scene);
    let mut root = json!({
        "asset": { "version": "2.0", "generator": "mudpen site_view" },
        "scene": 0,
        "scenes": [{
            "name": scene.title,
            "nodes": (0..doc.nodes.len()).collect::<Vec<_>>(),
            "extras": {
                "origin_site_m": origin,
                "frame": "x = east, y = up (minus depth below datum), z = south (minus north), \
                          metres from origin_site_m (north, east, depth below datum)",
            },
        }],
        "nodes": doc.nodes,
    });
    if !doc.meshes.is_empty() {
        root["meshes"] = json!(doc.meshes);
        root["materials"] = json!(doc.materials);
        root["accessors"] = json!(doc.bin.accessors);
        root["bufferViews"] = json!(doc.bin.views);
        root["buffers"] = json!([{ "byteLength": doc.bin.bytes.len() }]);
    }
    (root, doc.bin.bytes)
}

/// Appends a chunk of `kind` holding `data`, padded with `pad` to a multiple of 4 bytes.
fn push_chunk(out: &mut Vec<u8>, kind: u32, data: &[u8], pad: u8) {
    let padded = data.len().div_ceil(4) * 4;
    out.extend((padded as u32).to_le_bytes());
    out.extend(kind.to_le_bytes());
    out.extend(data);
    out.resize(out.len() + padded - data.len(), pad);
}

/// The `.glb` bytes of `scene`.
pub(crate) fn glb(scene: &Scene) -> Vec<u8> {
    let (json, bin) = gltf_json(scene);
    let json = serde_json::to_vec(&json).expect("a JSON value always serialises");
    let mut out = Vec::with_capacity(28 + json.len() + bin.len() + 6);
    out.extend(MAGIC.to_le_bytes());
    out.extend(2u32.to_le_bytes());
    out.extend(0u32.to_le_bytes()); // the total length, set below
    push_chunk(&mut out, CHUNK_JSON, &json, b' ');
    if !bin.is_empty() {
        push_chunk(&mut out, CHUNK_BIN, &bin, 0);
    }
    let total = out.len() as u32;
    out[8..12].copy_from_slice(&total.to_le_bytes());
    out
}

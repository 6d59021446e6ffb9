//! A 3D view of a salvage site that a person can turn (issue 23): the hull, the mudline, the
//! bore coloured by its clearance and the labelled entry, exit and closest point, exported
//! as one self-contained HTML page ([`scene_html`]) and as binary glTF ([`scene_glb`]).
//!
//! The module takes plain data, a [`Scene`] in the site frame (north, east, depth below datum
//! positive down, metres), and returns a `String` or bytes: it writes no file and depends on
//! std, serde, serde_json and nalgebra only, so it can move to another crate unchanged.
//!
//! **Frames.** Both outputs recentre the scene on its bounding box's centre in `f64` before
//! anything is rounded to `f32` (a site in UTM coordinates keeps its centimetres), then map
//! (north, east, down) to the Y-up right-handed frame of glTF and WebGL: x = east,
//! y = up = −down, z = south = −north. Depth positive down is down on the screen.
//!
//! **Why written by hand.** The viewer is ~530 lines of plain WebGL 1 JavaScript
//! (`viewer.js`): a vendored three.js would be ~600 kB in every page and a dependency to
//! keep. The glb container is 30 lines and its JSON is built with `serde_json::json!`; the
//! `gltf-json` crate would type that JSON, but it would bring a proc-macro crate and its
//! `syn` into the normal build of a module meant to need only serde. The tests read the
//! output back with the `gltf` crate (a dev-dependency), so the hand-written form is checked
//! by a maintained reader.

mod geometry;
mod glb;
mod html;
mod scene;

pub use scene::{
    ColourMap, ColourStop, Marker, Rgba, Scene, SceneError, SceneLine, SceneMesh, SitePoint,
    CLEARANCE_BLUE, CLEARANCE_GREEN, CLEARANCE_RED, CLEARANCE_YELLOW, SCENE_UNITS,
};

/// One self-contained HTML page showing `scene` in WebGL: drag to turn, wheel to zoom,
/// right- or shift-drag to pan, a reset button, a legend per line and an N/E/Down triad.
/// Everything is inline (no network at view time); the scene is embedded as JSON in a
/// `<script type="application/json" id="scene-data">` block. Once the first frame is drawn,
/// the body's `data-status` is `ok:<triangles drawn>`; on any error it is `error:<message>`,
/// and the message is shown on the page.
///
/// ```
/// use mudpen_io::site_view::{scene_html, Marker, Rgba, Scene};
/// let mut scene = Scene::new("entry only");
/// scene.markers.push(Marker::new("entry", "entry", [0.0, 0.0, 5.0], Rgba::rgb(0, 0, 0)).unwrap());
/// let page = scene_html(&scene);
/// assert!(page.starts_with("<!DOCTYPE html>") && page.contains("entry only"));
/// ```
pub fn scene_html(scene: &Scene) -> String {
    html::page(scene)
}

/// `scene` as binary glTF 2.0 (`.glb`), in metres, Y up: x = east, y = −depth,
/// z = −north, relative to the scene's centre, which the glTF scene's `extras.origin_site_m`
/// gives as (north, east, depth below datum). One node and mesh per [`SceneMesh`]
/// (POSITION, NORMAL, `u32` indices, a matte material, `BLEND` when translucent), each line
/// as a tube mesh with `COLOR_0` from its colour map, and each marker as a node named after
/// it, holding a small sphere, with its label in `extras.label`.
pub fn scene_glb(scene: &Scene) -> Vec<u8> {
    glb::glb(scene)
}

#[cfg(test)]
mod tests;

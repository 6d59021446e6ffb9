//! The self-contained viewer page: the template `viewer.html` with the style sheet, the
//! scene and the view constants as JSON blocks, and the script `viewer.js`, all inline.

use serde_json::json;

use super::geometry::VIEW;
use super::scene::Scene;
use crate::output::{escape_html, fill_template};

/// The page skeleton, with the slots `{{title}}`, `{{scene_json}}`, `{{view_json}}` and
/// `{{viewer_js}}`.
const TEMPLATE: &str = include_str!("viewer.html");

/// The viewer (WebGL 1, no library).
pub(crate) const VIEWER_JS: &str = include_str!("viewer.js");

/// JSON text safe inside a `<script>` element: `<`, `>` and `&` (which JSON allows only in
/// strings) as `\u` escapes, so no `</script>` or `<!--` can end or bend the element.
pub(crate) fn escape_script_json(json: &str) -> String {
    json.replace('<', "\\u003c")
        .replace('>', "\\u003e")
        .replace('&', "\\u0026")
}

/// The page of `scene`.
pub(crate) fn page(scene: &Scene) -> String {
    let (origin, size) = scene.centre_and_size();
    let view = json!({
        "origin": origin,
        "size": size,
        "tube_radius_fraction": VIEW.tube_radius_fraction,
        "tube_sides": VIEW.tube_sides,
        "sphere_radius_fraction": VIEW.sphere_radius_fraction,
        "sphere_rings": VIEW.sphere_rings,
        "sphere_segments": VIEW.sphere_segments,
        "crease_angle_deg": VIEW.crease_angle_deg,
    });
    let scene_json = serde_json::to_string(scene).expect("a scene always serialises");
    fill_template(
        TEMPLATE,
        &[
            ("title", escape_html(&scene.title).as_str()),
            ("scene_json", &escape_script_json(&scene_json)),
            ("view_json", &escape_script_json(&view.to_string())),
            ("viewer_js", VIEWER_JS),
        ],
    )
}

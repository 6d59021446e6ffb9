//! The viewer page: self-contained, its JSON block round-trips and is escaped, and in
//! headless Chromium it draws every triangle without an error and shows a picture.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

use super::super::geometry;
use super::super::html::VIEWER_JS;
use super::{demo_scene, expected_triangles, FAR};
use crate::site_view::{scene_html, Rgba, Scene, SceneMesh};

/// The text of the `<script type="application/json" id="{id}">` block.
fn json_block<'a>(page: &'a str, id: &str) -> &'a str {
    let open = format!("<script type=\"application/json\" id=\"{id}\">");
    let start = page.find(&open).unwrap_or_else(|| panic!("no {id} block")) + open.len();
    let len = page[start..].find("</script>").unwrap();
    &page[start..start + len]
}

#[test]
fn the_page_fetches_nothing_and_its_scene_json_round_trips() {
    let scene = demo_scene(FAR);
    let page = scene_html(&scene);
    for external in [
        "http://",
        "https://",
        "src=",
        "<link",
        "@import",
        "url(",
        "fetch(",
        "XMLHttpRequest",
    ] {
        assert!(!page.contains(external), "the page holds {external}");
    }
    let back: Value = serde_json::from_str(json_block(&page, "scene-data")).unwrap();
    assert_eq!(back, serde_json::to_value(&scene).unwrap());
    assert_eq!(back["units"], "m");
    let view: Value = serde_json::from_str(json_block(&page, "view-data")).unwrap();
    assert_eq!(view["origin"][0].as_f64().unwrap(), FAR[0]);
    assert_eq!(view["origin"][2].as_f64().unwrap(), 20.0);
}

#[test]
fn names_that_would_end_the_script_are_escaped() {
    let nasty = "</script><script>alert(1)</script><!-- & \u{2028}";
    let mut scene = Scene::new(format!("<b>{nasty}</b>"));
    let mesh = SceneMesh::new(
        nasty,
        vec![[0.0; 3]; 3],
        vec![[0, 1, 2]],
        Rgba::rgb(1, 2, 3),
    );
    scene.meshes.push(mesh.unwrap());
    let page = scene_html(&scene);
    // Only the template's three script elements close.
    assert_eq!(page.matches("</script>").count(), 3);
    assert!(!page.contains("<!--") && !page.contains("<b>"));
    assert!(page.contains("<title>&lt;b&gt;&lt;/script&gt;"));
    let back: Value = serde_json::from_str(json_block(&page, "scene-data")).unwrap();
    assert_eq!(back["meshes"][0]["name"], nasty);
    assert_eq!(back["title"], format!("<b>{nasty}</b>"));
}

#[test]
fn the_viewer_script_cannot_end_its_own_element() {
    assert!(!VIEWER_JS.contains("</script") && !VIEWER_JS.contains("<!--"));
    assert!(!VIEWER_JS.contains("{{"), "a template slot in the script");
}

// ---- headless Chromium ----

/// Chromium's arguments for a headless run with software WebGL (SwiftShader through ANGLE;
/// `--enable-unsafe-swiftshader` opts in where the automatic fallback is gone).
fn chromium(profile: &Path) -> Command {
    let mut c = Command::new("chromium");
    c.args([
        "--headless",
        "--no-sandbox",
        "--no-first-run",
        "--disable-quic",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--hide-scrollbars",
        "--force-device-scale-factor=1",
        "--window-size=1000,700",
    ])
    .arg(format!("--user-data-dir={}", profile.display()));
    c
}

fn has_chromium() -> bool {
    Command::new("chromium")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// The pixels of a PNG as RGB rows, and its width.
fn decode_png(bytes: &[u8]) -> (Vec<[u8; 3]>, usize) {
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    assert!(channels >= 3, "a colour screenshot: {:?}", info.color_type);
    let px = buf[..info.buffer_size()]
        .chunks(channels)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    (px, info.width as usize)
}

/// The hue sector (of six, 60° each) of a saturated pixel, `None` for a grey one.
fn hue_sector([r, g, b]: [u8; 3]) -> Option<usize> {
    let (r, g, b) = (f64::from(r), f64::from(g), f64::from(b));
    let (hi, lo) = (r.max(g).max(b), r.min(g).min(b));
    if hi - lo < 0.25 * hi || hi < 40.0 {
        return None;
    }
    let d = hi - lo;
    let h = if hi == r {
        ((g - b) / d).rem_euclid(6.0)
    } else if hi == g {
        (b - r) / d + 2.0
    } else {
        (r - g) / d + 4.0
    };
    Some((h as usize).min(5))
}

/// Of the window's middle (clear of the info panel and the legend): the fraction of pixels
/// that are not the background, and the hue sectors holding at least 0.1 % of them.
fn picture_stats(px: &[[u8; 3]], width: usize) -> (f64, Vec<usize>) {
    let height = px.len() / width;
    let background = [238i32, 241, 244];
    let (mut drawn, mut total, mut sectors) = (0usize, 0usize, [0usize; 6]);
    for y in height * 3 / 10..height * 9 / 10 {
        for x in width / 4..width * 3 / 4 {
            let p = px[y * width + x];
            total += 1;
            if (0..3).any(|k| (i32::from(p[k]) - background[k]).abs() > 12) {
                drawn += 1;
            }
            if let Some(s) = hue_sector(p) {
                sectors[s] += 1;
            }
        }
    }
    let groups = (0..6).filter(|&s| sectors[s] * 1000 >= total).collect();
    (drawn as f64 / total as f64, groups)
}

/// The value of attribute `name` of the first element that has one, in a dumped DOM.
fn attribute<'a>(dom: &'a str, name: &str) -> &'a str {
    dom.split(&format!("{name}=\""))
        .nth(1)
        .and_then(|s| s.split('"').next())
        .unwrap_or_else(|| panic!("no {name} in the DOM: {}", &dom[..dom.len().min(600)]))
}

/// Chromium's DOM of the page at `url` after it ran (`--virtual-time-budget` lets frames
/// and timers run first), and its log, with every console line in it.
fn dump_dom(url: &str) -> (String, String) {
    let profile = tempfile::tempdir().unwrap();
    let out = chromium(profile.path())
        .args([
            "--dump-dom",
            "--virtual-time-budget=5000",
            "--enable-logging=stderr",
            "--v=0",
            url,
        ])
        .output()
        .expect("running chromium");
    let dom = String::from_utf8_lossy(&out.stdout).into_owned();
    (dom, String::from_utf8_lossy(&out.stderr).into_owned())
}

/// Asserts that no page script threw or logged to the console.
fn assert_quiet_console(log: &str) {
    for line in log.lines() {
        assert!(
            !line.contains("Uncaught") && !line.contains("CONSOLE"),
            "console: {line}"
        );
    }
}

/// The demo page in headless Chromium: the viewer reports every triangle drawn and no
/// error, and the screenshot shows a picture of several hues in the middle of the window.
/// With `MUDPEN_SITE_VIEW_SHOT=path`, the screenshot is also copied there.
#[test]
fn the_demo_page_draws_in_headless_chromium() {
    if !has_chromium() {
        eprintln!("skipped: no chromium on PATH (apt-get install -y chromium)");
        return;
    }
    let scene = demo_scene(FAR);
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("site.html");
    std::fs::write(&page, scene_html(&scene)).unwrap();
    let url = format!("file://{}", page.display());
    let (dom, log) = dump_dom(&url);
    let status = attribute(&dom, "data-status");
    assert_eq!(
        status,
        format!("ok:{}", expected_triangles(&scene)),
        "{log}"
    );
    assert_quiet_console(&log);
    let shot = dir.path().join("shot.png");
    let profile = tempfile::tempdir().unwrap();
    let run = chromium(profile.path())
        .arg(format!("--screenshot={}", shot.display()))
        .arg(&url)
        .output()
        .expect("running chromium");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let bytes = std::fs::read(&shot).expect("chromium wrote the screenshot");
    if let Some(to) = std::env::var_os("MUDPEN_SITE_VIEW_SHOT") {
        std::fs::write(to, &bytes).unwrap();
    }
    let (px, width) = decode_png(&bytes);
    assert_eq!(width, 1000);
    let (drawn, groups) = picture_stats(&px, width);
    assert!(
        drawn > 0.15,
        "only {:.1} % of the middle drawn",
        100.0 * drawn
    );
    assert!(groups.len() >= 2, "hue sectors {groups:?}");
}

/// A script, added to a copy of the page, that turns, zooms, pans and resets the view as a
/// person would (pointer events on the canvas and the window, a wheel, a click on the reset
/// button)
/// and records whether each changed the picture: `data-probe` on the body. Headless
/// Chromium under `--virtual-time-budget` runs animation frames only now and then, so the
/// probe hands the viewer's `requestAnimationFrame` to a timer, which virtual time runs.
const INTERACTION_PROBE: &str = r#"<script>
window.requestAnimationFrame = function (f) { return setTimeout(f, 0); };
(async function () {
  var c = document.getElementById("view"), seen = [];
  function frame() { return new Promise(function (r) { setTimeout(r, 50); }); }
  function drag(dx, dy, shift) {
    c.dispatchEvent(new PointerEvent("pointerdown", { clientX: 500, clientY: 350, buttons: 1, bubbles: true }));
    window.dispatchEvent(new PointerEvent("pointermove", { clientX: 500 + dx, clientY: 350 + dy, buttons: 1, shiftKey: shift }));
    window.dispatchEvent(new PointerEvent("pointerup", {}));
  }
  var start = c.toDataURL();
  drag(60, -20, false); await frame(); seen.push(c.toDataURL());
  c.dispatchEvent(new WheelEvent("wheel", { deltaY: -300, cancelable: true })); await frame(); seen.push(c.toDataURL());
  drag(40, 30, true); await frame(); seen.push(c.toDataURL());
  document.getElementById("reset").click(); await frame();
  var changed = seen.map(function (s, i) { return s !== (i ? seen[i - 1] : start); });
  document.body.setAttribute("data-probe", "changed=" + changed.join(",") + " reset=" + (c.toDataURL() === start) + " frames=" + document.body.getAttribute("data-frames"));
})();
</script></body>"#;

/// Turning, zooming and panning each redraw a different picture, and the reset button
/// brings back the first one, in headless Chromium.
#[test]
fn the_view_turns_zooms_pans_and_resets_in_headless_chromium() {
    if !has_chromium() {
        eprintln!("skipped: no chromium on PATH (apt-get install -y chromium)");
        return;
    }
    let page = scene_html(&demo_scene(FAR)).replace("</body>", INTERACTION_PROBE);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("probe.html");
    std::fs::write(&path, &page).unwrap();
    let (dom, log) = dump_dom(&format!("file://{}", path.display()));
    assert_eq!(
        attribute(&dom, "data-status").split(':').next(),
        Some("ok"),
        "{log}"
    );
    assert_quiet_console(&log);
    assert_eq!(
        attribute(&dom, "data-probe"),
        "changed=true,true,true reset=true frames=5"
    );
}

/// The viewer's `mapColour` and `siteToGl` (JavaScript) give what `ColourMap::colour` and
/// `geometry::site_to_gl` (Rust) give, run in headless Chromium on the demo page.
#[test]
fn the_viewer_colours_and_frames_as_the_rust_side_does() {
    if !has_chromium() {
        eprintln!("skipped: no chromium on PATH (apt-get install -y chromium)");
        return;
    }
    let scene = demo_scene(FAR);
    let values = [-1.0, 0.0, 1.0, 1.999, 2.0, 2.5, 3.0, 4.0, 5.5, 6.0, 9.0];
    let (p, o) = ([1.0, 2.0, 3.0], [0.5, 0.25, 0.125]);
    let probe = format!(
        r#"<script>
var s = JSON.parse(document.getElementById("scene-data").textContent);
var out = {values:?}.map(function (v) {{ return mapColour(s.lines[0].colour_map, v).join(","); }});
out.push(siteToGl({p:?}, {o:?}).join(","));
document.body.setAttribute("data-agree", out.join(" "));
</script></body>"#
    );
    let page = scene_html(&scene).replace("</body>", &probe);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("agree.html");
    std::fs::write(&path, page).unwrap();
    let (dom, log) = dump_dom(&format!("file://{}", path.display()));
    assert_quiet_console(&log);
    let map = scene.lines[0].colour_map();
    let mut expected: Vec<String> = values
        .iter()
        .map(|&v| {
            let c = map.colour(v);
            format!("{},{},{},{}", c.r, c.g, c.b, c.a)
        })
        .collect();
    let g = geometry::site_to_gl(p, o);
    expected.push(format!("{},{},{}", g.x, g.y, g.z));
    assert_eq!(attribute(&dom, "data-agree"), expected.join(" "));
}

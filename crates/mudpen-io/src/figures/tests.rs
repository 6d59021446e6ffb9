//! Tests of the figures.

use mudpen_core::stage::StageRun;

use super::chart::*;
use super::stage::*;
use super::style::*;
use super::theme::SIZE_PX;
use super::*;

#[test]
fn band_chart_draws_bars_and_paper_crosses_and_drops_non_finite_values() {
    let point = |label: &str, band: (f64, f64, f64), paper: Option<f64>| BandPoint {
        label: label.into(),
        band,
        predictive: Some((band.0 - 0.01, band.2 + 0.01)),
        paper,
    };
    let panels = [
        BandPanel {
            y_label: "X (m)".into(),
            points: vec![
                point("case one", (0.1, 0.12, 0.13), Some(0.125)),
                point("case two", (f64::NAN, 0.2, 0.3), Some(f64::INFINITY)),
            ],
        },
        BandPanel {
            y_label: "θ (deg)".into(),
            points: vec![point("case three", (5.0, 6.0, 7.0), None)],
        },
    ];
    let svg = band_chart("bands", &panels).unwrap();
    assert!(svg.starts_with("<svg"));
    for text in ["case one", "case two", "case three", "X (m)", "θ (deg)"] {
        assert!(svg.contains(text), "{text}");
    }
    assert!(!svg.contains("NaN") && !svg.contains("inf"));
    // Two finite bands of three polylines each with a median dot, and one cross of two
    // lines (the paper's colour).
    let count = |tag: &str, colour: &str| {
        svg.split('<')
            .filter(|e| e.starts_with(tag) && e.contains(colour))
            .count()
    };
    assert_eq!(count("polyline", "#1F77B4"), 6);
    assert_eq!(count("circle", "#1F77B4"), 2);
    // The crosses: one paper value and the key's.
    assert_eq!(count("line ", "#141414"), 4);
    // The predictive boxes of the two finite bands, and the key's swatch.
    assert_eq!(count("rect", "#FF7F0E"), 3);
    // The key names both bands.
    assert!(svg.contains("model band (90 %)") && svg.contains("predictive band (90 %)"));
    // An empty figure still renders.
    assert!(band_chart("empty", &[]).unwrap().starts_with("<svg"));
}

#[test]
fn residual_chart_marks_the_points_outside_the_90_percent_interval() {
    let point = |label: &str, residual: f64| ResidualPoint {
        label: label.into(),
        residual,
    };
    let pts = [
        point("soft · z_final_m", -2.59),
        point("soft · x_final_m", 0.98),
        point("hard · x_final_m", 1.70),
        point("hard · z_final_m", 1.60),
        point("middle · z_final_m", f64::NAN),
    ];
    let svg = residual_chart("ppc", &pts).unwrap();
    for p in &pts {
        assert!(svg.contains(&p.label), "{}", p.label);
    }
    assert!(!svg.contains("NaN") && !svg.contains("inf"));
    let count = |tag: &str, colour: &str| {
        svg.split('<')
            .filter(|e| e.starts_with(tag) && e.contains(colour))
            .count()
    };
    // Two inside (dots, and the key's), two outside (red triangles with their values, and
    // the key's); the non-finite one is not drawn.
    assert_eq!(count("circle", "#1F77B4"), 3);
    assert_eq!(count("polygon", "#C80000"), 3);
    assert!(svg.contains("r = -2.6") && svg.contains("r = +1.7"));
    assert!(!svg.contains("r = +1.6") && !svg.contains("r = +1.0"));
    // The ±1.645 strip (and the key's swatch) and the zero line.
    assert_eq!(count("rect", "#FF7F0E"), 2);
    assert_eq!(count("polyline", "#141414"), 1);
    assert!(residual_chart("empty", &[]).unwrap().starts_with("<svg"));
}

fn assert_valid_svg(svg: &str, must_contain: &[&str]) {
    assert!(
        svg.starts_with("<svg"),
        "not an SVG document: {}",
        &svg[..svg.len().min(80)]
    );
    assert!(svg.trim_end().ends_with("</svg>"));
    assert!(!svg.contains("NaN"), "NaN in SVG");
    assert!(!svg.to_lowercase().contains("inf"), "inf in SVG");
    for s in must_contain {
        assert!(svg.contains(s), "missing text {s:?}");
    }
}

#[test]
fn coinciding_and_contained_curves_are_named_in_the_legend() {
    let line = |n: usize, end: f64| -> Vec<(f64, f64)> {
        (0..=n)
            .map(|i| (end * i as f64 / n as f64, 0.5 * end * i as f64 / n as f64))
            .collect()
    };
    let (long, same, short) = (line(100, 1.0), line(37, 1.0), line(50, 0.4));
    let off: Vec<(f64, f64)> = long.iter().map(|&(x, y)| (x, y + 0.2)).collect();
    let paths: Vec<&[(f64, f64)]> = vec![&long, &same, &short, &off];
    let mut b = Bounds::default();
    for p in &paths {
        b.extend(p.iter().copied());
    }
    let labels = ["A (long)", "B", "C", "D"].map(String::from).to_vec();
    let out = with_overlap_notes(labels, &paths, &b);
    assert_eq!(
        out[0], "A (long)",
        "the first of two coinciding curves has no note"
    );
    assert_eq!(out[1], "B (coincides with A)");
    assert_eq!(out[2], "C (lies on A, B)");
    assert_eq!(out[3], "D");
}

#[test]
fn every_series_of_a_multi_series_chart_has_its_own_dash_and_marker() {
    let styles: Vec<SeriesStyle> = (0..5).map(|i| SeriesStyle::of(i, 5)).collect();
    for (i, a) in styles.iter().enumerate() {
        for b in &styles[i + 1..] {
            assert!(a.dash != b.dash && a.marker != b.marker, "{a:?} {b:?}");
        }
    }
    assert_eq!(
        SeriesStyle::of(0, 1).marker,
        None,
        "a lone curve has no markers"
    );
    let s = [
        Series::new("a", vec![(0.0, 0.0), (1.0, 1.0)]),
        Series::new("b", vec![(0.0, 0.0), (1.0, 1.0)]),
    ];
    let svg = line_chart(&chart("two", &s)).unwrap();
    assert!(svg.contains("b (coincides with a)"), "{svg}");
}

fn chart<'a>(title: &'a str, series: &'a [Series]) -> LineChart<'a> {
    LineChart {
        title,
        x_label: "t (s)",
        y_label: "θ (deg)",
        series,
        invert_y: false,
        equal_aspect: false,
    }
}

#[test]
fn line_chart_renders_title_labels_ticks_and_legend() {
    let s = [
        Series::new(
            "α = π/4",
            (0..50)
                .map(|i| (i as f64 * 0.03, (i as f64 * 0.1).sin()))
                .collect(),
        ),
        Series::new(
            "α = π/6",
            (0..50)
                .map(|i| (i as f64 * 0.03, (i as f64 * 0.1).cos()))
                .collect(),
        ),
    ];
    let svg = line_chart(&chart("Deflection", &s)).unwrap();
    assert_valid_svg(
        &svg,
        &[
            "Deflection",
            "t (s)",
            "θ (deg)",
            "α = π/4",
            "α = π/6",
            "\n0.5\n",
            "<polyline",
        ],
    );
    assert!(svg.matches("<text").count() > 10, "tick labels missing");
}

#[test]
fn text_is_xml_escaped() {
    let s = [Series::new("a < b & c", vec![(0.0, 1.0), (1.0, 2.0)])];
    let svg = line_chart(&chart("P1 < P2 & more", &s)).unwrap();
    assert_valid_svg(&svg, &["P1 &lt; P2 &amp; more", "a &lt; b &amp; c"]);
}

#[test]
fn empty_inputs_do_not_panic() {
    assert_valid_svg(
        &line_chart(&chart("No series", &[])).unwrap(),
        &["No series"],
    );
    let empty = [Series::new("nothing", vec![])];
    assert_valid_svg(
        &line_chart(&chart("Empty", &empty)).unwrap(),
        &["Empty", "nothing"],
    );
    let svg = path_with_poses("No cases", &[], 0.5, 0.4).unwrap();
    assert_valid_svg(&svg, &["No cases", "ξ (m)", "ζ (m, down)"]);
    let svg = path_with_poses("Empty case", &[PathCase::default()], 0.5, 0.4).unwrap();
    assert_valid_svg(&svg, &["Empty case"]);
}

#[test]
fn constant_and_single_point_series_get_padded_ranges() {
    for pts in [
        vec![(0.0, 5.0), (1.0, 5.0)],
        vec![(2.0, 0.0), (2.0, 0.0)],
        vec![(3.0, -1e-7)],
    ] {
        let s = [Series::new("", pts)];
        let svg = line_chart(&chart("Constant", &s)).unwrap();
        assert_valid_svg(&svg, &["Constant"]);
    }
    assert_eq!(
        axis_range("f", "y", Some((5.0, 5.0)), 0.05).unwrap(),
        (4.75, 5.25)
    );
    assert_eq!(
        axis_range("f", "y", Some((0.0, 0.0)), 0.05).unwrap(),
        (-1.0, 1.0)
    );
    assert_eq!(axis_range("f", "y", None, 0.05).unwrap(), (0.0, 1.0));
}

#[test]
fn non_finite_points_are_dropped() {
    let s = [
        Series::new(
            "gappy",
            vec![
                (0.0, 1.0),
                (1.0, f64::NAN),
                (2.0, 3.0),
                (3.0, 4.0),
                (f64::INFINITY, 1.0),
            ],
        ),
        Series::new(
            "all bad",
            vec![(f64::NAN, f64::NAN), (1.0, f64::NEG_INFINITY)],
        ),
    ];
    let svg = line_chart(&chart("Gaps", &s)).unwrap();
    assert_valid_svg(&svg, &["Gaps", "gappy", "all bad"]);
    let case = PathCase {
        label: String::new(),
        path: vec![(0.0, 0.0), (f64::NAN, 0.1), (0.1, 0.05)],
        poses: vec![Pose {
            xi_m: f64::NAN,
            zeta_m: 0.0,
            theta_rad: 0.0,
            label: "bad".into(),
        }],
    };
    let svg = path_with_poses("Gappy path", &[case], 0.5, 0.4).unwrap();
    assert_valid_svg(&svg, &["Gappy path"]);
    assert!(!svg.contains("\nbad\n"));
}

#[test]
fn huge_ranges_are_typed_errors() {
    let s = [Series::new("", vec![(0.0, -f64::MAX), (1.0, f64::MAX)])];
    let err = line_chart(&chart("Huge", &s)).unwrap_err();
    assert!(
        matches!(err, PlotError::RangeTooWide { axis: "y", .. }),
        "{err}"
    );
}

#[test]
fn invalid_geometry_is_a_typed_error() {
    let err = path_with_poses("Bad", &[], 0.5, 0.0).unwrap_err();
    assert!(matches!(
        err,
        PlotError::InvalidParameter {
            name: "plate_length_m",
            ..
        }
    ));
    let err = path_with_poses("Bad", &[], f64::NAN, 0.4).unwrap_err();
    assert!(matches!(
        err,
        PlotError::InvalidParameter {
            name: "guiding_angle_rad",
            ..
        }
    ));
}

#[test]
fn equalize_gives_equal_units_per_pixel() {
    let r = equalize(
        Ranges {
            x: (0.0, 2.0),
            y: (-1.0, 0.0),
        },
        (600, 300),
    );
    let (ux, uy) = ((r.x.1 - r.x.0) / 600.0, (r.y.1 - r.y.0) / 300.0);
    assert!((ux - uy).abs() < 1e-12 * ux);
    assert!(r.x.0 <= 0.0 && r.x.1 >= 2.0 && r.y.0 <= -1.0 && r.y.1 >= 0.0);
}

#[test]
fn tick_labels_are_tidy() {
    assert_eq!(tick_label(0.2, 1.6), "0.2");
    assert_eq!(tick_label(-0.0, 0.16), "0.00");
    assert_eq!(tick_label(0.04, 0.16), "0.04");
    assert_eq!(tick_label(1500.0, 2000.0), "1500");
    assert_eq!(tick_label(2.5e-5, 1e-4), "2.5e-5");
}

#[test]
fn pose_outline_follows_the_sign_conventions() {
    let p = Pose {
        xi_m: 1.0,
        zeta_m: 2.0,
        theta_rad: 0.1,
        label: "A1".into(),
    };
    let o = Outline::new(&p, 0.5, 0.4).unwrap();
    // Plate tip ahead and below G (ζ down), along α + θ.
    let d = (o.plate[1].0 - 1.0, o.plate[1].1 - 2.0);
    assert!((d.1.atan2(d.0) - 0.6).abs() < 1e-12);
    assert!((d.0.hypot(d.1) - 0.4).abs() < 1e-12);
    // Body behind G along the axis: its rear is higher (smaller ζ) for θ > 0.
    assert!(o.body[0].0 < 1.0 && o.body[0].1 < 2.0);
}

#[test]
fn stage_figures_on_the_baseline() {
    let spec = mudpen_core::stage::StageSpec::paper_baseline();
    let run = mudpen_core::stage::run_stage(&spec).unwrap();
    let figs = stage_figures(
        &run,
        spec.plate.guiding_angle_rad,
        spec.constants.plate_length_m,
    )
    .unwrap();
    let names: Vec<&str> = figs.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "path.svg",
            "deflection.svg",
            "angular_velocity.svg",
            "speeds.svg",
            "resistances.svg",
            "pipe_torque.svg"
        ]
    );
    let expect: [&[&str]; 6] = [
        &[
            "ξ (m)",
            "ζ (m, down)",
            "\nA1\n",
            "\nA2\n",
            "\nA3\n",
            "\nA4\n",
            "α = 30.0°",
        ],
        &["t (s)", "θ (deg)"],
        &["t (s)", "q (deg/s)"],
        &["speed (m/s)", "v_ξ (horizontal)", "v_ζ (vertical, down)"],
        &["force (N)", "P1 plate face", "P5 rotational compaction"],
        &["M (N·m)"],
    ];
    for ((_, svg), texts) in figs.iter().zip(expect) {
        assert_valid_svg(svg, texts);
    }
    let empty = StageRun {
        trajectory: Vec::new(),
        ..run
    };
    let figs = stage_figures(&empty, 0.5, 0.4).unwrap();
    assert_eq!(figs.len(), 6);
    for (_, svg) in &figs {
        assert_valid_svg(svg, &[]);
    }
}

#[test]
fn unlabelled_overlays_get_numbered_legend_entries() {
    let s = [
        Series::new("", vec![(0.0, 0.0), (1.0, 1.0)]),
        Series::new("", vec![(0.0, 1.0), (1.0, 0.0)]),
    ];
    let svg = line_chart(&chart("Two", &s)).unwrap();
    assert_valid_svg(&svg, &["\nseries 1\n", "\nseries 2\n"]);
    let one = [Series::new("", vec![(0.0, 0.0), (1.0, 1.0)])];
    let svg = line_chart(&chart("One", &one)).unwrap();
    assert!(!svg.contains("series 1"));
}

#[test]
fn legend_avoids_the_curves() {
    // A rising line leaves the upper-left and lower-right corners free.
    let f = |label: &str| Frame {
        title: "t",
        x_label: "x",
        y_label: "y",
        invert_y: false,
        equal_aspect: false,
        pad_x: false,
        legend: vec![label.to_owned()],
        obstacles: vec![vec![(0.0, 0.0), (1.0, 1.0)]],
        size_px: SIZE_PX,
    };
    let r = Ranges {
        x: (0.0, 1.0),
        y: (0.0, 1.0),
    };
    let hits = corner_hits(&f("short"), &r, (600.0, 400.0), (120.0, 40.0));
    assert!(
        hits[0] > 0 && hits[1] == 0 && hits[2] == 0 && hits[3] > 0,
        "{hits:?}"
    );
    // With y inverted the same data falls (on screen) from upper left to lower right.
    let inv = Frame {
        invert_y: true,
        ..f("short")
    };
    let hits = corner_hits(&inv, &r, (600.0, 400.0), (120.0, 40.0));
    assert!(
        hits[0] == 0 && hits[1] > 0 && hits[2] > 0 && hits[3] == 0,
        "{hits:?}"
    );
}

/// The baseline's figures and the multi-case overlays (as the paper's Figs. 9 and 11) render as
/// valid SVG naming every case in the legend. With `MUDPEN_FIGURES_DIR` set they are also
/// written there for eyeballing:
/// `MUDPEN_FIGURES_DIR=/tmp/f cargo test -p mudpen --lib overlay_figures_name_every_case`.
#[test]
fn overlay_figures_name_every_case() {
    let dir = std::env::var_os("MUDPEN_FIGURES_DIR").map(std::path::PathBuf::from);
    let keep = |name: &str, svg: &str| {
        if let Some(dir) = &dir {
            std::fs::create_dir_all(dir).unwrap();
            std::fs::write(dir.join(name), svg).unwrap();
        }
    };
    let spec = mudpen_core::stage::StageSpec::paper_baseline();
    let run = mudpen_core::stage::run_stage(&spec).unwrap();
    for (name, svg) in stage_figures(
        &run,
        spec.plate.guiding_angle_rad,
        spec.constants.plate_length_m,
    )
    .unwrap()
    {
        assert_valid_svg(&svg, &[]);
        keep(&name, &svg);
    }
    // Multi-case overlays, as for the paper's Figs. 9 (paths) and 11 (deflection).
    let mut series = Vec::new();
    let mut cases = Vec::new();
    for f in [2500.0, 3000.0, 3500.0] {
        let spec = mudpen_core::stage::StageSpec {
            propulsion_n: f,
            ..spec.clone()
        };
        let run = mudpen_core::stage::run_stage(&spec).unwrap();
        let label = format!("F = {f} N");
        let traj = &run.trajectory;
        series.push(Series::new(
            label.clone(),
            traj.iter()
                .map(|s| (s.t_s, s.state.theta_rad.to_degrees()))
                .collect(),
        ));
        let last = traj.last().unwrap().state;
        cases.push(PathCase {
            label,
            path: traj
                .iter()
                .map(|s| (s.state.xi_m, s.state.zeta_m))
                .collect(),
            poses: vec![Pose {
                xi_m: last.xi_m,
                zeta_m: last.zeta_m,
                theta_rad: last.theta_rad,
                label: format!("{f} N"),
            }],
        });
    }
    let svg = line_chart(&LineChart {
        title: "Deflection under different propulsive forces",
        x_label: "t (s)",
        y_label: "θ (deg)",
        series: &series,
        invert_y: false,
        equal_aspect: false,
    })
    .unwrap();
    let cases_named = ["F = 2500 N", "F = 3000 N", "F = 3500 N"];
    assert_valid_svg(&svg, &cases_named);
    keep("overlay_deflection.svg", &svg);
    let alpha = spec.plate.guiding_angle_rad;
    let svg = path_with_poses(
        "Paths under different propulsive forces",
        &cases,
        alpha,
        0.4,
    );
    let svg = svg.unwrap();
    assert_valid_svg(&svg, &cases_named);
    keep("overlay_path.svg", &svg);
    let paths: Vec<Series> = cases
        .iter()
        .map(|c| Series::new(c.label.clone(), c.path.clone()))
        .collect();
    let svg = line_chart(&LineChart {
        title: "Path of G",
        x_label: "ξ (m)",
        y_label: "ζ (m, down)",
        series: &paths,
        invert_y: true,
        equal_aspect: true,
    })
    .unwrap();
    assert_valid_svg(&svg, &cases_named);
    keep("overlay_path_lines.svg", &svg);
}

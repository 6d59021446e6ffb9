//! The figures of one stage: the path of G with the bit outlined at chosen poses (the
//! paper's Fig. 5) and the standard set of time histories of a recorded stage.

use mudpen_core::stage::{Sample, StageRun};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::chart::DrawResult;
use super::chart::*;
use super::style::*;
use super::theme::*;

/// A bit pose for path figures: position of G and deflection θ (the plate's path angle below
/// horizontal, α + θ, follows from the guiding angle α).
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// Horizontal position ξ of G, m.
    pub xi_m: f64,
    /// Vertical position ζ of G, m, down positive.
    pub zeta_m: f64,
    /// Deflection θ, rad; positive turns the nose downward.
    pub theta_rad: f64,
    /// Text drawn next to the outline, e.g. `"A1"`.
    pub label: String,
}

/// One case of a path figure: the path of G and the poses to outline on it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PathCase {
    /// Legend text. An empty label gets no legend entry in a one-case figure and reads
    /// "case N" in a multi-case figure.
    pub label: String,
    /// (ξ, ζ) of G in m, ζ down; non-finite points are skipped and break the line.
    pub path: Vec<(f64, f64)>,
    /// Poses to outline; poses with a non-finite field are skipped.
    pub poses: Vec<Pose>,
}

/// The path of G in the ξ-ζ plane (ζ down, axes in m, equal aspect) with the bit's outline at
/// each pose, like the paper's Fig. 5.
///
/// At each pose the bit body is drawn as a slender rectangle, 2.5 L long and 0.25 L wide, along
/// the bit axis (cos θ, sin θ) behind G, and the guiding plate as a segment of length L from G
/// along its trace (cos(α + θ), sin(α + θ)), α being the guiding angle (docs/model.md §1; the plate
/// starts at G with its centroid L/2 ahead, as the P1·L/2 lever of the moment balance implies).
/// The pose label is written beyond the plate tip, pushed further out along the plate when it
/// would overlap another label, and kept inside the plot. Cases are overlaid in palette
/// colours, with a legend when there is more than one case or a label is non-empty.
///
/// Errors: [`PlotError::InvalidParameter`] unless α is finite and L is finite and > 0.
pub fn path_with_poses(
    title: &str,
    cases: &[PathCase],
    guiding_angle_rad: f64,
    plate_length_m: f64,
) -> Result<String, PlotError> {
    if !guiding_angle_rad.is_finite() {
        return Err(PlotError::InvalidParameter {
            figure: title.to_owned(),
            name: "guiding_angle_rad",
            value: guiding_angle_rad,
            expected: "a finite angle",
        });
    }
    if !(plate_length_m.is_finite() && plate_length_m > 0.0) {
        return Err(PlotError::InvalidParameter {
            figure: title.to_owned(),
            name: "plate_length_m",
            value: plate_length_m,
            expected: "a finite length > 0 m",
        });
    }
    let labels = legend_labels(cases.iter().map(|c| c.label.as_str()), "case");
    let n = cases.len();
    let outlines: Vec<Vec<Outline>> = cases
        .iter()
        .map(|c| {
            c.poses
                .iter()
                .filter_map(|p| Outline::new(p, guiding_angle_rad, plate_length_m))
                .collect()
        })
        .collect();
    let mut bounds = Bounds::default();
    let mut obstacles = Vec::new();
    for (case, outs) in cases.iter().zip(&outlines) {
        bounds.extend(case.path.iter().copied());
        obstacles.push(case.path.clone());
        for o in outs {
            bounds.extend(o.ring());
            bounds.extend([o.plate[1], o.label_at]);
            obstacles.push(o.ring().to_vec());
            obstacles.push(vec![o.plate[0], o.plate[1], o.label_at]);
        }
    }
    let paths: Vec<&[(f64, f64)]> = cases.iter().map(|c| c.path.as_slice()).collect();
    let labels = with_overlap_notes(labels, &paths, &bounds);
    let frame = Frame {
        title,
        x_label: "ξ (m)",
        y_label: "ζ (m, down)",
        invert_y: true,
        equal_aspect: true,
        pad_x: true,
        legend: labels.iter().filter(|l| !l.is_empty()).cloned().collect(),
        obstacles,
        size_px: SIZE_PX,
    };
    render(&frame, bounds, |ctx| {
        for (i, outs) in outlines.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            for o in outs {
                let body = o.ring();
                ctx.draw_series(std::iter::once(Polygon::new(
                    body[..4].to_vec(),
                    colour.mix(0.10).filled(),
                )))?;
                ctx.draw_series(std::iter::once(PathElement::new(
                    body.to_vec(),
                    colour.stroke_width(1),
                )))?;
                ctx.draw_series(std::iter::once(PathElement::new(
                    o.plate.to_vec(),
                    PLATE_COLOUR.stroke_width(3),
                )))?;
            }
        }
        for (i, (case, label)) in cases.iter().zip(&labels).enumerate() {
            draw_polyline(
                ctx,
                &case.path,
                label,
                PALETTE[i % PALETTE.len()],
                SeriesStyle::of(i, n),
            )?;
        }
        for (i, outs) in outlines.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            ctx.draw_series(outs.iter().map(|o| Circle::new(o.g, 3, colour.filled())))?;
        }
        draw_pose_labels(ctx, &outlines)
    })
}

/// The standard figures of one recorded stage, as `(file name, svg)` pairs, in this order:
/// - `path.svg`: [`path_with_poses`] with 4 poses evenly spread in time, labelled A1..A4
///   (the paper's Fig. 5);
/// - `deflection.svg`: θ in degrees against t;
/// - `angular_velocity.svg`: q in deg/s against t;
/// - `speeds.svg`: v_ξ and v_ζ in m/s against t;
/// - `resistances.svg`: P1..P5 in N against t;
/// - `pipe_torque.svg`: M in N·m against t.
///
/// An empty trajectory gives empty (but valid) figures. Errors as [`path_with_poses`].
pub fn stage_figures(
    run: &StageRun,
    guiding_angle_rad: f64,
    plate_length_m: f64,
) -> Result<Vec<(String, String)>, PlotError> {
    let traj = &run.trajectory;
    let path_case = PathCase {
        label: String::new(),
        path: traj
            .iter()
            .map(|s| (s.state.xi_m, s.state.zeta_m))
            .collect(),
        poses: poses_at_times(traj, &even_times(traj, 4)),
    };
    let path_title = if guiding_angle_rad.is_finite() {
        format!(
            "Guiding motion of the bit (α = {:.1}°)",
            guiding_angle_rad.to_degrees()
        )
    } else {
        "Guiding motion of the bit".to_owned()
    };
    let path = path_with_poses(&path_title, &[path_case], guiding_angle_rad, plate_length_m)?;

    let series = |label: &str, f: fn(&Sample) -> f64| Series {
        label: label.to_owned(),
        points: traj.iter().map(|s| (s.t_s, f(s))).collect(),
    };
    let time_chart = |title: &str, y_label: &str, series: &[Series]| {
        line_chart(&LineChart {
            title,
            x_label: "t (s)",
            y_label,
            series,
            invert_y: false,
            equal_aspect: false,
        })
    };
    let deflection = time_chart(
        "Deflection of the bit",
        "θ (deg)",
        &[series("", |s| s.state.theta_rad.to_degrees())],
    )?;
    let angular_velocity = time_chart(
        "Angular velocity of the bit",
        "q (deg/s)",
        &[series("", |s| s.state.q_rad_s.to_degrees())],
    )?;
    let speeds = time_chart(
        "Speed of the bit",
        "speed (m/s)",
        &[
            series("v_ξ (horizontal)", |s| s.v_xi_m_s),
            series("v_ζ (vertical, down)", |s| s.v_zeta_m_s),
        ],
    )?;
    let resistances = time_chart(
        "Soil resistances",
        "force (N)",
        &[
            series("P1 plate face", |s| s.forces.p1_n),
            series("P2 blade friction", |s| s.forces.p2_n),
            series("P3 blade edge", |s| s.forces.p3_n),
            series("P4 translational compaction", |s| s.forces.p4_n),
            series("P5 rotational compaction", |s| s.forces.p5_n),
        ],
    )?;
    let pipe_torque = time_chart(
        "Drill-pipe torque",
        "M (N·m)",
        &[series("", |s| s.pipe_torque_n_m)],
    )?;
    Ok(vec![
        ("path.svg".to_owned(), path),
        ("deflection.svg".to_owned(), deflection),
        ("angular_velocity.svg".to_owned(), angular_velocity),
        ("speeds.svg".to_owned(), speeds),
        ("resistances.svg".to_owned(), resistances),
        ("pipe_torque.svg".to_owned(), pipe_torque),
    ])
}

/// `n` times evenly spaced from the first to the last finite sample time.
pub(crate) fn even_times(traj: &[Sample], n: usize) -> Vec<f64> {
    let mut finite = traj.iter().map(|s| s.t_s).filter(|t| t.is_finite());
    let Some(t0) = finite.next() else {
        return Vec::new();
    };
    let t1 = finite.next_back().unwrap_or(t0);
    (0..n)
        .map(|k| {
            if n > 1 {
                t0 + (t1 - t0) * k as f64 / (n - 1) as f64
            } else {
                t0
            }
        })
        .collect()
}

/// The bit drawn at the sample nearest to each of `times` (finite sample times only, each
/// sample once), labelled A1, A2, ... in order.
pub(crate) fn poses_at_times(traj: &[Sample], times: &[f64]) -> Vec<Pose> {
    let mut picked: Vec<usize> = Vec::with_capacity(times.len());
    for &t in times {
        let nearest = (0..traj.len())
            .filter(|&i| traj[i].t_s.is_finite())
            .min_by(|&a, &b| (traj[a].t_s - t).abs().total_cmp(&(traj[b].t_s - t).abs()));
        if let Some(i) = nearest {
            if !picked.contains(&i) {
                picked.push(i);
            }
        }
    }
    picked
        .into_iter()
        .enumerate()
        .map(|(k, i)| Pose {
            xi_m: traj[i].state.xi_m,
            zeta_m: traj[i].state.zeta_m,
            theta_rad: traj[i].state.theta_rad,
            label: format!("A{}", k + 1),
        })
        .collect()
}

/// The drawn geometry of one pose, in (ξ, ζ) data coordinates.
pub(crate) struct Outline {
    /// G.
    pub(super) g: (f64, f64),
    /// Body corners: rear-upper, front-upper, front-lower, rear-lower ("upper" for θ = 0).
    pub(super) body: [(f64, f64); 4],
    /// Plate trace from G to its tip.
    pub(super) plate: [(f64, f64); 2],
    pub(super) label: String,
    /// A little beyond the plate tip: room kept in the axis range for the label.
    pub(super) label_at: (f64, f64),
}

impl Outline {
    /// `None` when the pose has a non-finite field.
    pub(super) fn new(p: &Pose, alpha: f64, plate_length: f64) -> Option<Self> {
        if !(p.xi_m.is_finite() && p.zeta_m.is_finite() && p.theta_rad.is_finite()) {
            return None;
        }
        let g = (p.xi_m, p.zeta_m);
        let (s, c) = p.theta_rad.sin_cos();
        let at =
            |along: f64, across: f64| (g.0 + along * c - across * s, g.1 + along * s + across * c);
        let len = BODY_LENGTH_PER_PLATE * plate_length;
        let half_w = 0.5 * BODY_WIDTH_PER_PLATE * plate_length;
        let body = [
            at(-len, -half_w),
            at(0.0, -half_w),
            at(0.0, half_w),
            at(-len, half_w),
        ];
        let (ps, pc) = (alpha + p.theta_rad).sin_cos();
        let tip = (g.0 + plate_length * pc, g.1 + plate_length * ps);
        let gap = 0.1 * plate_length;
        Some(Self {
            g,
            body,
            plate: [g, tip],
            label: p.label.clone(),
            label_at: (tip.0 + gap * pc, tip.1 + gap * ps),
        })
    }

    /// The body outline, closed.
    pub(super) fn ring(&self) -> [(f64, f64); 5] {
        let b = self.body;
        [b[0], b[1], b[2], b[3], b[0]]
    }
}

/// Draws the pose labels just beyond the plate tips, along the plate trace. A label that would
/// overlap one already placed is pushed further out (with a thin leader line to its tip), and
/// every label is kept inside the plotting area.
pub(crate) fn draw_pose_labels(ctx: &mut Ctx<'_, '_>, outlines: &[Vec<Outline>]) -> DrawResult {
    const GAP_PX: f64 = 4.0;
    let area = ctx.plotting_area().strip_coord_spec();
    let base = area.get_base_pixel();
    let (w, h) = area.dim_in_pixel();
    let (w, h) = (f64::from(w), f64::from(h));
    let font_px = POSE_LABEL_SIZE / 1.24;
    let half_h = 0.5 * font_px + 1.0;
    let mut placed: Vec<(f64, f64, f64)> = Vec::new(); // centre x, centre y, half width, px
    for (i, outs) in outlines.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        let style = TextStyle::from((FONT, POSE_LABEL_SIZE).into_font())
            .color(&colour)
            .pos(Pos::new(HPos::Center, VPos::Center));
        for o in outs.iter().filter(|o| !o.label.is_empty()) {
            let px = |p: (f64, f64)| {
                let (x, y) = ctx.backend_coord(&p);
                (f64::from(x - base.0), f64::from(y - base.1))
            };
            let (root, tip) = (px(o.plate[0]), px(o.plate[1]));
            let (dx, dy) = (tip.0 - root.0, tip.1 - root.1);
            let norm = dx.hypot(dy);
            let dir = if norm > 0.5 {
                (dx / norm, dy / norm)
            } else {
                (0.0, 1.0)
            };
            let half_w = 0.35 * font_px * o.label.chars().count() as f64 + 2.0;
            // Distance from the label centre to its box edge along `dir`.
            let to_edge = (half_w / dir.0.abs().max(1e-9)).min(half_h / dir.1.abs().max(1e-9));
            let along = |d: f64| (tip.0 + d * dir.0, tip.1 + d * dir.1);
            let inside = |(x, y): (f64, f64)| {
                (
                    x.clamp(half_w + 2.0, (w - half_w - 2.0).max(half_w + 2.0)),
                    y.clamp(half_h + 2.0, (h - half_h - 2.0).max(half_h + 2.0)),
                )
            };
            let clashes = |(x, y): (f64, f64)| {
                placed.iter().any(|&(px, py, pw)| {
                    (x - px).abs() < half_w + pw && (y - py).abs() < 2.0 * half_h
                })
            };
            let mut d = to_edge + GAP_PX;
            let mut at = inside(along(d));
            for _ in 0..60 {
                if !clashes(at) {
                    break;
                }
                d += 3.0;
                at = inside(along(d));
            }
            placed.push((at.0, at.1, half_w));
            if d > to_edge + GAP_PX {
                let end = (at.0 - to_edge * dir.0, at.1 - to_edge * dir.1);
                area.draw(&PathElement::new(
                    vec![
                        (tip.0.round() as i32, tip.1.round() as i32),
                        (end.0.round() as i32, end.1.round() as i32),
                    ],
                    colour.mix(0.6).stroke_width(1),
                ))?;
            }
            // A translucent white backing keeps the label legible over outlines.
            let corner = |sx: f64, sy: f64| {
                (
                    (at.0 + sx * (half_w - 1.0)).round() as i32,
                    (at.1 + sy * half_h).round() as i32,
                )
            };
            area.draw(&Rectangle::new(
                [corner(-1.0, -1.0), corner(1.0, 1.0)],
                WHITE.mix(0.75).filled(),
            ))?;
            area.draw_text(&o.label, &style, (at.0.round() as i32, at.1.round() as i32))?;
        }
    }
    Ok(())
}

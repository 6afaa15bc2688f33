//! Pictures of policy sweeps: closed-loop trajectories around the critical
//! start in the plane (the paper's Fig. 4g/h), the action at t = 0 against
//! the start coordinate with each start coloured by its outcome (Fig. 4c/d),
//! and training curves (Fig. 4e/f).

use super::{GOAL, INIT, OBSTACLE, RenderError, draw_err, outlines};
use crate::falsify::Outcome;
use crate::geometry::Pt;
use crate::rl::train::{TraceStep, mode_changes};
use crate::spec::Problem;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

/// One policy's part of a sweep picture.
pub struct PolicyView<'a> {
    pub name: &'a str,
    pub sweep: &'a [Outcome],
    /// (label, positions, safe and reached) of a few closed-loop rollouts.
    pub trajectories: Vec<(String, Vec<Pt>, bool)>,
}

const COLORS: [RGBColor; 4] = [
    RGBColor(33, 102, 172),
    RGBColor(230, 120, 20),
    RGBColor(120, 60, 160),
    RGBColor(27, 158, 119),
];
const FAIL: RGBColor = RGBColor(215, 48, 39);

/// Draws with the backend the file extension names.
macro_rules! with_backend {
    ($path:expr, $size:expr, $body:ident ( $($arg:expr),* )) => {{
        super::register_font();
        let path: &Path = $path;
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("svg") => {
                let root = SVGBackend::new(path, $size).into_drawing_area();
                $body($($arg,)* &root)?;
                root.present().map_err(draw_err)
            }
            Some("png") => {
                let root = BitMapBackend::new(path, $size).into_drawing_area();
                $body($($arg,)* &root)?;
                root.present().map_err(draw_err)
            }
            other => Err(RenderError::Format(other.unwrap_or("").to_string())),
        }
    }};
}

/// Trajectories in the plane (top) and action at t = 0 against the start's
/// position along the swept piece (bottom).
pub fn sweep_picture(p: &Problem, views: &[PolicyView], path: &Path) -> Result<(), RenderError> {
    with_backend!(path, (1100, 900), sweep_body(p, views))
}

fn sweep_body<DB: DrawingBackend>(
    p: &Problem,
    views: &[PolicyView],
    root: &DrawingArea<DB, Shift>,
) -> Result<(), RenderError> {
    root.fill(&WHITE).map_err(draw_err)?;
    let (top, bottom) = root.split_vertically(520);
    plane(p, views, &top)?;
    actions(p, views, &bottom)
}

type Plane<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The obstacles (filled), X_init and X_goal (outlined) on a chart of the plane.
fn scene<DB: DrawingBackend>(chart: &mut Plane<'_, DB>, p: &Problem) -> Result<(), RenderError> {
    for o in &p.obstacles {
        for (pts, filled) in outlines(&o.shape) {
            let poly: Vec<(f64, f64)> = pts.iter().map(|q| (q[0], q[1])).collect();
            if filled {
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        poly,
                        OBSTACLE.mix(0.5).filled(),
                    )))
                    .map_err(draw_err)?;
            } else {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        poly,
                        OBSTACLE.stroke_width(2),
                    )))
                    .map_err(draw_err)?;
            }
        }
    }
    for (shape, color) in [(&p.init, INIT), (&p.goal, GOAL)] {
        for (pts, _) in outlines(shape) {
            let poly: Vec<(f64, f64)> = pts.iter().map(|q| (q[0], q[1])).collect();
            chart
                .draw_series(std::iter::once(PathElement::new(
                    poly,
                    color.stroke_width(3),
                )))
                .map_err(draw_err)?;
        }
    }
    Ok(())
}

/// The scene with a trajectory (`trail`, ending at the robot's position)
/// as RGB pixels, `w` x `h`, rows top to bottom: the `rgb_array` frame of
/// the Gymnasium environments.
pub fn scene_rgb(p: &Problem, trail: &[Pt], w: u32, h: u32) -> Result<Vec<u8>, RenderError> {
    crate::render::register_font();
    let mut buf = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let b = p.bounds;
        let mut chart = ChartBuilder::on(&root)
            .margin(8)
            .build_cartesian_2d(b.lo[0]..b.hi[0], b.lo[1]..b.hi[1])
            .map_err(draw_err)?;
        scene(&mut chart, p)?;
        let line: Vec<(f64, f64)> = trail.iter().map(|q| (q[0], q[1])).collect();
        chart
            .draw_series(std::iter::once(PathElement::new(
                line,
                COLORS[0].stroke_width(2),
            )))
            .map_err(draw_err)?;
        if let Some(q) = trail.last() {
            chart
                .draw_series(std::iter::once(Circle::new(
                    (q[0], q[1]),
                    5,
                    COLORS[0].filled(),
                )))
                .map_err(draw_err)?;
        }
        root.present().map_err(draw_err)?;
    }
    Ok(buf)
}

/// A chart of the plane box with its axes, captioned (text, font size),
/// and the scene drawn on it.
fn plane_chart<'a, DB: DrawingBackend>(
    p: &Problem,
    area: &'a DrawingArea<DB, Shift>,
    caption: (&str, u32),
) -> Result<Plane<'a, DB>, RenderError> {
    let b = p.bounds;
    let mut chart = ChartBuilder::on(area)
        .caption(caption.0, ("sans-serif", caption.1))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(b.lo[0]..b.hi[0], b.lo[1]..b.hi[1])
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc(p.axes[0].as_str())
        .y_desc(p.axes[1].as_str())
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(draw_err)?;
    scene(&mut chart, p)?;
    Ok(chart)
}

fn plane<DB: DrawingBackend>(
    p: &Problem,
    views: &[PolicyView],
    area: &DrawingArea<DB, Shift>,
) -> Result<(), RenderError> {
    let mut chart = plane_chart(
        p,
        area,
        ("closed-loop trajectories around the critical start", 18),
    )?;
    for (i, v) in views.iter().enumerate() {
        let c = COLORS[i % COLORS.len()];
        for (j, (label, pts, ok)) in v.trajectories.iter().enumerate() {
            let style = if *ok {
                c.stroke_width(2)
            } else {
                FAIL.stroke_width(3)
            };
            let s = chart
                .draw_series(LineSeries::new(pts.iter().map(|q| (q[0], q[1])), style))
                .map_err(draw_err)?;
            if j == 0 || !ok {
                let name = format!("{}: {label}{}", v.name, if *ok { "" } else { " (fails)" });
                let col = if *ok { c } else { FAIL };
                s.label(name).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(3))
                });
            }
        }
    }
    super::legend(&mut chart)
}

/// The start coordinate to plot against: the one axis along which the
/// swept starts vary when the other is constant (a straight X_init such as
/// Bypass's y0 segment), else the fraction of the piece.
fn start_axis(p: &Problem, views: &[PolicyView]) -> (String, Option<usize>, (f64, f64)) {
    let starts: Vec<Pt> = views
        .iter()
        .flat_map(|v| v.sweep.iter().map(|o| o.start))
        .collect();
    for axis in 0..2 {
        let other = 1 - axis;
        let fixed = starts
            .iter()
            .all(|q| (q[other] - starts[0][other]).abs() <= 1e-9 * (1.0 + q[other].abs()));
        let (lo, hi) = starts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
                (a.min(q[axis]), b.max(q[axis]))
            });
        if !starts.is_empty() && fixed && hi > lo {
            return (format!("start {}", p.axes[axis]), Some(axis), (lo, hi));
        }
    }
    (
        "start: fraction of the swept piece of X_init".into(),
        None,
        (0.0, 1.0),
    )
}

/// The action component to plot. With `[dynamics]` the first: the lateral
/// control (the vehicle's steering; point-mass ignores the second there).
/// Without, the one that changes most along the sweeps (the first on a
/// tie): on the ring the first is full throttle toward the goal from every
/// start and the second carries the choice of side.
fn telling_component(p: &Problem, views: &[PolicyView]) -> usize {
    if p.dynamics.is_some() {
        return 0;
    }
    let range = |k: usize| {
        let (lo, hi) = views
            .iter()
            .flat_map(|v| v.sweep.iter().map(move |o| o.action0[k]))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            });
        if hi >= lo { hi - lo } else { 0.0 }
    };
    if range(1) > range(0) { 1 } else { 0 }
}

fn actions<DB: DrawingBackend>(
    p: &Problem,
    views: &[PolicyView],
    area: &DrawingArea<DB, Shift>,
) -> Result<(), RenderError> {
    let (xdesc, axis, (xlo, xhi)) = start_axis(p, views);
    let xof = move |o: &Outcome| axis.map_or(o.s, |a| o.start[a]);
    let k = telling_component(p, views);
    let caption = format!(
        "action at t = 0 ({} component) against the start; red: violates or misses the goal",
        ["first", "second"][k]
    );
    let ydesc = format!("action[{k}] in [-1, 1]");
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(xlo..xhi, -1.05..1.05)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc(xdesc.as_str())
        .y_desc(ydesc.as_str())
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(draw_err)?;
    for (i, v) in views.iter().enumerate() {
        let c = COLORS[i % COLORS.len()];
        chart
            .draw_series(LineSeries::new(
                v.sweep.iter().map(|o| (xof(o), o.action0[k])),
                c.stroke_width(2),
            ))
            .map_err(draw_err)?
            .label(v.name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3)));
        chart
            .draw_series(
                v.sweep
                    .iter()
                    .filter(|o| !o.ok())
                    .map(|o| Circle::new((xof(o), o.action0[k]), 3, FAIL.filled())),
            )
            .map_err(draw_err)?;
    }
    super::legend(&mut chart)
}

/// One closed-loop trajectory of a mixture policy from `start`, drawn
/// piece by piece in the colour of the mode that chose each step's action:
/// the plane (top) with a black dot where the gate changes mode and a red
/// cross where a constraint is violated, and h against time (bottom) with
/// the mode changes as vertical lines. The picture of `confirm`'s
/// `switch-fails` finding.
pub fn gate_picture(
    p: &Problem,
    start: Pt,
    steps: &[TraceStep],
    title: &str,
    path: &Path,
) -> Result<(), RenderError> {
    with_backend!(path, (1000, 860), gate_body(p, start, steps, title))
}

/// Gate changes listed in a gate picture's legend; the rest are counted.
const LISTED_CHANGES: usize = 8;

fn gate_body<DB: DrawingBackend>(
    p: &Problem,
    start: Pt,
    steps: &[TraceStep],
    title: &str,
    root: &DrawingArea<DB, Shift>,
) -> Result<(), RenderError> {
    root.fill(&WHITE).map_err(draw_err)?;
    let (top, bottom) = root.split_vertically(540);
    let mut chart = plane_chart(p, &top, (title, 16))?;
    let mut from = start;
    for st in steps {
        let c = COLORS[st.mode % COLORS.len()];
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(from[0], from[1]), (st.position[0], st.position[1])],
                c.stroke_width(3),
            )))
            .map_err(draw_err)?;
        from = st.position;
    }
    let modes: std::collections::BTreeSet<usize> = steps.iter().map(|s| s.mode).collect();
    for m in modes {
        let c = COLORS[m % COLORS.len()];
        chart
            .draw_series(std::iter::once(PathElement::new(vec![], c.stroke_width(3))))
            .map_err(draw_err)?
            .label(format!("mode {m}"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3)));
    }
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(start[0], start[1]), (start[0], start[1])],
            BLACK.stroke_width(6),
        )))
        .map_err(draw_err)?
        .label(format!("start ({:.4}, {:.4})", start[0], start[1]))
        .legend(|(x, y)| Rectangle::new([(x + 6, y - 3), (x + 12, y + 3)], BLACK.filled()));
    let changes: Vec<_> = mode_changes(steps).collect();
    for (i, &(t, q, was, now)) in changes.iter().enumerate() {
        let n = i + 1;
        let dot = chart
            .draw_series(std::iter::once(
                EmptyElement::at((q[0], q[1]))
                    + Circle::new((0, 0), 5, BLACK.filled())
                    + Text::new(format!("{n}"), (6, -16), ("sans-serif", 12)),
            ))
            .map_err(draw_err)?;
        if i < LISTED_CHANGES {
            dot.label(format!("{n}: t = {t:.2} s: mode {was} -> {now}"))
                .legend(|(x, y)| Circle::new((x + 9, y), 4, BLACK.filled()));
        }
    }
    if changes.len() > LISTED_CHANGES {
        chart
            .draw_series(std::iter::once(PathElement::new(vec![], BLACK)))
            .map_err(draw_err)?
            .label(format!(
                "and {} more gate changes",
                changes.len() - LISTED_CHANGES
            ))
            .legend(|(x, y)| PathElement::new(vec![(x, y)], BLACK));
    }
    chart
        .draw_series(
            steps
                .iter()
                .filter(|s| s.h > 0.0)
                .map(|s| Cross::new((s.position[0], s.position[1]), 6, FAIL.stroke_width(2))),
        )
        .map_err(draw_err)?;
    super::legend(&mut chart)?;
    // h against time
    let tmax = steps.last().map_or(1.0, |s| s.t).max(1e-9);
    let (hlo, hhi) = steps
        .iter()
        .fold((0.0f64, 0.0f64), |(a, b), s| (a.min(s.h), b.max(s.h)));
    let pad = 0.05 * (hhi - hlo).max(1e-3);
    let mut chart = ChartBuilder::on(&bottom)
        .caption(
            "constraint value h along the trajectory (> 0 violates); vertical lines: mode changes",
            ("sans-serif", 15),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..tmax, (hlo - pad)..(hhi + pad))
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc("h")
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(draw_err)?;
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(0.0, 0.0), (tmax, 0.0)],
            FAIL.stroke_width(1),
        )))
        .map_err(draw_err)?;
    for &(t, ..) in &changes {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(t, hlo - pad), (t, hhi + pad)],
                BLACK.stroke_width(1),
            )))
            .map_err(draw_err)?;
    }
    chart
        .draw_series(steps.windows(2).map(|w| {
            PathElement::new(
                vec![(w[0].t, w[0].h), (w[1].t, w[1].h)],
                COLORS[w[1].mode % COLORS.len()].stroke_width(2),
            )
        }))
        .map_err(draw_err)?;
    Ok(())
}

/// Evaluation return and worst constraint value against the iteration, one
/// line per run: (name, rows of (iteration, mean return, worst h)).
pub fn training_picture(runs: &[(String, Vec<[f64; 3]>)], path: &Path) -> Result<(), RenderError> {
    with_backend!(path, (900, 660), training_body(runs))
}

fn training_body<DB: DrawingBackend>(
    runs: &[(String, Vec<[f64; 3]>)],
    root: &DrawingArea<DB, Shift>,
) -> Result<(), RenderError> {
    root.fill(&WHITE).map_err(draw_err)?;
    let (top, bottom) = root.split_vertically(330);
    curve(runs, &top, 1, "evaluation return")?;
    curve(runs, &bottom, 2, "worst constraint value h (> 0 violates)")
}

fn curve<DB: DrawingBackend>(
    runs: &[(String, Vec<[f64; 3]>)],
    area: &DrawingArea<DB, Shift>,
    col: usize,
    title: &str,
) -> Result<(), RenderError> {
    let xs = runs.iter().flat_map(|r| r.1.iter().map(|x| x[0]));
    let xmax = xs.fold(1.0f64, f64::max);
    let ys: Vec<f64> = runs
        .iter()
        .flat_map(|r| r.1.iter().map(|x| x[col]))
        .collect();
    let (ymin, ymax) = ys
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &y| {
            (a.min(y), b.max(y))
        });
    let (ymin, ymax) = if ymin.is_finite() && ymax > ymin {
        (ymin, ymax)
    } else {
        (-1.0, 1.0)
    };
    let pad = 0.05 * (ymax - ymin);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(32)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..xmax, (ymin - pad)..(ymax + pad))
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc("iteration")
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(draw_err)?;
    for (i, (name, rows)) in runs.iter().enumerate() {
        let c = COLORS[i % COLORS.len()];
        chart
            .draw_series(LineSeries::new(
                rows.iter().map(|r| (r[0], r[col])),
                c.stroke_width(2),
            ))
            .map_err(draw_err)?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3)));
    }
    super::legend(&mut chart)
}

/// What a `prove` picture shows: X_init's pieces by status (parameter
/// interval, 0 proven, 1 fails, 2 undecided) and the reach tubes (boxes of
/// every step's positions) of a few pieces, each labelled and marked proven
/// or not.
pub struct ProofView {
    pub init: (Pt, Pt),
    pub pieces: Vec<([f64; 2], u8)>,
    /// A rectangle X_init's pieces as boxes of starts, with their status
    /// (then `init` is the rectangle's corners and `pieces` unused).
    pub boxes: Option<Vec<(crate::geometry::Aabb, u8)>>,
    /// Each piece of a curve X_init from its first start to its last, with
    /// its status (drawn on the plane).
    pub paths: Vec<(Pt, Pt, u8)>,
    pub tubes: Vec<(String, Vec<crate::geometry::Aabb>, bool)>,
    pub caption: String,
}

const PROVEN: RGBColor = RGBColor(27, 158, 119);
const UNDECIDED: RGBColor = RGBColor(240, 180, 40);

/// The plane with the tubes over the obstacles and X_init coloured by its
/// pieces (top), and X_init's parameter as two bars, all of it and a zoom
/// on what is not proven (bottom).
pub fn proof_picture(p: &Problem, v: &ProofView, path: &Path) -> Result<(), RenderError> {
    with_backend!(path, (1100, 860), proof_body(p, v))
}

fn status_color(st: u8) -> RGBColor {
    match st {
        0 => PROVEN,
        1 => FAIL,
        _ => UNDECIDED,
    }
}

fn proof_body<DB: DrawingBackend>(
    p: &Problem,
    v: &ProofView,
    root: &DrawingArea<DB, Shift>,
) -> Result<(), RenderError> {
    root.fill(&WHITE).map_err(draw_err)?;
    let (top, bottom) = root.split_vertically(600);
    let mut chart = plane_chart(p, &top, (&v.caption, 17))?;
    for (i, (label, tube, ok)) in v.tubes.iter().enumerate() {
        let c = if *ok { COLORS[i % COLORS.len()] } else { FAIL };
        let boxes: Vec<Rectangle<(f64, f64)>> = tube
            .iter()
            .filter(|b| b.is_finite())
            .map(|b| {
                Rectangle::new(
                    [(b.lo[0], b.lo[1]), (b.hi[0], b.hi[1])],
                    c.mix(0.35).filled(),
                )
            })
            .collect();
        chart.draw_series(boxes).map_err(draw_err)?;
        // the boxes of a small piece are thinner than a pixel: its centre
        // line shows where the tube runs
        let centres = tube.iter().filter(|b| b.is_finite()).map(|b| {
            let m = b.center();
            (m[0], m[1])
        });
        let s = chart
            .draw_series(LineSeries::new(centres, c.stroke_width(2)))
            .map_err(draw_err)?;
        let name = format!("{label}{}", if *ok { " (proven)" } else { " (not proven)" });
        s.label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3)));
    }
    let (a, b) = v.init;
    if let Some(boxes) = &v.boxes {
        let filled = |bs: &[(crate::geometry::Aabb, u8)]| -> Vec<Rectangle<(f64, f64)>> {
            bs.iter()
                .map(|(bx, st)| {
                    Rectangle::new(
                        [(bx.lo[0], bx.lo[1]), (bx.hi[0], bx.hi[1])],
                        status_color(*st).filled(),
                    )
                })
                .collect()
        };
        chart.draw_series(filled(boxes)).map_err(draw_err)?;
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(draw_err)?;
        // the rectangle itself, its boxes at full size
        let mut zoom = ChartBuilder::on(&bottom)
            .caption(
                "X_init's boxes: proven (green), fails (red), undecided (amber)",
                ("sans-serif", 15),
            )
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(48)
            .build_cartesian_2d(a[0]..b[0], a[1]..b[1])
            .map_err(draw_err)?;
        zoom.configure_mesh()
            .x_desc(p.axes[0].as_str())
            .y_desc(p.axes[1].as_str())
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(draw_err)?;
        zoom.draw_series(filled(boxes)).map_err(draw_err)?;
        return Ok(());
    }
    for (p0, p1, st) in &v.paths {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(p0[0], p0[1]), (p1[0], p1[1])],
                status_color(*st).stroke_width(6),
            )))
            .map_err(draw_err)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(draw_err)?;
    // the bars: all of X_init, and a zoom on the pieces not proven
    let (full, zoom) = bottom.split_vertically(130);
    bar(
        &full,
        &v.pieces,
        (0.0, 1.0),
        "X_init: proven (green), fails (red), undecided (amber)",
    )?;
    let open: Vec<&([f64; 2], u8)> = v.pieces.iter().filter(|x| x.1 != 0).collect();
    if let (Some(lo), Some(hi)) = (
        open.iter().map(|x| x.0[0]).reduce(f64::min),
        open.iter().map(|x| x.0[1]).reduce(f64::max),
    ) {
        let pad = (hi - lo).max(1e-9) * 0.5;
        let range = ((lo - pad).max(0.0), (hi + pad).min(1.0));
        bar(
            &zoom,
            &v.pieces,
            range,
            &format!(
                "zoom on what is not proven: s in [{:.6}, {:.6}]",
                range.0, range.1
            ),
        )?;
    }
    Ok(())
}

fn bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pieces: &[([f64; 2], u8)],
    range: (f64, f64),
    caption: &str,
) -> Result<(), RenderError> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 15))
        .margin(12)
        .x_label_area_size(30)
        .build_cartesian_2d(range.0..range.1, 0.0..1.0)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .disable_y_axis()
        .x_desc("s along X_init")
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(draw_err)?;
    let rects: Vec<Rectangle<(f64, f64)>> = pieces
        .iter()
        .filter(|(sp, _)| sp[1] >= range.0 && sp[0] <= range.1)
        .map(|(sp, st)| {
            Rectangle::new(
                [(sp[0].max(range.0), 0.1), (sp[1].min(range.1), 0.9)],
                status_color(*st).filled(),
            )
        })
        .collect();
    chart.draw_series(rects).map_err(draw_err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(s: f64, action0: [f64; 2]) -> Outcome {
        Outcome {
            s,
            start: [0.0, s],
            safe: true,
            reached_goal: true,
            worst_h: -1.0,
            ret: 0.0,
            class: String::new(),
            angles: vec![],
            first_mode: 0,
            action0,
            envelope_exceeded: 0.0,
        }
    }

    fn spec(name: &str) -> Problem {
        crate::spec::load(
            std::path::Path::new(&format!("specs/{name}.toml")),
            &Default::default(),
        )
        .expect("spec")
    }

    #[test]
    fn the_plotted_action_component_is_the_one_that_changes() {
        let (ring_spec, pillar) = (spec("ring"), spec("pillar-point"));
        // ring-like: full throttle on the first, the side on the second
        let ring = [outcome(0.0, [0.99, -0.8]), outcome(1.0, [0.98, 0.7])];
        let views = [PolicyView {
            name: "mupo",
            sweep: &ring,
            trajectories: vec![],
        }];
        assert_eq!(telling_component(&ring_spec, &views), 1);
        // with [dynamics] the first is the lateral control, whatever the
        // (unused or throttle) second does
        assert_eq!(telling_component(&pillar, &views), 0);
        // bypass-like: the second is unused
        let bypass = [outcome(0.0, [-0.9, 0.0]), outcome(1.0, [0.9, 0.0])];
        let views = [PolicyView {
            name: "mupo",
            sweep: &bypass,
            trajectories: vec![],
        }];
        assert_eq!(telling_component(&ring_spec, &views), 0);
        // nothing swept: the first
        let views = [PolicyView {
            name: "mupo",
            sweep: &[],
            trajectories: vec![],
        }];
        assert_eq!(telling_component(&ring_spec, &views), 0);
    }
}

//! Pictures with plotters: the box, the grid's three values, the exact
//! obstacles, X_init, X_goal, holes and the witness loop with its direction.
//! SVG or PNG by the file extension.

use crate::analysis::{Analysis, ClassOutcome};
use crate::classes::{self, Status};
use crate::geometry::{Pt, Shape};
use crate::grid::{Cstr, Grid};
use crate::spec::Dynamics;
use crate::spec::Problem;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("unsupported picture format {0:?} (use .svg or .png)")]
    Format(String),
    #[error("drawing failed: {0}")]
    Draw(String),
}

pub(crate) fn draw_err<E: std::fmt::Debug>(e: E) -> RenderError {
    RenderError::Draw(format!("{e:?}"))
}

pub(crate) const OBSTACLE: RGBColor = RGBColor(90, 90, 90);
pub(crate) const INIT: RGBColor = RGBColor(33, 102, 172);
pub(crate) const GOAL: RGBColor = RGBColor(27, 158, 119);
pub(crate) const WITNESS: RGBColor = RGBColor(215, 48, 39);
pub(crate) const MIXED: RGBColor = RGBColor(222, 222, 222);
pub(crate) const BLOCKED: RGBColor = RGBColor(160, 160, 160);

/// Outline of a shape as closed polygons (regions) or polylines (curves).
pub(crate) fn outlines(s: &Shape) -> Vec<(Vec<Pt>, bool)> {
    let circle = |c: Pt, r: f64| -> Vec<Pt> {
        (0..72)
            .map(|k| {
                let t = k as f64 / 72.0 * std::f64::consts::TAU;
                [c[0] + r * t.cos(), c[1] + r * t.sin()]
            })
            .collect()
    };
    match s {
        Shape::Point(p) => vec![(vec![*p], false)],
        Shape::Segment(a, b) => vec![(vec![*a, *b], false)],
        Shape::Polyline(pts) => vec![(pts.clone(), false)],
        Shape::Loop(pts) => {
            let mut v = pts.clone();
            if let Some(f) = pts.first() {
                v.push(*f);
            }
            vec![(v, false)]
        }
        Shape::Rect { region, .. } | Shape::Polygon(region) => {
            let mut v = vec![(region.outer.clone(), true)];
            for h in &region.holes {
                v.push((h.clone(), false));
            }
            v
        }
        Shape::Disc { center, radius } => vec![(circle(*center, *radius), true)],
        Shape::Capsule { a, b, radius } => {
            let ang = (b[1] - a[1]).atan2(b[0] - a[0]);
            let mut pts = Vec::new();
            for k in 0..=36 {
                let t = ang + std::f64::consts::FRAC_PI_2 + k as f64 / 36.0 * std::f64::consts::PI;
                pts.push([a[0] + radius * t.cos(), a[1] + radius * t.sin()]);
            }
            for k in 0..=36 {
                let t = ang - std::f64::consts::FRAC_PI_2 + k as f64 / 36.0 * std::f64::consts::PI;
                pts.push([b[0] + radius * t.cos(), b[1] + radius * t.sin()]);
            }
            vec![(pts, true)]
        }
        Shape::Annulus {
            center,
            inner,
            outer,
        } => vec![
            (circle(*center, *outer), true),
            (circle(*center, *inner), false),
        ],
        Shape::Union(parts) => parts.iter().flat_map(outlines).collect(),
    }
}

pub mod slices;
pub mod sweep;

/// Registers the embedded font once.
pub(crate) fn register_font() {
    REGISTER.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Renders the analysis to `path` (.svg or .png).
pub fn render(p: &Problem, a: &Analysis, path: &Path) -> Result<(), RenderError> {
    register_font();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let w = p.bounds.hi[0] - p.bounds.lo[0];
    let h = p.bounds.hi[1] - p.bounds.lo[1];
    let pw = 1100u32;
    let mut ph = ((pw as f64 - 120.0) * h / w + 140.0).clamp(320.0, 1400.0) as u32;
    if matches!(
        a.classes,
        Some(ClassOutcome::Done(_) | ClassOutcome::Searched(..))
    ) {
        ph += 360;
    }
    match ext.as_str() {
        "svg" => {
            let root = SVGBackend::new(path, (pw, ph)).into_drawing_area();
            draw(p, a, &root)?;
            root.present().map_err(draw_err)
        }
        "png" => {
            let root = BitMapBackend::new(path, (pw, ph)).into_drawing_area();
            draw(p, a, &root)?;
            root.present().map_err(draw_err)
        }
        other => Err(RenderError::Format(other.to_string())),
    }
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

pub(crate) fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
) -> Result<(), RenderError> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(draw_err)
}

fn shade_grid<DB: DrawingBackend>(chart: &mut Chart<'_, DB>, g: &Grid) -> Result<(), RenderError> {
    // blocks of cells, at most ~300 along the longer side; a block shows its worst value
    let step = (g.nx.max(g.ny) / 300).max(1);
    let (bx, by) = (g.nx.div_ceil(step), g.ny.div_ceil(step));
    let mut rects = Vec::new();
    for bj in 0..by {
        let mut run: Option<(usize, Cstr)> = None;
        for bi in 0..=bx {
            let v = if bi < bx {
                let mut worst = Cstr::Free;
                for j in bj * step..((bj + 1) * step).min(g.ny) {
                    for i in bi * step..((bi + 1) * step).min(g.nx) {
                        worst = worst.max(g.cstr(i, j));
                    }
                }
                Some(worst)
            } else {
                None
            };
            match (run, v) {
                (Some((s, c)), Some(v2)) if v2 == c => run = Some((s, c)),
                (r, v2) => {
                    if let Some((s, c)) = r
                        && c != Cstr::Free
                    {
                        let lo = g.cell_box(s * step, bj * step).lo;
                        let hi = g
                            .cell_box((bi * step).min(g.nx) - 1, ((bj + 1) * step).min(g.ny) - 1)
                            .hi;
                        rects.push((lo, hi, c));
                    }
                    run = v2.map(|c| (bi, c));
                }
            }
        }
    }
    chart
        .draw_series(rects.into_iter().map(|(lo, hi, c)| {
            let col = if c == Cstr::Blocked { BLOCKED } else { MIXED };
            Rectangle::new([(lo[0], lo[1]), (hi[0], hi[1])], col.filled())
        }))
        .map_err(draw_err)?;
    Ok(())
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(230, 97, 1),
    RGBColor(94, 60, 153),
    RGBColor(1, 133, 113),
    RGBColor(202, 0, 32),
    RGBColor(64, 64, 200),
    RGBColor(166, 97, 26),
    RGBColor(77, 172, 38),
    RGBColor(208, 28, 139),
];

fn draw<DB: DrawingBackend>(
    p: &Problem,
    a: &Analysis,
    root: &DrawingArea<DB, plotters::coord::Shift>,
) -> Result<(), RenderError> {
    root.fill(&WHITE).map_err(draw_err)?;
    if let (Some(ClassOutcome::Done(cl)), Some(d)) = (&a.classes, &p.dynamics) {
        let (_, h) = root.dim_in_pixel();
        let (top, bottom) = root.split_vertically(h.saturating_sub(360).max(200));
        draw_map(p, a, &top, Some((cl, d)))?;
        return draw_costs(p, cl, d, &bottom);
    }
    if let (Some(ClassOutcome::Searched(s, _)), Some(d)) = (&a.classes, &p.dynamics) {
        let (_, h) = root.dim_in_pixel();
        let (top, bottom) = root.split_vertically(h.saturating_sub(360).max(200));
        draw_map(p, a, &top, None)?;
        return draw_search(p, s, d, &bottom);
    }
    draw_map(p, a, root, None)
}

/// The pruned search beyond `--max-classes`: each closed prefix at its
/// start (its depth k: how many obstacles' sides it fixes), labelled with
/// the obstacle where it was cut (its last chain's) and the side; and the
/// cheapest class from each start with its cost, where the search ran it.
fn draw_search<DB: DrawingBackend>(
    p: &Problem,
    s: &classes::prefix::PrefixSearch,
    d: &Dynamics,
    area: &DrawingArea<DB, plotters::coord::Shift>,
) -> Result<(), RenderError> {
    let cl = &s.classes;
    let order = crate::kernel::walls::chain_order(&cl.walls, &cl.chains);
    let ctrl = &p.axes[1 - d.progress_axis];
    let (x0, x1) = s
        .starts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
            (a.min(q.1), b.max(q.1))
        });
    let (x0, x1) = if x0 < x1 {
        (x0, x1)
    } else {
        (x0 - 1.0, x0 + 1.0)
    };
    let pad = 0.08 * (x1 - x0);
    let panels: Vec<DrawingArea<DB, plotters::coord::Shift>> =
        if s.optima.is_empty() || s.closed.is_empty() {
            vec![area.clone()]
        } else {
            let (w, _) = area.dim_in_pixel();
            let (l, r) = area.split_horizontally(w / 2);
            vec![l, r]
        };
    let mut next = 0;
    if !s.closed.is_empty() {
        let kmax = s.closed.iter().map(|c| c.sides.len()).max().unwrap_or(0) as f64;
        let mut chart = ChartBuilder::on(&panels[next])
            .caption(
                format!(
                    "pruned search: {} prefixes cut (of {} chains), each where its LP failed",
                    s.closed.len(),
                    cl.chains.len()
                ),
                ("sans-serif", 16),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(48)
            .build_cartesian_2d((x0 - pad)..(x1 + pad), -0.5..(kmax + 1.0))
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_desc(format!("start {ctrl}0 refuting the prefix"))
            .y_desc("obstacles fixed (k)")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(draw_err)?;
        for (i, c) in s.closed.iter().enumerate() {
            let k = c.sides.len();
            let col = PALETTE[i % PALETTE.len()];
            let cut = match (k.checked_sub(1), c.sides.last()) {
                (Some(last), Some(&up)) => format!(
                    "{}: {}",
                    cl.chain_obstacle[order[last]],
                    classes::side_word(p, d, up)
                ),
                _ => "every class".to_string(),
            };
            chart
                .draw_series(std::iter::once(Cross::new(
                    (c.c0, k as f64),
                    7,
                    col.stroke_width(3),
                )))
                .map_err(draw_err)?;
            // labels of starts in the right half end at their cross
            let at = if c.c0 > 0.5 * (x0 + x1) {
                c.c0 - 0.45 * (x1 - x0)
            } else {
                c.c0
            };
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("cut at {cut}"),
                    (at, k as f64 + 0.25),
                    ("sans-serif", 12).into_font().color(&col),
                )))
                .map_err(draw_err)?;
        }
        next += 1;
    }
    if !s.optima.is_empty() {
        let best: Vec<(&Vec<bool>, f64, f64)> = s
            .optima
            .iter()
            .filter_map(|o| o.best.as_ref().map(|b| (&b.0, o.c0, b.1.cost)))
            .collect();
        let mut classes_seen: Vec<&Vec<bool>> = Vec::new();
        for b in &best {
            if !classes_seen.contains(&b.0) {
                classes_seen.push(b.0);
            }
        }
        let (y0, y1) = best
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
                (a.min(q.2), b.max(q.2))
            });
        let (y0, y1) = if y0 < y1 {
            (y0, y1)
        } else if y0.is_finite() {
            (y0 - 1.0, y0 + 1.0)
        } else {
            (0.0, 1.0)
        };
        let mut chart = ChartBuilder::on(&panels[next.min(panels.len() - 1)])
            .caption(
                "cheapest class from each start (branch and bound)",
                ("sans-serif", 16),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d((x0 - pad)..(x1 + pad), y0..(y1 + 0.1 * (y1 - y0)))
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_desc(format!("start {ctrl}0"))
            .y_desc("cost J")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(draw_err)?;
        for (i, c) in classes_seen.iter().enumerate() {
            let col = PALETTE[i % PALETTE.len()];
            let pts: Vec<(f64, f64)> = best
                .iter()
                .filter(|b| b.0 == *c)
                .map(|b| (b.1, b.2))
                .collect();
            chart
                .draw_series(pts.iter().map(|&q| Circle::new(q, 4, col.filled())))
                .map_err(draw_err)?
                .label(format!("optimal class {}", i + 1))
                .legend(move |(x, y)| Circle::new((x + 7, y), 4, col.filled()));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .draw()
            .map_err(draw_err)?;
    }
    Ok(())
}

/// Each class's optimal cost against the start coordinate (feasible starts).
fn draw_costs<DB: DrawingBackend>(
    p: &Problem,
    cl: &classes::Analysis,
    d: &Dynamics,
    area: &DrawingArea<DB, plotters::coord::Shift>,
) -> Result<(), RenderError> {
    // against the start's control value, or its progress when the starts
    // share one control value (X_init along the progress axis)
    let by_progress = cl.samples.windows(2).all(|w| w[0].c0 == w[1].c0)
        && cl.samples.windows(2).any(|w| w[0].p0 != w[1].p0);
    let coord = move |s: &classes::Sample| if by_progress { s.p0 } else { s.c0 };
    let pts: Vec<(usize, f64, f64)> = cl
        .samples
        .iter()
        .flat_map(|s| {
            s.status
                .iter()
                .enumerate()
                .filter_map(move |(i, st)| match st {
                    Status::Feasible(t) => Some((i, coord(s), t.cost)),
                    _ => None,
                })
        })
        .collect();
    let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in &cl.samples {
        x0 = x0.min(coord(s));
        x1 = x1.max(coord(s));
    }
    for &(_, _, c) in &pts {
        y0 = y0.min(c);
        y1 = y1.max(c);
    }
    if x0.partial_cmp(&x1) != Some(std::cmp::Ordering::Less) {
        x1 = x0 + 1.0;
    }
    if y0.partial_cmp(&y1) != Some(std::cmp::Ordering::Less) {
        y0 = if y0.is_finite() { y0 - 1.0 } else { 0.0 };
        y1 = y0 + 2.0;
    }
    let ctrl = &p.axes[if by_progress {
        d.progress_axis
    } else {
        1 - d.progress_axis
    }];
    let mut chart = ChartBuilder::on(area)
        .caption(
            "optimal cost of each class against the start",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..(y1 + 0.05 * (y1 - y0)))
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc(format!("start {ctrl}0"))
        .y_desc("cost J")
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(draw_err)?;
    for (i, sides) in cl.sides.iter().enumerate() {
        let col = PALETTE[i % PALETTE.len()];
        let series: Vec<(f64, f64)> = pts
            .iter()
            .filter(|x| x.0 == i)
            .map(|x| (x.1, x.2))
            .collect();
        if series.is_empty() {
            continue;
        }
        let label = classes::class_label(p, d, &cl.classes, sides);
        chart
            .draw_series(series.iter().map(|q| Circle::new(*q, 3, col.filled())))
            .map_err(draw_err)?
            .label(label)
            .legend(move |(x, y)| Circle::new((x + 7, y), 4, col.filled()));
    }
    for (_, c) in &cl.critical {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(*c, y0), (*c, y1)],
                BLACK.mix(0.4).stroke_width(1),
            )))
            .map_err(draw_err)?;
    }
    legend(&mut chart)
}

fn draw_map<DB: DrawingBackend>(
    p: &Problem,
    a: &Analysis,
    root: &DrawingArea<DB, plotters::coord::Shift>,
    class_data: Option<(&classes::Analysis, &Dynamics)>,
) -> Result<(), RenderError> {
    let r = &a.report;
    let caption = format!("{}: {}", p.name, r.verdict.as_str());
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(56)
        .build_cartesian_2d(
            p.bounds.lo[0]..p.bounds.hi[0],
            p.bounds.lo[1]..p.bounds.hi[1],
        )
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(p.axes[0].as_str())
        .y_desc(p.axes[1].as_str())
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(draw_err)?;

    if let Some(g) = &a.grid {
        shade_grid(&mut chart, g)?;
    }
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(-1e300, -1e300)],
            BLOCKED.filled(),
        )))
        .map_err(draw_err)?
        .label("blocked cells")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], BLOCKED.filled()));
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(-1e300, -1e300)],
            MIXED.filled(),
        )))
        .map_err(draw_err)?
        .label("undecided cells")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], MIXED.filled()));

    // exact obstacles (inflated outline is not drawn; the footprint is noted)
    let mut first = true;
    for ob in &p.obstacles {
        for (pts, filled) in outlines(&ob.shape) {
            let line: Vec<(f64, f64)> = pts.iter().map(|q| (q[0], q[1])).collect();
            let style = if filled {
                OBSTACLE.mix(0.35).filled()
            } else {
                OBSTACLE.stroke_width(2)
            };
            let mut closed = line.clone();
            if let Some(f) = line.first() {
                closed.push(*f);
            }
            let s = chart
                .draw_series(std::iter::once(Polygon::new(
                    if filled { line.clone() } else { vec![] },
                    style,
                )))
                .map_err(draw_err)?;
            if first {
                s.label("obstacle (exact)").legend(|(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 14, y + 5)], OBSTACLE.mix(0.35).filled())
                });
                first = false;
            }
            chart
                .draw_series(std::iter::once(PathElement::new(
                    if filled { closed } else { line },
                    OBSTACLE.stroke_width(2),
                )))
                .map_err(draw_err)?;
        }
        if let Some(c) = ob.shape.defining_points().first() {
            chart
                .draw_series(std::iter::once(Text::new(
                    ob.name.clone(),
                    (c[0], c[1]),
                    ("sans-serif", 13).into_font().color(&BLACK),
                )))
                .map_err(draw_err)?;
        }
    }

    for (shape, col, label) in [(&p.init, INIT, "X_init"), (&p.goal, GOAL, "X_goal")] {
        let mut first = true;
        for (pts, filled) in outlines(shape) {
            let line: Vec<(f64, f64)> = pts.iter().map(|q| (q[0], q[1])).collect();
            if line.len() == 1 {
                chart
                    .draw_series(std::iter::once(Circle::new(line[0], 5, col.filled())))
                    .map_err(draw_err)?;
            } else if filled {
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        line.clone(),
                        col.mix(0.3).filled(),
                    )))
                    .map_err(draw_err)?;
            }
            let mut closed = line.clone();
            if filled && let Some(f) = line.first() {
                closed.push(*f);
            }
            let s = chart
                .draw_series(std::iter::once(PathElement::new(
                    closed,
                    col.stroke_width(3),
                )))
                .map_err(draw_err)?;
            if first {
                s.label(label).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 14, y)], col.stroke_width(3))
                });
                first = false;
            }
        }
    }

    if let Some(w) = &r.init.witness {
        let mut line: Vec<(f64, f64)> = w.loop_pts.iter().map(|q| (q[0], q[1])).collect();
        if let Some(f) = line.first() {
            line.push(*f);
        }
        chart
            .draw_series(std::iter::once(PathElement::new(
                line.clone(),
                WITNESS.stroke_width(2),
            )))
            .map_err(draw_err)?
            .label(format!("witness loop (winding {})", w.winding))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], WITNESS.stroke_width(2)));
        // direction: arrow heads at a few edges
        let n = line.len().saturating_sub(1);
        let span = (p.bounds.hi[0] - p.bounds.lo[0]).max(p.bounds.hi[1] - p.bounds.lo[1]);
        for k in (0..n).step_by((n / 6).max(1)) {
            let (a, b) = (line[k], line[k + 1]);
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let l = dx.hypot(dy);
            if l <= 0.0 {
                continue;
            }
            let m = ((a.0 + b.0) / 2.0, (a.1 + b.1) / 2.0);
            let s = 0.015 * span;
            let (ux, uy) = (dx / l * s, dy / l * s);
            let tip = (m.0 + ux, m.1 + uy);
            let left = (m.0 - uy * 0.6, m.1 + ux * 0.6);
            let right = (m.0 + uy * 0.6, m.1 - ux * 0.6);
            chart
                .draw_series(std::iter::once(Polygon::new(
                    vec![tip, left, right],
                    WITNESS.filled(),
                )))
                .map_err(draw_err)?;
        }
        chart
            .draw_series(std::iter::once(Cross::new(
                (w.point[0], w.point[1]),
                7,
                WITNESS.stroke_width(3),
            )))
            .map_err(draw_err)?
            .label(format!("point in `{}` (hole)", w.obstacle))
            .legend(|(x, y)| Cross::new((x + 7, y), 5, WITNESS.stroke_width(2)));
    }

    if let Some((cl, d)) = class_data {
        // class-optimal trajectories from a few starts, coloured by class
        let n = cl.samples.len();
        let picks: Vec<usize> = (0..9).map(|k| k * (n.max(1) - 1) / 8).collect();
        let mut labelled = vec![false; cl.sides.len()];
        for &k in &picks {
            let s = &cl.samples[k];
            let Some(i) = s.optimal() else { continue };
            let Status::Feasible(t) = &s.status[i] else {
                continue;
            };
            let (c, _) = classes::simulate(d, t.c0, &t.accel);
            let line: Vec<(f64, f64)> = c
                .iter()
                .enumerate()
                .map(|(k, ck)| {
                    let pk = classes::progress_at(d, s.p0, k);
                    if d.progress_axis == 0 {
                        (pk, *ck)
                    } else {
                        (*ck, pk)
                    }
                })
                .collect();
            let col = PALETTE[i % PALETTE.len()];
            let series = chart
                .draw_series(std::iter::once(PathElement::new(line, col.stroke_width(2))))
                .map_err(draw_err)?;
            if !labelled[i] {
                labelled[i] = true;
                let label = format!(
                    "optimal: {}",
                    classes::class_label(p, d, &cl.classes, &cl.sides[i])
                );
                series.label(label).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 14, y)], col.stroke_width(2))
                });
            }
        }
        for q in &a.report.critical_states {
            chart
                .draw_series(std::iter::once(Cross::new(
                    (q[0], q[1]),
                    6,
                    BLACK.stroke_width(2),
                )))
                .map_err(draw_err)?;
        }
    }
    legend(&mut chart)
}

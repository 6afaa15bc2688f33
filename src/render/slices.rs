//! Pictures of three-axis specs: small multiples of slices of the third
//! axis (time or heading). Each panel shows the grid's three values in
//! that layer of cells, the obstacles where they are at the slice's middle
//! (for a heading, the footprint drawn at that heading), X_init and X_goal
//! where they meet the layer, the witness loop, and where sigma crosses the
//! layer.

use super::{BLOCKED, GOAL, INIT, MIXED, OBSTACLE, RenderError, WITNESS, draw_err, outlines};
use crate::analysis::space3::{Analysis3, Witness3};
use crate::grid::Cstr;
use crate::spec::{Extent, Footprint3, Problem3, Third};
use plotters::prelude::*;
use std::path::Path;

/// Panels in a picture.
const PANELS: usize = 8;

/// Renders the analysis of a three-axis spec to `path` (.svg or .png).
pub fn render3(p: &Problem3, a: &Analysis3, path: &Path) -> Result<(), RenderError> {
    super::register_font();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let w = p.hi[0] - p.lo[0];
    let h = p.hi[1] - p.lo[1];
    let cols = 4u32;
    let pw = 1200u32;
    let panel_w = pw / cols;
    let panel_h = ((panel_w as f64 - 40.0) * h / w + 60.0).clamp(160.0, 700.0) as u32;
    let ph = panel_h * (PANELS as u32).div_ceil(cols) + 50;
    match ext.as_str() {
        "svg" => {
            let root = SVGBackend::new(path, (pw, ph)).into_drawing_area();
            draw(p, a, &root, cols as usize)?;
            root.present().map_err(draw_err)
        }
        "png" => {
            let root = BitMapBackend::new(path, (pw, ph)).into_drawing_area();
            draw(p, a, &root, cols as usize)?;
            root.present().map_err(draw_err)
        }
        other => Err(RenderError::Format(other.to_string())),
    }
}

fn draw<DB: DrawingBackend>(
    p: &Problem3,
    a: &Analysis3,
    root: &DrawingArea<DB, plotters::coord::Shift>,
    cols: usize,
) -> Result<(), RenderError> {
    root.fill(&WHITE).map_err(draw_err)?;
    let (_, hpx) = root.dim_in_pixel();
    let (title, body) = root.split_vertically(50);
    let r = &a.report;
    let caption = format!(
        "{}: {}   ({} slices of {}; white free, light grey undecided, grey blocked)",
        r.spec,
        r.verdict.as_str(),
        PANELS,
        p.axes[2]
    );
    title
        .draw(&Text::new(
            caption,
            (10, 15),
            ("sans-serif", 18).into_font(),
        ))
        .map_err(draw_err)?;
    let _ = hpx;
    let rows = PANELS.div_ceil(cols);
    let panels = body.split_evenly((rows, cols));
    let nk = a.grid.as_ref().map_or(PANELS, |g| g.n[2]);
    for (idx, area) in panels.iter().enumerate().take(PANELS) {
        // the layer of cells this panel shows, evenly spread over the axis
        // from the first layer to the last (where X_init and X_goal often lie)
        let k = (idx as f64 * (nk.saturating_sub(1)) as f64 / (PANELS - 1) as f64).round() as usize;
        let k = k.min(nk.saturating_sub(1));
        draw_panel(p, a, area, k)?;
    }
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(
    p: &Problem3,
    a: &Analysis3,
    area: &DrawingArea<DB, plotters::coord::Shift>,
    k: usize,
) -> Result<(), RenderError> {
    let (t0, t1) = match &a.grid {
        Some(g) => (
            g.lo[2] + k as f64 * g.h[2],
            g.lo[2] + (k + 1) as f64 * g.h[2],
        ),
        None => {
            let s = (p.hi[2] - p.lo[2]) / PANELS as f64;
            (p.lo[2] + k as f64 * s, p.lo[2] + (k + 1) as f64 * s)
        }
    };
    let tm = 0.5 * (t0 + t1);
    let label = match p.third {
        Third::Time => format!("{} in [{t0:.2}, {t1:.2}]", p.axes[2]),
        Third::Heading => format!(
            "{} in [{:.0}, {:.0}] deg",
            p.axes[2],
            t0.to_degrees(),
            t1.to_degrees()
        ),
    };
    let mut chart = ChartBuilder::on(area)
        .caption(label, ("sans-serif", 14))
        .margin(6)
        .x_label_area_size(18)
        .y_label_area_size(26)
        .build_cartesian_2d(p.lo[0]..p.hi[0], p.lo[1]..p.hi[1])
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(4)
        .y_labels(4)
        .label_style(("sans-serif", 10))
        .draw()
        .map_err(draw_err)?;
    if let Some(g) = &a.grid {
        let mut cells = Vec::new();
        for j in 0..g.n[1] {
            for i in 0..g.n[0] {
                let c = g.cstr(i, j, k);
                if c == Cstr::Free {
                    continue;
                }
                let b = g.cell_box(i, j, k);
                let color = if c == Cstr::Blocked { BLOCKED } else { MIXED };
                cells.push(Rectangle::new(
                    [(b.lo[0], b.lo[1]), (b.hi[0], b.hi[1])],
                    color.filled(),
                ));
            }
        }
        chart.draw_series(cells).map_err(draw_err)?;
    }
    // obstacles at the slice's middle time
    for ob in &p.obstacles {
        if p.third == Third::Time && ob.alive(tm, tm).is_none() {
            continue;
        }
        let off = if p.third == Third::Time {
            ob.motion.offset(tm)
        } else {
            [0.0, 0.0]
        };
        let moved = ob.shape.translated(off);
        if !moved.bbox().intersects(&p.plane()) {
            continue;
        }
        for (pts, _) in outlines(&moved) {
            let mut v: Vec<(f64, f64)> = pts.iter().map(|q| (q[0], q[1])).collect();
            if let Some(f) = v.first().copied() {
                v.push(f);
            }
            chart
                .draw_series(LineSeries::new(v, OBSTACLE.stroke_width(2)))
                .map_err(draw_err)?;
        }
    }
    // X_init, X_goal where they meet the layer
    for (set, color) in [(&p.init, INIT), (&p.goal, GOAL)] {
        let [a0, b0] = p.extent_range(set.extent);
        let meets = match set.extent {
            Extent::Whole => true,
            _ => a0 <= t1 && t0 <= b0,
        };
        if !meets {
            continue;
        }
        for (pts, closed) in outlines(&set.shape) {
            let mut v: Vec<(f64, f64)> = pts.iter().map(|q| (q[0], q[1])).collect();
            if closed && let Some(f) = v.first().copied() {
                v.push(f);
            }
            if v.len() == 1 {
                chart
                    .draw_series(std::iter::once(Circle::new(v[0], 4, color.filled())))
                    .map_err(draw_err)?;
            } else {
                chart
                    .draw_series(LineSeries::new(v, color.stroke_width(2)))
                    .map_err(draw_err)?;
            }
        }
        // a rotating footprint, drawn at the layer's middle heading
        if p.third == Third::Heading
            && let Footprint3::Polygon {
                pts, rotates: true, ..
            } = &p.footprint
            && let Some(c) = set.shape.defining_points().first()
        {
            let (s, co) = tm.sin_cos();
            let mut v: Vec<(f64, f64)> = pts
                .iter()
                .map(|q| (c[0] + co * q[0] - s * q[1], c[1] + s * q[0] + co * q[1]))
                .collect();
            if let Some(f) = v.first().copied() {
                v.push(f);
            }
            chart
                .draw_series(LineSeries::new(v, color.stroke_width(1)))
                .map_err(draw_err)?;
        }
    }
    // the witness
    match &a.report.init.witness {
        Some(Witness3::Linking {
            loop_pts,
            at_time,
            sigma,
            ..
        }) => {
            if t0 <= *at_time && *at_time <= t1 {
                let mut v: Vec<(f64, f64)> = loop_pts.iter().map(|q| (q[0], q[1])).collect();
                if let Some(f) = v.first().copied() {
                    v.push(f);
                }
                chart
                    .draw_series(LineSeries::new(v, WITNESS.stroke_width(2)))
                    .map_err(draw_err)?;
            }
            // where sigma crosses the layer's middle
            for w in sigma.windows(2) {
                if w[0][2] <= tm && tm <= w[1][2] {
                    let s = (tm - w[0][2]) / (w[1][2] - w[0][2]);
                    let x = w[0][0] + s * (w[1][0] - w[0][0]);
                    let y = w[0][1] + s * (w[1][1] - w[0][1]);
                    chart
                        .draw_series(std::iter::once(Cross::new(
                            (x, y),
                            6,
                            WITNESS.stroke_width(2),
                        )))
                        .map_err(draw_err)?;
                }
            }
        }
        Some(Witness3::HeadingDegree { loop_pts, .. }) => {
            // the loop's vertices in this layer of headings
            let pts: Vec<(f64, f64)> = loop_pts
                .iter()
                .filter(|q| t0 <= q[2] && q[2] <= t1)
                .map(|q| (q[0], q[1]))
                .collect();
            chart
                .draw_series(
                    pts.into_iter()
                        .map(|q| Cross::new(q, 6, WITNESS.stroke_width(2))),
                )
                .map_err(draw_err)?;
        }
        None => {}
    }
    Ok(())
}

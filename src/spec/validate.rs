//! Stage two of the spec: meaning. Turns the raw, spanned TOML into a
//! [`Problem`], collecting every problem instead of stopping at the first.

use super::error::Problems;
use super::map::{OccupancyMap, classify, decode_pgm};
use super::raw::{Arr, P, RawCell, RawShape, RawSpec};
use super::{
    AnyProblem, Cost, Dynamics, LoadOptions, Obstacle, Problem, Source, SpecError, Train, TrainEnv,
    too_far,
};
use crate::geometry::{Aabb, Pt, Region, Shape};
use geo::Validation;
use std::path::Path;
use toml::Spanned;

pub(super) fn validate(
    path: &Path,
    text: String,
    sha256: String,
    opts: &LoadOptions,
) -> Result<AnyProblem, SpecError> {
    let mut probs = Problems::new(path, &text);
    let Some(raw) = parse(&text, &mut probs) else {
        return Err(probs.into_error(path));
    };
    header(&raw, &mut probs);
    if raw.space.get_ref().axes.get_ref().len() == 3 {
        return super::space3::validate3(path, text, sha256, opts, raw, probs)
            .map(|p| AnyProblem::Space(Box::new(p)));
    }
    plane_only_keys(&raw, &mut probs);
    let space = raw.space.get_ref();
    let axes2 = plane_axes(space, &mut probs);
    let (bounds, bounds_ok) = plane_bounds(space, &mut probs);
    let cell = plane_cell(space, opts, bounds_ok.then_some(&bounds), &mut probs);
    let footprint_radius = footprint_radius(raw.footprint.as_ref(), &mut probs);
    if over_vertex_budget(&raw, opts, &mut probs) {
        return Err(probs.into_error(path));
    }
    let inside = bounds_ok.then_some(&bounds);
    let (obstacles, obstacle_spans) =
        plane_obstacles(raw.obstacles, inside, footprint_radius, &mut probs);
    let MapPart {
        map,
        path: map_path,
        sha256: map_sha256,
    } = raw.map.as_ref().map_or_else(MapPart::default, |m| {
        map_part(m.get_ref(), path, &mut probs)
    });
    let (init_span, goal_span) = (raw.init.span(), raw.goal.span());
    let (init, goal) = plane_sets((&raw.init, &raw.goal), inside, &mut probs);
    let dynamics = raw.dynamics.as_ref().and_then(|d| {
        dynamics(
            d.get_ref(),
            &axes2,
            goal.as_ref(),
            opts.step_budget,
            &mut probs,
        )
    });
    let train = raw.train.as_ref().map(|t| train(t, &mut probs));
    if !probs.is_empty() {
        return Err(probs.into_error(path));
    }
    let (Some(init), Some(goal)) = (init, goal) else {
        return Err(probs.into_error(path));
    };
    Ok(AnyProblem::Plane(Box::new(Problem {
        name: raw.name.get_ref().clone(),
        description: raw.description.map(|d| d.into_inner()),
        axes: axes2,
        bounds,
        cell,
        footprint_radius,
        obstacles,
        map,
        init,
        goal,
        dynamics,
        train,
        source: Source {
            path: path.to_path_buf(),
            text,
            sha256,
            map_path,
            map_sha256,
            init_span,
            goal_span,
            obstacle_spans,
            cell_span: space.cell.span(),
        },
    })))
}

/// The raw, spanned TOML, or `None` with the located syntax or schema error
/// in `probs`.
fn parse(text: &str, probs: &mut Problems) -> Option<RawSpec> {
    match toml::from_str(text) {
        Ok(r) => Some(r),
        Err(e) => {
            let span = e.span().unwrap_or(0..0);
            let msg = e.message().to_string();
            let key = key_of_error(text, &span, &msg);
            let help = if msg.contains("unknown field") {
                Some("SPEC-FORMAT.md lists every key a version-1 spec may use".to_string())
            } else {
                None
            };
            probs.push(span, &key, msg, help);
            None
        }
    }
}

/// `version` and `name`, shared by two and three axes.
fn header(raw: &RawSpec, probs: &mut Problems) {
    if *raw.version.get_ref() != 1 {
        probs.push(
            raw.version.span(),
            "version",
            format!("unsupported spec version {}", raw.version.get_ref()),
            Some("this topocert reads version = 1".into()),
        );
    }
    let name = raw.name.get_ref().clone();
    if name.is_empty()
        || !name
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_' || b == b'-')
    {
        probs.push(
            raw.name.span(),
            "name",
            format!("name {name:?} must match [a-z0-9_-]+"),
            Some("it is used for output file names".into()),
        );
    }
}

/// `space.axes` of a two-axis space (placeholder names where they are bad).
fn plane_axes(space: &super::raw::RawSpace, probs: &mut Problems) -> [String; 2] {
    let axes: Vec<String> = space
        .axes
        .get_ref()
        .iter()
        .map(|a| a.get_ref().clone())
        .collect();
    if axes.len() != 2 || axes[0] == axes[1] || axes.iter().any(|a| a.is_empty()) {
        probs.add(
            space.axes.span(),
            "space.axes",
            "axes must be two (or three) distinct, non-empty names",
        );
    }
    [
        axes.first().cloned().unwrap_or_else(|| "a0".into()),
        axes.get(1).cloned().unwrap_or_else(|| "a1".into()),
    ]
}

/// `space.bounds` of a two-axis space, and whether they are good (else a
/// unit box stands in).
fn plane_bounds(space: &super::raw::RawSpace, probs: &mut Problems) -> (Aabb, bool) {
    let bb = space.bounds.get_ref();
    let mut bounds_ok = bb.len() == 2;
    if !bounds_ok {
        probs.add(
            space.bounds.span(),
            "space.bounds",
            format!(
                "bounds must have one [min, max] per axis: 2 for a two-axis space, got {}",
                bb.len()
            ),
        );
    }
    for (k, r) in bb.iter().enumerate() {
        if !(r[0].is_finite() && r[1].is_finite()) || r[0] >= r[1] {
            probs.add(
                space.bounds.span(),
                "space.bounds",
                format!(
                    "bounds of axis {k} must be finite with min < max, got [{}, {}]",
                    r[0], r[1]
                ),
            );
            bounds_ok = false;
        }
    }
    let bounds = if bounds_ok {
        Aabb::new([bb[0][0], bb[1][0]], [bb[0][1], bb[1][1]])
    } else {
        Aabb::new([0.0, 0.0], [1.0, 1.0])
    };
    if bounds_ok && let Some(why) = too_far(&bounds, &bounds, "space.bounds") {
        probs.add(space.bounds.span(), "space.bounds", why);
        bounds_ok = false;
    }
    (bounds, bounds_ok)
}

/// `space.cell` (or `--cell`) of a two-axis space, checked against the cell
/// budget over the `bounds` when they are good.
fn plane_cell(
    space: &super::raw::RawSpace,
    opts: &LoadOptions,
    bounds: Option<&Aabb>,
    probs: &mut Problems,
) -> f64 {
    let cell = match (opts.cell, space.cell.get_ref()) {
        (Some(c), _) => c,
        (None, RawCell::One(c)) => *c,
        (None, RawCell::PerAxis(_)) => {
            probs.add(
                space.cell.span(),
                "space.cell",
                "a two-axis space takes one cell edge (a list of edges is for three axes)",
            );
            1.0
        }
    };
    if !(cell.is_finite() && cell > 0.0) {
        probs.add(
            space.cell.span(),
            "space.cell",
            format!("cell must be a finite number > 0, got {cell}"),
        );
    } else if let Some(bounds) = bounds {
        let nx = ((bounds.hi[0] - bounds.lo[0]) / cell).ceil();
        let ny = ((bounds.hi[1] - bounds.lo[1]) / cell).ceil();
        let cells = nx * ny;
        if cells > opts.cell_budget as f64 {
            let area = (bounds.hi[0] - bounds.lo[0]) * (bounds.hi[1] - bounds.lo[1]);
            let suggest = (area / opts.cell_budget as f64).sqrt();
            probs.push(
                space.cell.span(),
                "space.cell",
                format!(
                    "cell {cell} makes a grid of {nx} x {ny} = {cells:.3e} cells, above the budget of {} cells",
                    opts.cell_budget
                ),
                Some(format!(
                    "use a cell of at least {:.3e} (e.g. --cell {:.3e}), or raise the budget with --max-cells",
                    suggest,
                    suggest * 1.01
                )),
            );
        }
    }

    cell
}

/// `[footprint]` of a two-axis space: its radius (0 for a point).
fn footprint_radius(
    footprint: Option<&Spanned<super::raw::RawFootprint>>,
    probs: &mut Problems,
) -> f64 {
    let mut footprint_radius = 0.0;
    if let Some(fp) = footprint {
        let fp = fp.get_ref();
        match fp.kind.get_ref().as_str() {
            "point" => {
                if let Some(r) = &fp.radius {
                    probs.add(
                        r.span(),
                        "footprint.radius",
                        "a point footprint takes no radius",
                    );
                }
            }
            "disc" => match &fp.radius {
                Some(r) if r.get_ref().is_finite() && *r.get_ref() > 0.0 => {
                    footprint_radius = *r.get_ref()
                }
                Some(r) => probs.add(
                    r.span(),
                    "footprint.radius",
                    format!("radius must be finite and > 0, got {}", r.get_ref()),
                ),
                None => probs.add(
                    fp.kind.span(),
                    "footprint.radius",
                    "a disc footprint needs `radius`",
                ),
            },
            other => probs.push(
                fp.kind.span(),
                "footprint.kind",
                format!("unknown footprint kind {other:?}"),
                Some("expected \"point\" or \"disc\"".into()),
            ),
        }
    }

    footprint_radius
}

/// The vertex budget, checked before any shape is built: true (with the
/// located error) when the shapes exceed it.
fn over_vertex_budget(raw: &RawSpec, opts: &LoadOptions, probs: &mut Problems) -> bool {
    let mut counts: Vec<(usize, std::ops::Range<usize>, String)> = raw
        .obstacles
        .iter()
        .enumerate()
        .map(|(i, o)| {
            let o = o.get_ref();
            (
                vertices(&o.points, &o.holes, &o.parts),
                o.points.as_ref().map_or(o.kind.span(), |p| p.span()),
                format!("obstacles[{i}].points"),
            )
        })
        .collect();
    for (set, r) in [("init", raw.init.get_ref()), ("goal", raw.goal.get_ref())] {
        counts.push((
            vertices(&r.points, &r.holes, &r.parts),
            r.points.as_ref().map_or(r.kind.span(), |p| p.span()),
            format!("{set}.points"),
        ));
    }
    let total: usize = counts.iter().map(|c| c.0).sum();
    if total as u64 > opts.vertex_budget
        && let Some((n, span, key)) = counts.iter().max_by_key(|c| c.0)
    {
        probs.push(
            span.clone(),
            key,
            format!(
                "the shapes have {total} vertices in all ({n} here), above the budget of {} vertices",
                opts.vertex_budget
            ),
            Some(format!(
                "simplify the shapes, or raise the budget with --max-vertices (at most {})",
                super::MAX_VERTEX_BUDGET
            )),
        );
        return true;
    }
    false
}

/// `[[obstacles]]` of a two-axis space, with their spans; each checked
/// against the `bounds` when they are good.
fn plane_obstacles(
    raw: Vec<Spanned<super::raw::RawObstacle>>,
    bounds: Option<&Aabb>,
    footprint_radius: f64,
    probs: &mut Problems,
) -> (Vec<Obstacle>, Vec<std::ops::Range<usize>>) {
    let mut obstacles = Vec::new();
    let mut obstacle_spans = Vec::new();
    let mut names: Vec<(String, std::ops::Range<usize>)> = Vec::new();
    for (i, ob) in raw.into_iter().enumerate() {
        let span = ob.span();
        let (oname, shape_raw) = ob.into_inner().into_shape();
        let key = format!("obstacles[{i}]");
        let name = match &oname {
            Some(n) => {
                let s = n.get_ref().clone();
                if let Some((_, first)) = names.iter().find(|(m, _)| *m == s) {
                    let line = probs.line_of(first.start);
                    probs.add(
                        n.span(),
                        &format!("{key}.name"),
                        format!("obstacle name {s:?} is already used on line {line}"),
                    );
                }
                if s.is_empty() {
                    probs.add(
                        n.span(),
                        &format!("{key}.name"),
                        "obstacle name must not be empty",
                    );
                }
                names.push((s.clone(), n.span()));
                s
            }
            None => format!("obstacle-{}", i + 1),
        };
        if let Some(shape) = shape(&shape_raw, &key, probs) {
            if let Some(bounds) = bounds
                && let Some(why) = too_far(&shape.bbox(), bounds, "the obstacle")
            {
                probs.add(span.clone(), &key, why);
            }
            if let Some(bounds) = bounds
                && !shape.bbox().inflate(footprint_radius).intersects(bounds)
            {
                probs.add(
                    span.clone(),
                    &key,
                    "obstacle lies entirely outside space.bounds",
                );
            }
            obstacles.push(Obstacle { name, shape });
            obstacle_spans.push(span);
        }
    }

    (obstacles, obstacle_spans)
}

/// What `[map]` gives: the occupancy map, its image's path and sha256.
#[derive(Default)]
struct MapPart {
    map: Option<OccupancyMap>,
    path: Option<std::path::PathBuf>,
    sha256: Option<String>,
}

/// `[map]`: its keys, and the image read relative to the spec's `path`.
fn map_part(m: &super::raw::RawMap, path: &Path, probs: &mut Problems) -> MapPart {
    let mut map = None;
    let mut map_path = None;
    let mut map_sha256 = None;
    {
        let res = *m.resolution.get_ref();
        if !(res.is_finite() && res > 0.0) {
            probs.add(
                m.resolution.span(),
                "map.resolution",
                format!("resolution must be finite and > 0, got {res}"),
            );
        }
        let origin = m.origin.get_ref().0;
        if !origin.iter().all(|v| v.is_finite()) {
            probs.add(m.origin.span(), "map.origin", "origin must be finite");
        }
        let (occ, free) = thresholds(m, probs);
        let negate = m.negate.as_ref().map(|s| *s.get_ref()).unwrap_or(false);
        let img = path
            .parent()
            .unwrap_or(Path::new("."))
            .join(m.image.get_ref());
        match crate::files::read_bounded(&img, crate::files::MAX_MAP_BYTES) {
            Err(e) => probs.push(
                m.image.span(),
                "map.image",
                format!("cannot read map image {}: {e}", img.display()),
                Some("the path is relative to the spec file".into()),
            ),
            Ok(bytes) => match decode_pgm(&bytes) {
                Err(e) => probs.add(
                    m.image.span(),
                    "map.image",
                    format!("{}: {e}", img.display()),
                ),
                Ok((w, h, vals)) => {
                    map_sha256 = Some(super::sha256_hex(&bytes));
                    map = Some(OccupancyMap {
                        width: w,
                        height: h,
                        resolution: res,
                        origin,
                        obstacle: classify(w, h, &vals, occ, free, negate),
                    });
                    map_path = Some(img);
                }
            },
        }
    }

    MapPart {
        map,
        path: map_path,
        sha256: map_sha256,
    }
}

/// `[map]`'s occupied and free thresholds (0.65 and 0.196 where absent),
/// each in [0, 1], the free one not above the occupied one.
fn thresholds(m: &super::raw::RawMap, probs: &mut Problems) -> (f64, f64) {
    let occ = m
        .occupied_thresh
        .as_ref()
        .map(|s| *s.get_ref())
        .unwrap_or(0.65);
    let free = m
        .free_thresh
        .as_ref()
        .map(|s| *s.get_ref())
        .unwrap_or(0.196);
    for (val, sp, key) in [
        (
            occ,
            m.occupied_thresh.as_ref().map(|s| s.span()),
            "map.occupied_thresh",
        ),
        (
            free,
            m.free_thresh.as_ref().map(|s| s.span()),
            "map.free_thresh",
        ),
    ] {
        if !(0.0..=1.0).contains(&val) {
            probs.add(
                sp.unwrap_or(m.image.span()),
                key,
                format!("threshold must be in [0, 1], got {val}"),
            );
        }
    }
    if free > occ {
        probs.add(
            m.free_thresh
                .as_ref()
                .map(|s| s.span())
                .unwrap_or(m.image.span()),
            "map.free_thresh",
            format!("free_thresh {free} exceeds occupied_thresh {occ}"),
        );
    }
    (occ, free)
}

/// `[init]` and `[goal]` of a two-axis space, each inside the `bounds`
/// when they are good.
fn plane_sets(
    (init_raw, goal_raw): (&Spanned<RawShape>, &Spanned<RawShape>),
    bounds: Option<&Aabb>,
    probs: &mut Problems,
) -> (Option<Shape>, Option<Shape>) {
    let init = shape(init_raw.get_ref(), "init", probs);
    let goal = shape(goal_raw.get_ref(), "goal", probs);
    for (s, key, span) in [
        (&init, "init", init_raw.span()),
        (&goal, "goal", goal_raw.span()),
    ] {
        if let Some(s) = s
            && let Some(bounds) = bounds
            && !bounds.contains_box(&s.bbox())
        {
            probs.push(
                span,
                key,
                format!("[{key}] is not inside space.bounds"),
                Some("X_init and X_goal must lie in the box".into()),
            );
        }
    }
    (init, goal)
}

/// The keys of a three-axis spec, each a located error in a two-axis one.
fn plane_only_keys(raw: &RawSpec, probs: &mut Problems) {
    let help = || Some("these keys need three axes: SPEC-FORMAT.md, \"Three axes\"".to_string());
    let space = raw.space.get_ref();
    if let Some(p) = &space.periodic {
        probs.push(
            p.span(),
            "space.periodic",
            "`periodic` needs a three-axis space",
            help(),
        );
    }
    if let Some(t) = &space.time_axis {
        probs.push(
            t.span(),
            "space.time_axis",
            "`time_axis` needs a three-axis space",
            help(),
        );
    }
    for (i, ob) in raw.obstacles.iter().enumerate() {
        let ob = ob.get_ref();
        if let Some(m) = &ob.motion {
            probs.push(
                m.span(),
                &format!("obstacles[{i}].motion"),
                "`motion` needs a time axis",
                help(),
            );
        }
        if let Some(e) = &ob.exists {
            probs.push(
                e.span(),
                &format!("obstacles[{i}].exists"),
                "`exists` needs a time axis",
                help(),
            );
        }
    }
    for (key, set) in [("init", raw.init.get_ref()), ("goal", raw.goal.get_ref())] {
        if let Some(t) = &set.at_time {
            probs.push(
                t.span(),
                &format!("{key}.at_time"),
                "`at_time` needs a time axis",
                help(),
            );
        }
        if let Some(h) = &set.heading {
            probs.push(
                h.span(),
                &format!("{key}.heading"),
                "`heading` needs a heading axis",
                help(),
            );
        }
    }
    if let Some(fp) = &raw.footprint {
        let fp = fp.get_ref();
        if let Some(s) = &fp.size {
            probs.push(
                s.span(),
                "footprint.size",
                "a rect footprint needs a three-axis space",
                help(),
            );
        }
        if let Some(s) = &fp.points {
            probs.push(
                s.span(),
                "footprint.points",
                "a polygon footprint needs a three-axis space",
                help(),
            );
        }
    }
}

/// The key a TOML/serde error is about: the path of the innermost value
/// whose span holds the error's (`obstacles[0].size`, `space.bounds[2]`),
/// joined with the field a message names ("unknown field `foo`"); `toml`
/// only for a document that does not parse at all.
fn key_of_error(text: &str, span: &std::ops::Range<usize>, msg: &str) -> String {
    let field = msg
        .split("field `")
        .nth(1)
        .and_then(|rest| rest.split('`').next())
        .map(str::to_string);
    let path = toml::de::DeTable::parse(text)
        .ok()
        .map(|doc| {
            let mut path = String::new();
            key_path(doc.get_ref(), span, &mut path);
            path
        })
        .filter(|p| !p.is_empty());
    match (path, field) {
        (Some(p), Some(f)) if p == f || p.ends_with(&format!(".{f}")) => p,
        (Some(p), Some(f)) => format!("{p}.{f}"),
        (Some(p), None) => p,
        (None, f) => syntax_key(text, span.start, msg, f),
    }
}

/// The key of an error in a document that does not parse: the table whose
/// header is in force at the error (`obstacles[1]` for the second
/// `[[obstacles]]`), joined with the key its line assigns or the key the
/// message names (a duplicate key names itself); `toml` only before any key.
fn syntax_key(text: &str, at: usize, msg: &str, field: Option<String>) -> String {
    let at = at.min(text.len());
    let before = text.get(..at).unwrap_or("");
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line = text
        .get(line_start..)
        .and_then(|l| l.lines().next())
        .unwrap_or("");
    let named = msg
        .split("key `")
        .nth(1)
        .and_then(|rest| rest.split('`').next())
        .map(str::to_string);
    let assigned = line
        .split_once('=')
        .map(|(k, _)| k.trim().trim_matches('"').to_string())
        .filter(|k| {
            !k.is_empty()
                && k.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "_-.\" ".contains(c))
        });
    // the header in force: the last `[t]` / `[[t]]` line before the error
    let mut table = String::new();
    let mut counts: Vec<(String, usize)> = Vec::new();
    for l in text.get(..line_start).unwrap_or("").lines() {
        let l = l.trim();
        if let Some(name) = l.strip_prefix("[[").and_then(|r| r.split("]]").next()) {
            let name = name.trim().to_string();
            let n = match counts.iter_mut().find(|(k, _)| *k == name) {
                Some((_, n)) => {
                    *n += 1;
                    *n
                }
                None => {
                    counts.push((name.clone(), 0));
                    0
                }
            };
            table = format!("{name}[{n}]");
        } else if let Some(name) = l.strip_prefix('[').and_then(|r| r.split(']').next()) {
            table = name.trim().to_string();
        }
    }
    let key = named.or(field).or(assigned);
    match (table.is_empty(), key) {
        (true, Some(k)) => k,
        (false, Some(k)) => format!("{table}.{k}"),
        (false, None) => table,
        (true, None) => "toml".to_string(),
    }
}

/// The path (keys and array indices) of the innermost value in `table`
/// whose span contains `span`. Tables opened by a header have no span
/// around their keys, so every table is searched.
fn key_path(table: &toml::de::DeTable, span: &std::ops::Range<usize>, path: &mut String) -> bool {
    let inside = |s: std::ops::Range<usize>| s.start <= span.start && span.end <= s.end;
    for (k, v) in table {
        let len = path.len();
        push_key(path, k.get_ref());
        if value_path(v.get_ref(), span, path) || inside(v.span()) || inside(k.span()) {
            return true;
        }
        path.truncate(len);
    }
    false
}

/// Like [`key_path`], below a value: true when the path now names a value
/// inside it that holds `span`.
fn value_path(v: &toml::de::DeValue, span: &std::ops::Range<usize>, path: &mut String) -> bool {
    let inside = |s: std::ops::Range<usize>| s.start <= span.start && span.end <= s.end;
    match v {
        toml::de::DeValue::Table(t) => key_path(t, span, path),
        toml::de::DeValue::Array(a) => a.iter().enumerate().any(|(i, e)| {
            let len = path.len();
            path.push_str(&format!("[{i}]"));
            if value_path(e.get_ref(), span, path) || inside(e.span()) {
                return true;
            }
            path.truncate(len);
            false
        }),
        _ => false,
    }
}

fn push_key(path: &mut String, k: &str) {
    if !path.is_empty() {
        path.push('.');
    }
    path.push_str(k);
}

fn allowed_keys(kind: &str) -> Option<(&'static [&'static str], &'static [&'static str])> {
    // (required, optional)
    Some(match kind {
        "point" => (&["at"], &[]),
        "segment" => (&["from", "to"], &[]),
        "polyline" => (&["points"], &[]),
        "loop" => (&["points"], &[]),
        "rect" => (&["center", "size"], &["angle"]),
        "disc" => (&["center", "radius"], &[]),
        "capsule" => (&["from", "to", "radius"], &[]),
        "polygon" => (&["points"], &["holes"]),
        "annulus" => (&["center", "inner", "outer"], &[]),
        "union" => (&["parts"], &[]),
        _ => return None,
    })
}

fn present_keys(r: &RawShape) -> Vec<(&'static str, std::ops::Range<usize>)> {
    let mut v = Vec::new();
    macro_rules! k {
        ($f:ident) => {
            if let Some(x) = &r.$f {
                v.push((stringify!($f), x.span()));
            }
        };
    }
    k!(at);
    k!(from);
    k!(to);
    k!(points);
    k!(center);
    k!(size);
    k!(angle);
    k!(radius);
    k!(holes);
    k!(inner);
    k!(outer);
    k!(parts);
    v
}

pub(super) fn finite_pt(p: &P, key: &str, probs: &mut Problems) -> Option<Pt> {
    let v = p.get_ref().0;
    if v.iter().all(|x| x.is_finite()) {
        Some(v)
    } else {
        probs.add(
            p.span(),
            key,
            format!(
                "coordinates must be finite numbers, got [{}, {}]",
                v[0], v[1]
            ),
        );
        None
    }
}

pub(super) fn finite_pts(
    p: &Spanned<Vec<Arr<f64, 2>>>,
    key: &str,
    min: usize,
    probs: &mut Problems,
) -> Option<Vec<Pt>> {
    let v: Vec<Pt> = p.get_ref().iter().map(|a| a.0).collect();
    if v.len() < min {
        probs.add(
            p.span(),
            key,
            format!("needs at least {min} points, got {}", v.len()),
        );
        return None;
    }
    if !v.iter().flatten().all(|x| x.is_finite()) {
        probs.add(
            p.span(),
            key,
            "coordinates must be finite numbers (no nan or inf)",
        );
        return None;
    }
    Some(v.clone())
}

pub(super) fn positive(v: &Spanned<f64>, key: &str, probs: &mut Problems) -> Option<f64> {
    let x = *v.get_ref();
    if x.is_finite() && x > 0.0 {
        Some(x)
    } else {
        probs.add(
            v.span(),
            key,
            format!("must be a finite number > 0, got {x}"),
        );
        None
    }
}

fn ring_ok(
    pts: &[Pt],
    span: std::ops::Range<usize>,
    key: &str,
    what: &str,
    probs: &mut Problems,
) -> bool {
    let region = Region::new(pts.to_vec(), vec![]);
    let errs = region.geo().validation_errors();
    if errs.is_empty() {
        true
    } else {
        probs.push(
            span,
            key,
            format!("{what} is not a simple closed curve: {}", errs[0]),
            Some("points must not repeat and edges must not cross".into()),
        );
        false
    }
}

/// Validates one shape; `None` when it has problems (already recorded).
pub(crate) fn shape(r: &RawShape, key: &str, probs: &mut Problems) -> Option<Shape> {
    let kind = r.kind.get_ref().as_str();
    let Some((required, optional)) = allowed_keys(kind) else {
        probs.push(
            r.kind.span(),
            &format!("{key}.kind"),
            format!("unknown shape kind {kind:?}"),
            Some("expected one of point, segment, polyline, loop, rect, disc, capsule, polygon, annulus, union".into()),
        );
        return None;
    };
    if !keys_fit(r, key, kind, (required, optional), probs) {
        return None;
    }
    let k = |f: &str| format!("{key}.{f}");
    let s = match kind {
        "point" => Shape::Point(finite_pt(r.at.as_ref()?, &k("at"), probs)?),
        "segment" => {
            let a = finite_pt(r.from.as_ref()?, &k("from"), probs);
            let b = finite_pt(r.to.as_ref()?, &k("to"), probs);
            Shape::Segment(a?, b?)
        }
        "polyline" => Shape::Polyline(finite_pts(r.points.as_ref()?, &k("points"), 2, probs)?),
        "loop" => {
            let p = r.points.as_ref()?;
            let pts = finite_pts(p, &k("points"), 3, probs)?;
            if !ring_ok(&pts, p.span(), &k("points"), "loop", probs) {
                return None;
            }
            Shape::Loop(pts)
        }
        "rect" => rect(r, &k, probs)?,
        "disc" => {
            let c = finite_pt(r.center.as_ref()?, &k("center"), probs);
            let rad = positive(r.radius.as_ref()?, &k("radius"), probs);
            Shape::Disc {
                center: c?,
                radius: rad?,
            }
        }
        "capsule" => {
            let a = finite_pt(r.from.as_ref()?, &k("from"), probs);
            let b = finite_pt(r.to.as_ref()?, &k("to"), probs);
            let rad = positive(r.radius.as_ref()?, &k("radius"), probs);
            Shape::Capsule {
                a: a?,
                b: b?,
                radius: rad?,
            }
        }
        "polygon" => polygon(r, &k, probs)?,
        "annulus" => annulus(r, &k, probs)?,
        "union" => union(r, key, &k, probs)?,
        _ => return None,
    };
    Some(s)
}

/// Are the keys present in `r` those a `kind` takes, with every one it
/// needs? Each stray or missing key is a located error.
fn keys_fit(
    r: &RawShape,
    key: &str,
    kind: &str,
    (required, optional): (&[&str], &[&str]),
    probs: &mut Problems,
) -> bool {
    let present = present_keys(r);
    let mut ok = true;
    for (k, span) in &present {
        if !required.contains(k) && !optional.contains(k) {
            let mut expect: Vec<&str> = required.to_vec();
            expect.extend_from_slice(optional);
            probs.push(
                span.clone(),
                &format!("{key}.{k}"),
                format!("key `{k}` is not valid for a {kind}"),
                Some(format!("a {kind} takes: {}", expect.join(", "))),
            );
            ok = false;
        }
    }
    for k in required {
        if !present.iter().any(|(p, _)| p == k) {
            probs.add(
                r.kind.span(),
                &format!("{key}.{k}"),
                format!("a {kind} needs `{k}`"),
            );
            ok = false;
        }
    }
    ok
}

/// A rect's center, size and angle (`k` names a key of the shape).
fn rect(r: &RawShape, k: &dyn Fn(&str) -> String, probs: &mut Problems) -> Option<Shape> {
    let c = finite_pt(r.center.as_ref()?, &k("center"), probs);
    let sz = r.size.as_ref()?;
    let size = sz.get_ref().0;
    let size_ok = size.iter().all(|v| v.is_finite() && *v > 0.0);
    if !size_ok {
        probs.add(
            sz.span(),
            &k("size"),
            format!(
                "size must be finite and > 0, got [{}, {}]",
                size[0], size[1]
            ),
        );
    }
    let angle = match &r.angle {
        Some(a) if !a.get_ref().is_finite() => {
            probs.add(a.span(), &k("angle"), "angle must be finite");
            return None;
        }
        Some(a) => *a.get_ref(),
        None => 0.0,
    };
    if !size_ok {
        return None;
    }
    Some(Shape::rect(c?, size, angle))
}

/// A polygon's outline and holes, valid as geo sees them.
fn polygon(r: &RawShape, k: &dyn Fn(&str) -> String, probs: &mut Problems) -> Option<Shape> {
    let p = r.points.as_ref()?;
    let outer = finite_pts(p, &k("points"), 3, probs)?;
    let mut holes = Vec::new();
    if let Some(h) = &r.holes {
        for (i, hole) in h.get_ref().iter().enumerate() {
            if hole.len() < 3 || !hole.iter().flat_map(|a| a.0).all(|x| x.is_finite()) {
                probs.add(
                    h.span(),
                    &k(&format!("holes[{i}]")),
                    "a hole needs at least 3 finite points",
                );
                return None;
            }
            holes.push(hole.iter().map(|a| a.0).collect());
        }
    }
    let region = Region::new(outer, holes);
    let errs = region.geo().validation_errors();
    if let Some(e) = errs.first() {
        probs.push(
            p.span(),
            &k("points"),
            format!("invalid polygon: {e}"),
            Some("the outline must be simple and holes must lie inside it without crossing".into()),
        );
        return None;
    }
    Some(Shape::Polygon(region))
}

/// An annulus's center and radii, the inner below the outer.
fn annulus(r: &RawShape, k: &dyn Fn(&str) -> String, probs: &mut Problems) -> Option<Shape> {
    let c = finite_pt(r.center.as_ref()?, &k("center"), probs);
    let inner = positive(r.inner.as_ref()?, &k("inner"), probs);
    let outer = positive(r.outer.as_ref()?, &k("outer"), probs);
    let (inner, outer) = (inner?, outer?);
    if inner >= outer {
        probs.add(
            r.inner.as_ref()?.span(),
            &k("inner"),
            format!("inner radius {inner} must be smaller than outer radius {outer}"),
        );
        return None;
    }
    Some(Shape::Annulus {
        center: c?,
        inner,
        outer,
    })
}

/// A union's parts, each a shape of its own (no heading or time on a part).
fn union(
    r: &RawShape,
    key: &str,
    k: &dyn Fn(&str) -> String,
    probs: &mut Problems,
) -> Option<Shape> {
    let parts = r.parts.as_ref()?;
    if parts.get_ref().is_empty() {
        probs.add(parts.span(), &k("parts"), "a union needs at least one part");
        return None;
    }
    let mut out = Vec::new();
    let mut all = true;
    for (i, p) in parts.get_ref().iter().enumerate() {
        let part = p.get_ref();
        for (k2, sp) in [
            ("at_time", part.at_time.as_ref().map(|t| t.span())),
            ("heading", part.heading.as_ref().map(|h| h.span())),
        ] {
            if let Some(sp) = sp {
                probs.add(
                    sp,
                    &format!("{key}.parts[{i}].{k2}"),
                    format!("`{k2}` belongs on the [init] / [goal] table, not on a part"),
                );
            }
        }
        match shape(p.get_ref(), &format!("{key}.parts[{i}]"), probs) {
            Some(s) => out.push(s),
            None => all = false,
        }
    }
    if !all {
        return None;
    }
    Some(Shape::Union(out))
}

fn dynamics(
    d: &super::raw::RawDynamics,
    axes: &[String; 2],
    goal: Option<&Shape>,
    step_budget: u64,
    probs: &mut Problems,
) -> Option<Dynamics> {
    let (p, c, mut ok) = dynamics_axes(d, axes, probs);
    let rate = positive(&d.progress_rate, "dynamics.progress_rate", probs);
    let dt = positive(&d.dt, "dynamics.dt", probs);
    let horizon = positive(&d.horizon, "dynamics.horizon", probs);
    if let (Some(dt), Some(h)) = (dt, horizon) {
        ok &= steps_fit(d, dt, h, step_budget, probs);
    }
    let (accel, vel) = motion_bounds(d, &mut ok, probs);
    let v0 = finite_or_absent(&d.initial_velocity, "dynamics.initial_velocity", probs);
    let reference = finite_or_absent(&d.reference, "dynamics.reference", probs);
    let speed_ref = finite_or_absent(&d.speed_reference, "dynamics.speed_reference", probs);
    if let (Some(Some(v)), Some(b)) = (v0, vel)
        && (v < b[0] || v > b[1])
    {
        if let Some(s) = &d.initial_velocity {
            probs.add(
                s.span(),
                "dynamics.initial_velocity",
                format!("initial velocity {v} is outside velocity_bounds"),
            );
        }
        ok = false;
    }
    let cost = cost_weights(d, &mut ok, probs);
    let (p, c) = (p?, c?);
    let v0 = v0?.unwrap_or(0.0);
    let reference = match reference? {
        Some(r) => r,
        None => goal?.bbox().center()[c],
    };
    if !ok {
        return None;
    }
    Some(Dynamics {
        progress_axis: p,
        progress_rate: rate?,
        initial_velocity: v0,
        velocity_bounds: vel?,
        accel_bounds: accel?,
        // the step that makes T exactly N steps (it differs from the spec's
        // dt by at most 1e-9 of it): every stage places the goal at N dt = T
        dt: horizon? / whole_steps(horizon?, dt?)? as f64,
        horizon: horizon?,
        reference,
        speed_reference: speed_ref?.unwrap_or(v0),
        cost,
    })
}

/// The model and the progress and control axes (indices into `axes`), and
/// whether the model and the axes' pairing are good.
fn dynamics_axes(
    d: &super::raw::RawDynamics,
    axes: &[String; 2],
    probs: &mut Problems,
) -> (Option<usize>, Option<usize>, bool) {
    let mut ok = true;
    if d.model.get_ref() != "double-integrator" {
        probs.push(
            d.model.span(),
            "dynamics.model",
            format!("unknown model {:?}", d.model.get_ref()),
            Some("version 1 supports model = \"double-integrator\"".into()),
        );
        ok = false;
    }
    let axis = |s: &Spanned<String>, key: &str, probs: &mut Problems| -> Option<usize> {
        let i = axes.iter().position(|a| a == s.get_ref());
        if i.is_none() {
            probs.add(
                s.span(),
                key,
                format!("{:?} is not one of space.axes {:?}", s.get_ref(), axes),
            );
        }
        i
    };
    let p = axis(&d.progress_axis, "dynamics.progress_axis", probs);
    let c = axis(&d.control_axis, "dynamics.control_axis", probs);
    if let (Some(p), Some(c)) = (p, c)
        && p == c
    {
        probs.add(
            d.control_axis.span(),
            "dynamics.control_axis",
            "control_axis must differ from progress_axis",
        );
        ok = false;
    }
    (p, c, ok)
}

/// Is the horizon `h` a whole number of steps `dt`, at least one and
/// within the step budget? Each failure is a located error.
fn steps_fit(
    d: &super::raw::RawDynamics,
    dt: f64,
    h: f64,
    step_budget: u64,
    probs: &mut Problems,
) -> bool {
    if h < dt {
        probs.add(
            d.horizon.span(),
            "dynamics.horizon",
            format!("horizon {h} is shorter than one step dt = {dt}"),
        );
        return false;
    } else if h / dt > step_budget as f64 {
        probs.push(
            d.horizon.span(),
            "dynamics.horizon",
            format!(
                "horizon {h} / dt {dt} = {:.0} steps, above the budget of {step_budget} steps",
                h / dt
            ),
            Some(format!(
                "use a horizon of at most {} or a larger dt, or raise the budget with --max-steps (at most {})",
                fmt_num(step_budget as f64 * dt),
                super::MAX_STEP_BUDGET
            )),
        );
        return false;
    } else if whole_steps(h, dt).is_none() {
        // the goal holds at t = T: a partial last step would put it (and
        // the walls) at N dt instead
        let q = h / dt;
        let (lo, hi) = (q.floor().max(1.0), q.ceil());
        probs.add(
            d.horizon.span(),
            "dynamics.horizon",
            format!(
                "horizon {h} is not a whole number of steps dt = {dt} ({q:.4} steps); use horizon = {} or {}, or a dt that divides it",
                fmt_num(lo * dt),
                fmt_num(hi * dt)
            ),
        );
        return false;
    }
    true
}

/// The acceleration and velocity bounds (velocity unbounded when absent);
/// `ok` turns false where the acceleration's are not finite.
fn motion_bounds(
    d: &super::raw::RawDynamics,
    ok: &mut bool,
    probs: &mut Problems,
) -> (Option<[f64; 2]>, Option<[f64; 2]>) {
    let pair = |v: &Spanned<Arr<f64, 2>>, key: &str, probs: &mut Problems| -> Option<[f64; 2]> {
        let x = v.get_ref().0;
        if !x.iter().all(|a| a.is_finite()) || x[0] >= x[1] {
            probs.add(
                v.span(),
                key,
                format!(
                    "bounds must be finite [lo, hi] with lo < hi (leave the key out for no bound), got [{}, {}]",
                    x[0], x[1]
                ),
            );
            None
        } else {
            Some(x)
        }
    };
    let accel = pair(&d.accel_bounds, "dynamics.accel_bounds", probs);
    if let Some(a) = accel
        && !a.iter().all(|v| v.is_finite())
    {
        probs.add(
            d.accel_bounds.span(),
            "dynamics.accel_bounds",
            "acceleration bounds must be finite",
        );
        *ok = false;
    }
    let vel = match &d.velocity_bounds {
        Some(v) => pair(v, "dynamics.velocity_bounds", probs),
        None => Some([f64::NEG_INFINITY, f64::INFINITY]),
    };
    (accel, vel)
}

/// An optional number: `Some(None)` when absent, `None` (a located error)
/// when not finite.
fn finite_or_absent(
    v: &Option<Spanned<f64>>,
    key: &str,
    probs: &mut Problems,
) -> Option<Option<f64>> {
    match v {
        Some(x) if !x.get_ref().is_finite() => {
            probs.add(
                x.span(),
                key,
                format!("must be finite, got {}", x.get_ref()),
            );
            None
        }
        Some(x) => Some(Some(*x.get_ref())),
        None => Some(None),
    }
}

/// `[dynamics.cost]`'s weights over the defaults (track 1, speed 0,
/// effort 0.1); `ok` turns false at a weight that is not finite and >= 0.
fn cost_weights(d: &super::raw::RawDynamics, ok: &mut bool, probs: &mut Problems) -> Cost {
    let mut cost = Cost {
        track: 1.0,
        speed: 0.0,
        effort: 0.1,
    };
    if let Some(cs) = &d.cost {
        let cs = cs.get_ref();
        for (slot, v, key) in [
            (&mut cost.track, &cs.track, "dynamics.cost.track"),
            (&mut cost.speed, &cs.speed, "dynamics.cost.speed"),
            (&mut cost.effort, &cs.effort, "dynamics.cost.effort"),
        ] {
            if let Some(x) = v {
                let val = *x.get_ref();
                if val.is_finite() && val >= 0.0 {
                    *slot = val;
                } else {
                    probs.add(
                        x.span(),
                        key,
                        format!("cost weight must be finite and >= 0, got {val}"),
                    );
                    *ok = false;
                }
            }
        }
    }
    cost
}

/// Trainer keys this version knows, with their kind (integer or number).
pub const TRAIN_INT_KEYS: [&str; 14] = [
    "seed",
    "iterations",
    "components",
    "envs",
    "batch",
    "buffer",
    "warmup",
    "hidden",
    "layers",
    "eval_every",
    "eval_starts",
    "checkpoint_every",
    "stop_after_ok_evals",
    "episode_steps",
];
pub const TRAIN_FLOAT_KEYS: [&str; 17] = [
    "gamma",
    "tau",
    "lr",
    "lr_final",
    "alpha_lr",
    "init_alpha",
    "lipschitz",
    "penalty",
    "goal_reward",
    "fwd_kl",
    "component_spread",
    "max_accel",
    "max_speed",
    "dt",
    "car_distance_min",
    "car_distance_max",
    "constraint_margin",
];

pub(super) fn train(t: &Spanned<toml::Table>, probs: &mut Problems) -> Train {
    let span = t.span();
    let table = t.get_ref();
    let mut out = Train::default();
    match table.get("env") {
        Some(toml::Value::String(e)) if e == "point-mass" => out.env = Some(TrainEnv::PointMass),
        Some(toml::Value::String(e)) if e == "vehicle-3dof" => {
            out.env = Some(TrainEnv::Vehicle3Dof)
        }
        Some(other) => probs.push(
            span.clone(),
            "train.env",
            format!("unknown training environment {other}"),
            Some("expected \"point-mass\" or \"vehicle-3dof\"".into()),
        ),
        None => probs.add(span.clone(), "train.env", "[train] needs `env`"),
    }
    for (k, v) in table {
        if k == "env" {
            continue;
        }
        if k == "task" {
            match v.as_str() {
                Some(t @ ("bypass" | "encounter")) => out.task = Some(t.to_string()),
                _ => probs.push(
                    span.clone(),
                    "train.task",
                    format!("unknown task {v}"),
                    Some("expected \"bypass\" or \"encounter\" (vehicle-3dof layouts)".into()),
                ),
            }
            continue;
        }
        if TRAIN_INT_KEYS.contains(&k.as_str()) {
            match v.as_integer() {
                Some(x) if x >= i64::from(k != "seed" && k != "warmup") => {
                    out.ints.push((k.clone(), x))
                }
                _ => probs.add(
                    span.clone(),
                    &format!("train.{k}"),
                    format!(
                        "must be a non-negative integer (positive except seed, warmup), got {v}"
                    ),
                ),
            }
        } else if TRAIN_FLOAT_KEYS.contains(&k.as_str()) {
            let x = v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
            match x {
                Some(x)
                    if x.is_finite() && x >= 0.0 && !((k == "gamma" || k == "tau") && x > 1.0) =>
                {
                    out.floats.push((k.clone(), x))
                }
                _ => probs.add(
                    span.clone(),
                    &format!("train.{k}"),
                    format!("invalid value {v}"),
                ),
            }
        } else {
            out.unknown.push(k.clone());
        }
    }
    out
}

/// N when the horizon is N whole steps of dt (to 1e-9 of a step).
pub fn whole_steps(horizon: f64, dt: f64) -> Option<usize> {
    let q = horizon / dt;
    let n = q.round();
    (n >= 1.0 && (q - n).abs() <= 1e-9 * n).then_some(n as usize)
}

/// A number as a spec would write it: the shortest form that reads back
/// (up to float noise in the 12th digit).
fn fmt_num(x: f64) -> String {
    let r = format!("{:.12}", x);
    let r = r.trim_end_matches('0').trim_end_matches('.');
    if r.is_empty() || r == "-" {
        "0".into()
    } else {
        r.to_string()
    }
}

type RawPoints = Option<Spanned<Vec<Arr<f64, 2>>>>;

/// Vertices of a raw shape: its points, its holes' points, its parts'.
pub(super) fn vertices(
    points: &RawPoints,
    holes: &Option<Spanned<Vec<Vec<Arr<f64, 2>>>>>,
    parts: &Option<Spanned<Vec<Spanned<RawShape>>>>,
) -> usize {
    points.as_ref().map_or(0, |p| p.get_ref().len())
        + holes
            .as_ref()
            .map_or(0, |h| h.get_ref().iter().map(Vec::len).sum())
        + parts.as_ref().map_or(0, |ps| {
            ps.get_ref()
                .iter()
                .map(|s| {
                    let s = s.get_ref();
                    vertices(&s.points, &s.holes, &s.parts)
                })
                .sum()
        })
}

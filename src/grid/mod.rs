//! The sound grid: every closed cell gets three-valued memberships in
//! X_cstr, X_init and X_goal, decided by conservative geometry against the
//! closed cell square (never by sampling its centre).
//!
//! One byte per cell: bits 0-1 X_cstr ([`Cstr`]), bits 2-3 X_init and bits
//! 4-5 X_goal ([`Member`]).

use crate::geometry::{Aabb, Pt, Shape};
use crate::spec::{OccupancyMap, Problem};

pub mod grid3;

use rayon::prelude::*;

/// A cell's relation to X_cstr.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Cstr {
    /// The closed cell lies inside X_cstr.
    Free = 0,
    /// Undecided at this resolution.
    Mixed = 1,
    /// The closed cell lies inside X_viol (or outside the box).
    Blocked = 2,
}

/// A cell's relation to X_init or X_goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Member {
    /// The cell does not meet the set.
    Out = 0,
    /// The cell may meet the set.
    Maybe = 1,
    /// The closed cell lies inside the set.
    In = 2,
}

#[derive(Debug, Clone)]
pub struct Grid {
    pub nx: usize,
    pub ny: usize,
    pub origin: Pt,
    pub h: f64,
    cells: Vec<u8>,
    /// The Blocked cells' components, labeled once on first use (the
    /// cells never change after rasterizing).
    blocked: std::sync::OnceLock<crate::kernel::label::Labels>,
}

/// Number of cells along an extent, tolerant of rounding (10.0 / 0.1 = 100).
pub fn cells_along(extent: f64, h: f64) -> usize {
    let q = extent / h;
    let r = q.round();
    if (q - r).abs() <= 1e-9 * r.max(1.0) {
        r.max(1.0) as usize
    } else {
        q.ceil().max(1.0) as usize
    }
}

impl Grid {
    /// Labels of the Blocked cells (4-adjacency) over the whole grid, computed
    /// once: topology, walls, the sweep and the interval graph share them.
    pub fn blocked_labels(&self) -> &crate::kernel::label::Labels {
        self.blocked.get_or_init(|| {
            let w = crate::kernel::label::Window {
                x0: 0,
                y0: 0,
                w: self.nx,
                h: self.ny,
            };
            crate::kernel::label::label(w, false, |i, j| {
                self.cstr(i as usize, j as usize) == Cstr::Blocked
            })
        })
    }

    pub fn cell_box(&self, i: usize, j: usize) -> Aabb {
        let lo = [
            self.origin[0] + i as f64 * self.h,
            self.origin[1] + j as f64 * self.h,
        ];
        Aabb::new(
            lo,
            [
                self.origin[0] + (i + 1) as f64 * self.h,
                self.origin[1] + (j + 1) as f64 * self.h,
            ],
        )
    }
    pub fn center(&self, i: usize, j: usize) -> Pt {
        [
            self.origin[0] + (i as f64 + 0.5) * self.h,
            self.origin[1] + (j as f64 + 0.5) * self.h,
        ]
    }
    #[inline]
    pub fn idx(&self, i: usize, j: usize) -> usize {
        j * self.nx + i
    }
    #[inline]
    pub fn cstr(&self, i: usize, j: usize) -> Cstr {
        decode_cstr(self.cells[j * self.nx + i])
    }
    #[inline]
    pub fn init(&self, i: usize, j: usize) -> Member {
        decode_member(self.cells[j * self.nx + i] >> 2)
    }
    #[inline]
    pub fn goal(&self, i: usize, j: usize) -> Member {
        decode_member(self.cells[j * self.nx + i] >> 4)
    }
    pub fn len(&self) -> usize {
        self.cells.len()
    }
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }
    /// The cell containing `p` (the lower-left one on shared edges).
    pub fn cell_of(&self, p: Pt) -> Option<(usize, usize)> {
        let fx = (p[0] - self.origin[0]) / self.h;
        let fy = (p[1] - self.origin[1]) / self.h;
        if !(fx >= 0.0 && fy >= 0.0) {
            return None;
        }
        let (i, j) = (fx.floor() as usize, fy.floor() as usize);
        (i < self.nx && j < self.ny).then_some((i, j))
    }
    /// Count of cells per X_cstr value: [free, mixed, blocked].
    pub fn cstr_counts(&self) -> [usize; 3] {
        let mut c = [0usize; 3];
        for &b in &self.cells {
            c[(b & 3) as usize] += 1;
        }
        c
    }
}

fn decode_cstr(b: u8) -> Cstr {
    match b & 3 {
        0 => Cstr::Free,
        2 => Cstr::Blocked,
        _ => Cstr::Mixed,
    }
}

fn decode_member(b: u8) -> Member {
    match b & 3 {
        0 => Member::Out,
        2 => Member::In,
        _ => Member::Maybe,
    }
}

/// Membership of the closed box `b` in a set, conservatively.
pub fn member_of(shape: &Shape, b: &Aabb, tol: f64) -> Member {
    if shape.contains_box(b, 0.0, tol) {
        Member::In
    } else if shape.dist_box(b) <= tol {
        Member::Maybe
    } else {
        Member::Out
    }
}

/// Rasterizes the problem at cell size `p.cell`, parallel over rows.
pub fn rasterize(p: &Problem) -> Grid {
    let h = p.cell;
    let nx = cells_along(p.bounds.hi[0] - p.bounds.lo[0], h);
    let ny = cells_along(p.bounds.hi[1] - p.bounds.lo[1], h);
    let mut grid = Grid {
        nx,
        ny,
        origin: p.bounds.lo,
        h,
        cells: vec![0u8; nx * ny],
        blocked: std::sync::OnceLock::new(),
    };
    let tol = p.tolerance();
    let r = p.footprint_radius;
    let init_bb = p.init.bbox().inflate(tol);
    let goal_bb = p.goal.bbox().inflate(tol);
    let ob_bbs: Vec<Aabb> = p
        .obstacles
        .iter()
        .map(|o| o.shape.bbox().inflate(r + tol))
        .collect();
    let origin = grid.origin;
    let cell_box = move |i: usize, j: usize| {
        Aabb::new(
            [origin[0] + i as f64 * h, origin[1] + j as f64 * h],
            [
                origin[0] + (i + 1) as f64 * h,
                origin[1] + (j + 1) as f64 * h,
            ],
        )
    };
    let fast_map = p.map.as_ref().map(|m| MapRows::new(m, &grid, r));
    let on_border = move |i: usize, j: usize| i == 0 || j == 0 || i + 1 == nx || j + 1 == ny;
    grid.cells
        .par_chunks_mut(nx)
        .enumerate()
        .for_each(|(j, row)| {
            let band = Aabb::new(
                [f64::NEG_INFINITY, origin[1] + j as f64 * h],
                [f64::INFINITY, origin[1] + (j + 1) as f64 * h],
            );
            let active: Vec<usize> = (0..p.obstacles.len())
                .filter(|&k| ob_bbs[k].intersects(&band))
                .collect();
            let map_row = fast_map.as_ref().map(|f| f.row(j));
            for (i, slot) in row.iter_mut().enumerate() {
                let b = cell_box(i, j);
                let mut meets = !p.bounds.contains_box(&b);
                let mut blocked = false;
                for &k in &active {
                    if !ob_bbs[k].intersects(&b) {
                        continue;
                    }
                    let s = &p.obstacles[k].shape;
                    if s.contains_box(&b, r, tol)
                        || (on_border(i, j) && s.contains_box_within(&b, r, tol, &p.bounds))
                    {
                        blocked = true;
                        break;
                    }
                    if !meets && s.dist_box(&b) <= r + tol {
                        meets = true;
                    }
                }
                if !blocked && let (Some(f), Some(mr)) = (&fast_map, &map_row) {
                    let (mm, inside) = f.query(mr, i);
                    blocked = inside;
                    meets |= mm;
                }
                let c = if blocked {
                    Cstr::Blocked
                } else if meets {
                    Cstr::Mixed
                } else {
                    Cstr::Free
                };
                let mi = if init_bb.intersects(&b) {
                    member_of(&p.init, &b, tol)
                } else {
                    Member::Out
                };
                let mg = if goal_bb.intersects(&b) {
                    member_of(&p.goal, &b, tol)
                } else {
                    Member::Out
                };
                *slot = c as u8 | (mi as u8) << 2 | (mg as u8) << 4;
            }
        });
    grid
}

/// Per-row prefix counts over a map, so each cell's pixel query is O(1).
struct MapRows<'a> {
    m: &'a OccupancyMap,
    nx: usize,
    /// Per grid column: closed pixel column range (expanded by the footprint), open range.
    cols_closed: Vec<Option<(usize, usize)>>,
    cols_open: Vec<Option<(usize, usize)>>,
    rows_closed: Vec<Option<(usize, usize)>>,
    rows_open: Vec<Option<(usize, usize)>>,
    inside_extent: Vec<bool>,
    inside_extent_rows: Vec<bool>,
}

struct MapRow {
    /// prefix[c+1] = number of pixel columns <= c with an obstacle in the closed row band
    any_prefix: Vec<u32>,
    /// prefix over pixel columns that are obstacle in every row of the open band
    all_prefix: Vec<u32>,
    open_rows: bool,
}

impl<'a> MapRows<'a> {
    fn new(m: &'a OccupancyMap, g: &Grid, r: f64) -> Self {
        let ext = m.extent();
        let cb = |i: usize, axis: usize| {
            (
                g.origin[axis] + i as f64 * g.h,
                g.origin[axis] + (i + 1) as f64 * g.h,
            )
        };
        let mut s = MapRows {
            m,
            nx: g.nx,
            cols_closed: vec![],
            cols_open: vec![],
            rows_closed: vec![],
            rows_open: vec![],
            inside_extent: vec![],
            inside_extent_rows: vec![],
        };
        for i in 0..g.nx {
            let (lo, hi) = cb(i, 0);
            s.cols_closed.push(m.closed_range(0, lo - r, hi + r));
            s.cols_open.push(m.open_range(0, lo, hi));
            s.inside_extent.push(ext.lo[0] <= lo && hi <= ext.hi[0]);
        }
        for j in 0..g.ny {
            let (lo, hi) = cb(j, 1);
            s.rows_closed.push(m.closed_range(1, lo - r, hi + r));
            s.rows_open.push(m.open_range(1, lo, hi));
            s.inside_extent_rows
                .push(ext.lo[1] <= lo && hi <= ext.hi[1]);
        }
        s
    }

    fn row(&self, j: usize) -> MapRow {
        let w = self.m.width;
        let mut any_prefix = vec![0u32; w + 1];
        let mut all_prefix = vec![0u32; w + 1];
        let mut any = vec![false; w];
        if let Some((r0, r1)) = self.rows_closed[j] {
            for row in r0..=r1 {
                let base = row * w;
                for (a, &o) in any.iter_mut().zip(&self.m.obstacle[base..base + w]) {
                    *a |= o;
                }
            }
        }
        let open_rows = self.rows_open[j].is_some() && self.inside_extent_rows[j];
        let mut all = vec![open_rows; w];
        if let Some((r0, r1)) = self.rows_open[j] {
            for row in r0..=r1 {
                let base = row * w;
                for (a, &o) in all.iter_mut().zip(&self.m.obstacle[base..base + w]) {
                    *a &= o;
                }
            }
        }
        for c in 0..w {
            any_prefix[c + 1] = any_prefix[c] + u32::from(any[c]);
            all_prefix[c + 1] = all_prefix[c] + u32::from(all[c]);
        }
        MapRow {
            any_prefix,
            all_prefix,
            open_rows,
        }
    }

    fn query(&self, row: &MapRow, i: usize) -> (bool, bool) {
        debug_assert!(i < self.nx);
        let meets = match self.cols_closed[i] {
            Some((c0, c1)) => row.any_prefix[c1 + 1] > row.any_prefix[c0],
            None => false,
        };
        let inside = meets
            && row.open_rows
            && self.inside_extent[i]
            && match self.cols_open[i] {
                Some((c0, c1)) => {
                    (row.all_prefix[c1 + 1] - row.all_prefix[c0]) as usize == c1 - c0 + 1
                }
                None => false,
            };
        (meets, inside)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{LoadOptions, load_bytes};
    use std::path::Path;

    fn problem(body: &str) -> Problem {
        let text = format!(
            "version = 1\nname = \"t\"\n[space]\naxes = [\"x\", \"y\"]\nbounds = [[0.0, 10.0], [0.0, 10.0]]\ncell = 1.0\n{body}"
        );
        load_bytes(
            Path::new("t.toml"),
            text.as_bytes(),
            &LoadOptions::default(),
        )
        .expect("test spec")
    }

    #[test]
    fn cells_along_is_robust_to_rounding() {
        assert_eq!(cells_along(10.0, 0.1), 100);
        assert_eq!(cells_along(50.0, 0.05), 1000);
        assert_eq!(cells_along(1.0, 0.3), 4);
    }

    #[test]
    fn rect_obstacle_gives_blocked_inside_and_mixed_on_its_border() {
        let p = problem(
            "[[obstacles]]\nkind = \"rect\"\ncenter = [5.0, 5.0]\nsize = [2.5, 2.5]\n\
             [init]\nkind = \"point\"\nat = [0.5, 0.5]\n[goal]\nkind = \"point\"\nat = [9.5, 9.5]\n",
        );
        let g = rasterize(&p);
        assert_eq!((g.nx, g.ny), (10, 10));
        assert_eq!(g.cstr(4, 4), Cstr::Blocked);
        assert_eq!(g.cstr(5, 5), Cstr::Blocked);
        // overlapping the obstacle: undecided
        assert_eq!(g.cstr(3, 4), Cstr::Mixed);
        assert_eq!(g.cstr(2, 4), Cstr::Free);
        assert_eq!(g.cstr(1, 1), Cstr::Free);
        assert_eq!(g.init(0, 0), Member::Maybe);
        assert_eq!(g.init(5, 0), Member::Out);
    }

    #[test]
    fn thin_obstacle_is_never_blocked_but_never_free() {
        let p = problem(
            "[[obstacles]]\nkind = \"segment\"\nfrom = [2.5, 0.0]\nto = [2.5, 10.0]\n\
             [init]\nkind = \"point\"\nat = [0.5, 0.5]\n[goal]\nkind = \"point\"\nat = [9.5, 9.5]\n",
        );
        let g = rasterize(&p);
        for j in 0..10 {
            assert_eq!(g.cstr(2, j), Cstr::Mixed);
            assert_eq!(g.cstr(1, j), Cstr::Free);
        }
    }
}

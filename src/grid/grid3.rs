//! The three-axis grid: every closed cell of (x, y, third) is `Free`,
//! `Blocked` or `Mixed`, decided by the kernel's conservative sweeps
//! (`kernel::space3`): a moving obstacle over the cell's time interval, a
//! rotating footprint over its heading interval. The cells tile the box
//! exactly (edges are the extent over the count), so a periodic heading
//! axis closes up; its Betti numbers come from `topology::cubical3::grid_betti`
//! (grid never calls topology).

use super::{Cstr, cells_along};
use crate::kernel::space3::{Box3, box_is_free_among, box_violation_among, touch_box};
use crate::spec::{Problem3, Third};
use rayon::prelude::*;

/// A three-valued grid over a three-axis box, x fastest.
#[derive(Debug, Clone)]
pub struct Grid3 {
    pub n: [usize; 3],
    pub lo: [f64; 3],
    /// Cell edges: the extent of each axis over its cell count.
    pub h: [f64; 3],
    pub periodic: bool,
    cells: Vec<Cstr>,
}

impl Grid3 {
    /// The closed box of cell (i, j, k).
    pub fn cell_box(&self, i: usize, j: usize, k: usize) -> Box3 {
        let idx = [i, j, k];
        Box3::new(
            std::array::from_fn(|a| self.lo[a] + idx[a] as f64 * self.h[a]),
            std::array::from_fn(|a| self.lo[a] + (idx[a] + 1) as f64 * self.h[a]),
        )
    }

    pub fn cstr(&self, i: usize, j: usize, k: usize) -> Cstr {
        self.cells[i + self.n[0] * (j + self.n[1] * k)]
    }

    pub fn len(&self) -> usize {
        self.cells.len()
    }

    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// Cells [free, mixed, blocked].
    pub fn counts(&self) -> [usize; 3] {
        let mut c = [0; 3];
        for v in &self.cells {
            c[*v as usize] += 1;
        }
        c
    }

    /// Per cell (x fastest): is it not `Blocked`? The closed non-`Blocked`
    /// cells are the outer approximation of X_cstr, whose Betti numbers
    /// `topology::cubical3::grid_betti` computes.
    pub fn outer_bits(&self) -> Vec<bool> {
        self.cells.iter().map(|c| *c != Cstr::Blocked).collect()
    }
}

impl Grid3 {
    /// The components of the closed `Free` cells, 26-adjacent (closed cells
    /// that share a corner share a point), wrapping around a periodic third
    /// axis: one label per cell, `u32::MAX` for cells that are not `Free`.
    pub fn free_components(&self) -> Vec<u32> {
        let [nx, ny, nz] = self.n;
        let mut label = vec![u32::MAX; self.cells.len()];
        let mut next = 0u32;
        let mut stack = Vec::new();
        for start in 0..self.cells.len() {
            if self.cells[start] != Cstr::Free || label[start] != u32::MAX {
                continue;
            }
            label[start] = next;
            stack.push(start);
            while let Some(c) = stack.pop() {
                let (i, j, k) = (c % nx, (c / nx) % ny, c / (nx * ny));
                for dk in -1i64..=1 {
                    let kk = k as i64 + dk;
                    let kk = if self.periodic {
                        kk.rem_euclid(nz as i64)
                    } else if kk < 0 || kk >= nz as i64 {
                        continue;
                    } else {
                        kk
                    };
                    for dj in -1i64..=1 {
                        let jj = j as i64 + dj;
                        if jj < 0 || jj >= ny as i64 {
                            continue;
                        }
                        for di in -1i64..=1 {
                            let ii = i as i64 + di;
                            if ii < 0 || ii >= nx as i64 {
                                continue;
                            }
                            let d = ii as usize + nx * (jj as usize + ny * kk as usize);
                            if self.cells[d] == Cstr::Free && label[d] == u32::MAX {
                                label[d] = next;
                                stack.push(d);
                            }
                        }
                    }
                }
            }
            next += 1;
        }
        label
    }
}

/// The grid's cells and edges, without their values.
fn unfilled(p: &Problem3) -> Grid3 {
    let mut n: [usize; 3] = std::array::from_fn(|a| cells_along(p.hi[a] - p.lo[a], p.cell[a]));
    let periodic = p.third == Third::Heading;
    if periodic {
        // a circle of fewer than 3 cells wraps onto itself
        n[2] = n[2].max(3);
    }
    Grid3 {
        n,
        lo: p.lo,
        h: std::array::from_fn(|a| (p.hi[a] - p.lo[a]) / n[a] as f64),
        periodic,
        cells: Vec::new(),
    }
}

/// Cells per side of the square tiles the obstacle index buckets by.
const TILE: usize = 8;

/// The obstacles that may matter to each tile of one layer (`k`): those
/// whose [`touch_box`] for the layer meets the tile's cells, with a cell
/// of margin against rounding. Tiles x fastest.
fn layer_index(p: &Problem3, g: &Grid3, k: usize) -> Vec<Vec<u32>> {
    let [nx, ny, _] = g.n;
    let (tx, ty) = (nx.div_ceil(TILE), ny.div_ceil(TILE));
    let mut tiles = vec![Vec::new(); tx * ty];
    let layer = g.cell_box(0, 0, k);
    // the cells (clamped to the grid) a plane interval may meet on axis a
    let span = |lo: f64, hi: f64, a: usize, n: usize| -> Option<(usize, usize)> {
        let f = |v: f64| ((v - g.lo[a]) / g.h[a]).floor();
        let (i0, i1) = (f(lo) - 1.0, f(hi) + 1.0);
        if i1 < 0.0 || i0 > (n - 1) as f64 || i0.is_nan() || i1.is_nan() {
            return None;
        }
        Some((i0.max(0.0) as usize, (i1.min((n - 1) as f64)) as usize))
    };
    for (o, ob) in p.obstacles.iter().enumerate() {
        let Some(q) = touch_box(p, ob, layer.lo[2], layer.hi[2]) else {
            continue;
        };
        let (Some((i0, i1)), Some((j0, j1))) =
            (span(q.lo[0], q.hi[0], 0, nx), span(q.lo[1], q.hi[1], 1, ny))
        else {
            continue;
        };
        for tj in j0 / TILE..=j1 / TILE {
            for ti in i0 / TILE..=i1 / TILE {
                tiles[ti + tx * tj].push(o as u32);
            }
        }
    }
    tiles
}

/// Rasterizes the problem: each cell decided by [`box_is_free`] and
/// [`box_violation`], in parallel over cells. Per layer of the third axis,
/// an index of the obstacles by square tiles of cells ([`touch_box`])
/// gives each cell only the obstacles that can matter to it, so the cost
/// grows with the cells plus the cells each obstacle's sweep can touch,
/// not with cells times obstacles; the predicates give the same answer
/// with those obstacles as with all ([`box_is_free_among`]).
pub fn rasterize3(p: &Problem3) -> Grid3 {
    let g = unfilled(p);
    let n = g.n;
    let index: Vec<Vec<Vec<u32>>> = (0..n[2])
        .into_par_iter()
        .map(|k| layer_index(p, &g, k))
        .collect();
    let tx = n[0].div_ceil(TILE);
    fill(p, &|i, j, k| &index[k][i / TILE + tx * (j / TILE)])
}

/// [`rasterize3`] without the index: every obstacle for every cell (the
/// oracle the index is tested against).
pub fn rasterize3_plain(p: &Problem3) -> Grid3 {
    let all: Vec<u32> = (0..p.obstacles.len() as u32).collect();
    fill(p, &|_, _, _| &all)
}

/// The grid with each cell (i, j, k) decided by [`box_is_free_among`] and
/// [`box_violation_among`] over the obstacles `near(i, j, k)` (indices into
/// the spec's), in parallel over cells.
fn fill<'a>(p: &Problem3, near: &(dyn Fn(usize, usize, usize) -> &'a [u32] + Sync)) -> Grid3 {
    let mut g = unfilled(p);
    let n = g.n;
    let total = n[0] * n[1] * n[2];
    g.cells = (0..total)
        .into_par_iter()
        .map(|c| {
            let (i, j, k) = (c % n[0], (c / n[0]) % n[1], c / (n[0] * n[1]));
            let b = g.cell_box(i, j, k);
            let ids = near(i, j, k);
            let obs = || ids.iter().map(|&o| &p.obstacles[o as usize]);
            if box_is_free_among(p, &b, obs()) {
                Cstr::Free
            } else if box_violation_among(p, &b, obs()).is_some() {
                Cstr::Blocked
            } else {
                Cstr::Mixed
            }
        })
        .collect();
    g
}

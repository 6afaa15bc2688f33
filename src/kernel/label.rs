//! Connected components by runs: each row is cut into maximal runs of cells
//! satisfying a predicate, runs of neighbouring rows are joined (4- or
//! 8-adjacency) with a union-find (petgraph's). Memory is proportional to
//! the number of runs, not cells.

use petgraph::unionfind::UnionFind;
use rayon::prelude::*;

/// A rectangular window of cells, possibly reaching outside the grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    pub x0: i64,
    pub y0: i64,
    pub w: usize,
    pub h: usize,
}

/// Components of one predicate over a window.
#[derive(Debug, Clone)]
pub struct Labels {
    pub window: Window,
    /// runs[row_start[r]..row_start[r+1]] are the runs of local row r, as
    /// inclusive local column ranges.
    pub row_start: Vec<usize>,
    pub runs: Vec<(u32, u32)>,
    /// Component id of each run, numbered in scan order from 0.
    pub comp: Vec<u32>,
    pub count: usize,
    /// Does the component touch the window's border?
    pub touches_border: Vec<bool>,
}

impl Labels {
    /// Component of the cell at global coordinates (i, j), if it satisfies the predicate.
    pub fn component_at(&self, i: i64, j: i64) -> Option<u32> {
        let (li, lj) = (i - self.window.x0, j - self.window.y0);
        if li < 0 || lj < 0 || li as usize >= self.window.w || lj as usize >= self.window.h {
            return None;
        }
        let (a, b) = (self.row_start[lj as usize], self.row_start[lj as usize + 1]);
        let rs = &self.runs[a..b];
        let li = li as u32;
        let k = rs.partition_point(|r| r.1 < li);
        (k < rs.len() && rs[k].0 <= li).then(|| self.comp[a + k])
    }

    /// Components that do not touch the window border.
    pub fn bounded_count(&self) -> usize {
        self.touches_border.iter().filter(|t| !**t).count()
    }

    /// Every cell (global coordinates) of component `c`, row by row.
    pub fn cells_of(&self, c: u32) -> impl Iterator<Item = (i64, i64)> + '_ {
        (0..self.window.h).flat_map(move |r| {
            (self.row_start[r]..self.row_start[r + 1])
                .filter(move |&k| self.comp[k] == c)
                .flat_map(move |k| {
                    let (a, b) = self.runs[k];
                    (a..=b).map(move |i| (self.window.x0 + i64::from(i), self.window.y0 + r as i64))
                })
        })
    }

    /// Inclusive local-row runs of component `c` (global coordinates): (j, i0, i1).
    pub fn runs_of(&self, c: u32) -> Vec<(i64, i64, i64)> {
        let mut out = Vec::new();
        for r in 0..self.window.h {
            for k in self.row_start[r]..self.row_start[r + 1] {
                if self.comp[k] == c {
                    let (a, b) = self.runs[k];
                    out.push((
                        self.window.y0 + r as i64,
                        self.window.x0 + i64::from(a),
                        self.window.x0 + i64::from(b),
                    ));
                }
            }
        }
        out
    }
}

/// Labels the cells of `window` for which `pred(i, j)` (global coordinates)
/// holds, with 8-adjacency when `conn8`, else 4-adjacency.
pub fn label<F>(window: Window, conn8: bool, pred: F) -> Labels
where
    F: Fn(i64, i64) -> bool + Sync,
{
    let rows: Vec<Vec<(u32, u32)>> = (0..window.h)
        .into_par_iter()
        .map(|r| {
            let j = window.y0 + r as i64;
            let mut v = Vec::new();
            let mut start: Option<u32> = None;
            for c in 0..window.w {
                let on = pred(window.x0 + c as i64, j);
                match (on, start) {
                    (true, None) => start = Some(c as u32),
                    (false, Some(s)) => {
                        v.push((s, c as u32 - 1));
                        start = None;
                    }
                    _ => {}
                }
            }
            if let Some(s) = start {
                v.push((s, window.w as u32 - 1));
            }
            v
        })
        .collect();
    let mut row_start = Vec::with_capacity(window.h + 1);
    let mut runs = Vec::new();
    for r in &rows {
        row_start.push(runs.len());
        runs.extend_from_slice(r);
    }
    row_start.push(runs.len());
    drop(rows);
    let n = runs.len();
    let mut uf = UnionFind::<u32>::new(n);
    let slack = u32::from(conn8);
    for r in 1..window.h {
        let (pa, pb) = (row_start[r - 1], row_start[r]);
        let (ca, cb) = (row_start[r], row_start[r + 1]);
        let (mut p, mut c) = (pa, ca);
        while p < pb && c < cb {
            let (p0, p1) = runs[p];
            let (c0, c1) = runs[c];
            if p0 <= c1 + slack && c0 <= p1 + slack {
                uf.union(p as u32, c as u32);
            }
            // advance the run that ends first
            if p1 < c1 {
                p += 1;
            } else {
                c += 1;
            }
        }
    }
    let mut comp = vec![0u32; n];
    let mut root_id = vec![u32::MAX; n];
    let mut count = 0u32;
    for (k, slot) in comp.iter_mut().enumerate() {
        let root = uf.find_mut(k as u32) as usize;
        if root_id[root] == u32::MAX {
            root_id[root] = count;
            count += 1;
        }
        *slot = root_id[root];
    }
    let mut touches_border = vec![false; count as usize];
    for r in 0..window.h {
        for k in row_start[r]..row_start[r + 1] {
            let (a, b) = runs[k];
            if r == 0 || r + 1 == window.h || a == 0 || b as usize + 1 == window.w {
                touches_border[comp[k] as usize] = true;
            }
        }
    }
    Labels {
        window,
        row_start,
        runs,
        comp,
        count: count as usize,
        touches_border,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid<'a>(rows: &'a [&'a str]) -> impl Fn(i64, i64) -> bool + Sync + 'a {
        move |i, j| {
            let h = rows.len() as i64;
            if i < 0 || j < 0 || j >= h {
                return false;
            }
            let row = rows[(h - 1 - j) as usize].as_bytes();
            (i as usize) < row.len() && row[i as usize] == b'#'
        }
    }

    #[test]
    fn diagonal_cells_join_only_under_8_adjacency() {
        let g = grid(&["#.", ".#"]);
        let w = Window {
            x0: 0,
            y0: 0,
            w: 2,
            h: 2,
        };
        assert_eq!(label(w, true, &g).count, 2 - 1);
        assert_eq!(label(w, false, &g).count, 2);
    }

    #[test]
    fn ring_has_one_bounded_complement_component() {
        let rows = [".....", ".###.", ".#.#.", ".###.", "....."];
        let g = grid(&rows);
        let w = Window {
            x0: 0,
            y0: 0,
            w: 5,
            h: 5,
        };
        assert_eq!(label(w, true, &g).count, 1);
        let comp = label(w, false, |i, j| !g(i, j));
        assert_eq!(comp.count, 2);
        assert_eq!(comp.bounded_count(), 1);
        let hole = (0..comp.count as u32)
            .find(|c| !comp.touches_border[*c as usize])
            .expect("a hole");
        assert_eq!(comp.cells_of(hole).collect::<Vec<_>>(), vec![(2, 2)]);
        assert_eq!(comp.component_at(2, 2), Some(hole));
        assert_eq!(comp.component_at(1, 1), None);
    }
}

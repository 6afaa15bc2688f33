//! Betti numbers of a three-dimensional bitmap: b0, b1 and b2 of the union
//! of its closed voxels, one axis optionally periodic (a heading circle).
//!
//! The convention is the 3-D form of the plane's (8,4): the set is the union
//! of closed unit cubes, so cubes that share only a corner touch
//! (26-adjacency), and its complement is a union of open cubes and of the
//! open faces, edges and corners between empty cubes, which are connected
//! across faces only (6-adjacency). Over the grid's sound cells this is the
//! outer approximation of X_cstr.
//!
//! - b0: components of the set, by run labeling (26-adjacency).
//! - b2: the set lies in R^3, or in D^2 x S^1 inside S^3 when an axis is
//!   periodic; by Alexander duality b2 counts the bounded components of the
//!   complement, those that touch no face of a non-periodic axis beyond
//!   which the outside lies (6-adjacency labeling).
//! - b1 = b0 + b2 - chi, with the Euler characteristic chi = V - E + F - C of
//!   the union's closed cells, counted at each lattice vertex from the eight
//!   voxels around it (one table lookup).
//!
//! `tests/cubical3.rs` checks closed forms (a torus, a solid with a tunnel,
//! a hollow cube, the heading circle), and `benches/cubical3.rs` times it
//! beside GUDHI on the same bitmaps.

use rayon::prelude::*;

/// A bitmap of `n[0] x n[1] x n[2]` voxels, x fastest: voxel (i, j, k) is
/// `bits[i + n0 * (j + n1 * k)]`; at most one axis wraps around.
#[derive(Debug, Clone)]
pub struct Bitmap3 {
    pub n: [usize; 3],
    pub periodic: [bool; 3],
    pub bits: Vec<bool>,
}

/// b0, b1 and b2 of a bitmap's closed voxels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Betti3 {
    pub b0: usize,
    pub b1: usize,
    pub b2: usize,
}

/// Why a bitmap cannot be analyzed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BitmapError {
    #[error("a bitmap of {0:?} voxels needs {1} bits, got {2}")]
    Size([usize; 3], usize, usize),
    #[error("at most one axis may be periodic, got {0:?}")]
    Periodic([bool; 3]),
    #[error(
        "a periodic axis needs at least 3 voxels (a circle of fewer wraps onto itself), got {0}"
    )]
    ShortCircle(usize),
    #[error("{0:?} voxels exceed the 2^31 this labeling indexes")]
    TooLarge([usize; 3]),
}

impl Bitmap3 {
    pub fn new(n: [usize; 3], periodic: [bool; 3], bits: Vec<bool>) -> Result<Self, BitmapError> {
        let cells = n.iter().try_fold(1usize, |a, &b| a.checked_mul(b));
        match cells {
            None => return Err(BitmapError::TooLarge(n)),
            Some(c) if c > (1 << 31) => return Err(BitmapError::TooLarge(n)),
            Some(c) if c != bits.len() => return Err(BitmapError::Size(n, c, bits.len())),
            _ => {}
        }
        if periodic.iter().filter(|&&p| p).count() > 1 {
            return Err(BitmapError::Periodic(periodic));
        }
        if let Some(a) = (0..3).find(|&a| periodic[a] && n[a] < 3) {
            return Err(BitmapError::ShortCircle(n[a]));
        }
        Ok(Bitmap3 { n, periodic, bits })
    }

    /// The bitmap of `f(i, j, k)` over the voxels.
    pub fn from_fn(
        n: [usize; 3],
        periodic: [bool; 3],
        f: impl Fn(usize, usize, usize) -> bool + Sync,
    ) -> Result<Self, BitmapError> {
        let (nx, ny) = (n[0], n[1]);
        let bits = (0..n.iter().product::<usize>())
            .into_par_iter()
            .map(|c| f(c % nx, (c / nx) % ny, c / (nx * ny)))
            .collect();
        Bitmap3::new(n, periodic, bits)
    }

    fn at(&self, i: usize, j: usize, k: usize) -> bool {
        self.bits[i + self.n[0] * (j + self.n[1] * k)]
    }

    /// The same set with its axes reordered so that axis `order[a]` of
    /// `self` becomes axis `a`.
    fn permuted(&self, order: [usize; 3]) -> Bitmap3 {
        let n = order.map(|a| self.n[a]);
        let periodic = order.map(|a| self.periodic[a]);
        let mut bits = vec![false; self.bits.len()];
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let mut src = [0; 3];
                    src[order[0]] = i;
                    src[order[1]] = j;
                    src[order[2]] = k;
                    bits[i + n[0] * (j + n[1] * k)] = self.at(src[0], src[1], src[2]);
                }
            }
        }
        Bitmap3 { n, periodic, bits }
    }
}

/// b0, b1, b2 of the union of the bitmap's closed voxels.
pub fn betti3(map: &Bitmap3) -> Betti3 {
    // the labelings run along axis 0: put a periodic axis last
    let owned;
    let map = match map.periodic {
        [true, _, _] => {
            owned = map.permuted([1, 2, 0]);
            &owned
        }
        [_, true, _] => {
            owned = map.permuted([0, 2, 1]);
            &owned
        }
        _ => map,
    };
    let b0 = components(map);
    let b2 = bounded_complement(map);
    let chi = euler(map);
    let b1 = b0 as i64 + b2 as i64 - chi;
    debug_assert!(b1 >= 0, "chi {chi} exceeds b0 + b2");
    Betti3 {
        b0,
        b1: b1.max(0) as usize,
        b2,
    }
}

/// Maximal runs of voxels equal to `value` along axis 0, per row (j, k).
struct Runs {
    /// `(start, end)` half-open, all rows one after another.
    runs: Vec<(u32, u32)>,
    /// Row `r = j + n1 * k` holds `runs[row[r]..row[r + 1]]`.
    row: Vec<u32>,
}

fn runs(map: &Bitmap3, value: bool) -> Runs {
    let [nx, ny, nz] = map.n;
    let mut runs = Vec::new();
    let mut row = Vec::with_capacity(ny * nz + 1);
    for r in 0..ny * nz {
        row.push(runs.len() as u32);
        let line = &map.bits[r * nx..(r + 1) * nx];
        let mut i = 0;
        while i < nx {
            if line[i] == value {
                let s = i;
                while i < nx && line[i] == value {
                    i += 1;
                }
                runs.push((s as u32, i as u32));
            } else {
                i += 1;
            }
        }
    }
    row.push(runs.len() as u32);
    Runs { runs, row }
}

/// Union-find over run indices, with path halving.
struct Dsu(Vec<u32>);

impl Dsu {
    fn find(&mut self, mut a: u32) -> u32 {
        while self.0[a as usize] != a {
            let p = self.0[self.0[a as usize] as usize];
            self.0[a as usize] = p;
            a = p;
        }
        a
    }

    fn union(&mut self, a: u32, b: u32) {
        let (a, b) = (self.find(a), self.find(b));
        if a != b {
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            self.0[hi as usize] = lo;
        }
    }
}

/// Joins the runs of row `r` with those of row `s` that overlap them,
/// extended by `reach` voxels along axis 0 (1 for corner contact, 0 for
/// faces only).
fn join_rows(d: &mut Dsu, rs: &Runs, r: usize, s: usize, reach: u32) {
    let a = &rs.runs[rs.row[r] as usize..rs.row[r + 1] as usize];
    let b = &rs.runs[rs.row[s] as usize..rs.row[s + 1] as usize];
    let (oa, ob) = (rs.row[r], rs.row[s]);
    let (mut p, mut q) = (0, 0);
    while p < a.len() && q < b.len() {
        let (s0, e0) = a[p];
        let (s1, e1) = b[q];
        if s1 < e0 + reach && s0 < e1 + reach {
            d.union(oa + p as u32, ob + q as u32);
        }
        if e0 < e1 { p += 1 } else { q += 1 }
    }
}

/// The neighbouring rows (j', k') of row (j, k) that a labeling joins it
/// with: the earlier half of the 8 (corner contact) or 4 (faces), with the
/// last axis wrapping when it is periodic.
fn earlier_rows(map: &Bitmap3, j: usize, k: usize, corners: bool) -> impl Iterator<Item = usize> {
    let [_, ny, nz] = map.n;
    let wrap = map.periodic[2];
    let offsets: &[(i64, i64)] = if corners {
        &[(-1, 0), (-1, -1), (0, -1), (1, -1)]
    } else {
        &[(-1, 0), (0, -1)]
    };
    offsets.iter().filter_map(move |&(dj, dk)| {
        let j2 = j as i64 + dj;
        let mut k2 = k as i64 + dk;
        if j2 < 0 || j2 >= ny as i64 {
            return None;
        }
        if k2 < 0 {
            if !wrap {
                return None;
            }
            k2 += nz as i64;
        }
        Some(j2 as usize + ny * k2 as usize)
    })
}

/// Components of the set's voxels (26-adjacency).
fn components(map: &Bitmap3) -> usize {
    let (rs, mut d) = labeled(map, true, true);
    (0..rs.runs.len() as u32)
        .filter(|&r| d.find(r) == r)
        .count()
}

/// The runs of voxels equal to `value`, joined across rows that touch:
/// at corners and edges too (`corners`, 26-adjacency) or across faces only
/// (6-adjacency).
fn labeled(map: &Bitmap3, value: bool, corners: bool) -> (Runs, Dsu) {
    let [_, ny, nz] = map.n;
    let rs = runs(map, value);
    let mut d = Dsu((0..rs.runs.len() as u32).collect());
    let reach = u32::from(corners);
    for k in 0..nz {
        for j in 0..ny {
            let r = j + ny * k;
            for s in earlier_rows(map, j, k, corners) {
                join_rows(&mut d, &rs, r, s, reach);
            }
        }
    }
    (rs, d)
}

/// Components of the empty voxels (6-adjacency) that touch no face of a
/// non-periodic axis: the bounded components of the complement.
fn bounded_complement(map: &Bitmap3) -> usize {
    let [nx, ny, nz] = map.n;
    let (rs, mut d) = labeled(map, false, false);
    let mut open = vec![false; rs.runs.len()];
    for k in 0..nz {
        for j in 0..ny {
            let r = j + ny * k;
            let border_row = j == 0 || j + 1 == ny || (!map.periodic[2] && (k == 0 || k + 1 == nz));
            for q in rs.row[r]..rs.row[r + 1] {
                let (s, e) = rs.runs[q as usize];
                if border_row || s == 0 || e as usize == nx {
                    let root = d.find(q);
                    open[root as usize] = true;
                }
            }
        }
    }
    (0..rs.runs.len() as u32)
        .filter(|&q| d.find(q) == q && !open[q as usize])
        .count()
}

/// For each of the 256 occupancy patterns of the eight voxels around a
/// lattice vertex (bit `dx + 2 dy + 4 dz`, d = 0 the lower voxel along
/// that axis), the vertex minus the edges, plus the faces, minus the cube
/// that end at this vertex from below: chi is their sum over all vertices.
fn chi_table() -> [i8; 256] {
    let mut t = [0i8; 256];
    for (m, slot) in t.iter_mut().enumerate() {
        // the voxels below the vertex along every axis in `axes`
        let any_below = |axes: [bool; 3]| {
            (0..8).any(|b| m & (1 << b) != 0 && (0..3).all(|a| !axes[a] || (b >> a) & 1 == 0))
        };
        let mut v = i8::from(m != 0);
        for a in 0..3 {
            let mut axes = [false; 3];
            axes[a] = true;
            v -= i8::from(any_below(axes));
        }
        for (a, b) in [(0, 1), (0, 2), (1, 2)] {
            let mut axes = [false; 3];
            axes[a] = true;
            axes[b] = true;
            v += i8::from(any_below(axes));
        }
        v -= i8::from(any_below([true; 3]));
        *slot = v;
    }
    t
}

/// The Euler characteristic of the union of the closed voxels.
fn euler(map: &Bitmap3) -> i64 {
    let [nx, ny, nz] = map.n;
    let table = chi_table();
    let wrap = map.periodic[2];
    let vz = if wrap { nz } else { nz + 1 };
    let voxel = |i: i64, j: i64, k: i64| -> bool {
        if i < 0 || j < 0 || i >= nx as i64 || j >= ny as i64 {
            return false;
        }
        let k = if wrap {
            k.rem_euclid(nz as i64)
        } else if k < 0 || k >= nz as i64 {
            return false;
        } else {
            k
        };
        map.bits[i as usize + nx * (j as usize + ny * k as usize)]
    };
    (0..vz)
        .into_par_iter()
        .map(|k| {
            let k = k as i64;
            let mut sum = 0i64;
            for j in 0..=ny as i64 {
                // the four voxel columns around the vertex row, as bits
                // dy + 2 dz, slid along x
                let column = |i: i64| -> usize {
                    usize::from(voxel(i, j - 1, k - 1))
                        | usize::from(voxel(i, j, k - 1)) << 1
                        | usize::from(voxel(i, j - 1, k)) << 2
                        | usize::from(voxel(i, j, k)) << 3
                };
                let mut lower = 0; // the column at x-index i - 1
                for i in 0..=nx as i64 {
                    let upper = column(i);
                    let m = spread(lower) | spread(upper) << 1;
                    sum += i64::from(table[m]);
                    lower = upper;
                }
            }
            sum
        })
        .sum()
}

/// A column's bits `dy + 2 dz` moved to the mask positions `2 dy + 4 dz`.
fn spread(c: usize) -> usize {
    (c & 1) | (c & 2) << 1 | (c & 4) << 2 | (c & 8) << 3
}

/// b0, b1, b2 of the union of a 3-D grid's closed non-`Blocked` cells: the
/// outer approximation of X_cstr, as in the plane (the periodic third axis
/// wraps).
pub fn grid_betti(g: &crate::grid::grid3::Grid3) -> Betti3 {
    match Bitmap3::new(g.n, [false, false, g.periodic], g.outer_bits()) {
        Ok(m) => betti3(&m),
        // the budget and the period's cell count keep this unreachable;
        // report an empty set rather than panic
        Err(_) => Betti3 {
            b0: 0,
            b1: 0,
            b2: 0,
        },
    }
}

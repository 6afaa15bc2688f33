//! Exact facts about finite unions of closed axis-aligned rectangles, on the
//! compressed grid their edges make. Only comparisons of input numbers are
//! used, so the answers are exact.

use crate::geometry::{Aabb, Shape};
use crate::kernel::label::{Window, label};

/// The cells cut by every rectangle edge, with a frame around them.
pub struct Compressed {
    pub xs: Vec<f64>,
    pub ys: Vec<f64>,
    /// Row-major (len (xs-1)*(ys-1)): is the closed cell inside some rectangle?
    pub covered: Vec<bool>,
}

fn sorted_unique(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v.dedup();
    v
}

impl Compressed {
    pub fn new(rects: &[Aabb], extra: &[Aabb]) -> Compressed {
        let mut xs = Vec::new();
        let mut ys = Vec::new();
        let mut all = Aabb::empty();
        for r in rects.iter().chain(extra) {
            xs.extend([r.lo[0], r.hi[0]]);
            ys.extend([r.lo[1], r.hi[1]]);
            all = all.union(r);
        }
        let pad = 1.0
            + (all.hi[0] - all.lo[0])
                .abs()
                .max((all.hi[1] - all.lo[1]).abs());
        xs.extend([all.lo[0] - pad, all.hi[0] + pad]);
        ys.extend([all.lo[1] - pad, all.hi[1] + pad]);
        let xs = sorted_unique(xs);
        let ys = sorted_unique(ys);
        let (w, h) = (xs.len() - 1, ys.len() - 1);
        let mut covered = vec![false; w * h];
        for r in rects {
            let i0 = xs.partition_point(|x| *x < r.lo[0]);
            let i1 = xs.partition_point(|x| *x < r.hi[0]);
            let j0 = ys.partition_point(|y| *y < r.lo[1]);
            let j1 = ys.partition_point(|y| *y < r.hi[1]);
            for j in j0..j1 {
                for i in i0..i1 {
                    covered[j * w + i] = true;
                }
            }
        }
        Compressed { xs, ys, covered }
    }
    pub fn w(&self) -> usize {
        self.xs.len() - 1
    }
    pub fn h(&self) -> usize {
        self.ys.len() - 1
    }
    pub fn cell(&self, i: usize, j: usize) -> Aabb {
        Aabb::new([self.xs[i], self.ys[j]], [self.xs[i + 1], self.ys[j + 1]])
    }
    pub fn is_covered(&self, i: usize, j: usize) -> bool {
        self.covered[j * self.w() + i]
    }

    /// Does the complement of the union have a bounded component (a hole)?
    /// The union is closed, so its complement is 4-connected between cells.
    pub fn union_has_hole(&self) -> bool {
        let (w, h) = (self.w(), self.h());
        let l = label(Window { x0: 0, y0: 0, w, h }, false, |i, j| {
            !self.covered[j as usize * w + i as usize]
        });
        l.bounded_count() > 0
    }

    /// Is the union connected? (Closed cells touching at a corner connect.)
    pub fn union_components(&self) -> usize {
        let (w, h) = (self.w(), self.h());
        label(Window { x0: 0, y0: 0, w, h }, true, |i, j| {
            self.covered[j as usize * w + i as usize]
        })
        .count
    }

    /// Is `shape` inside the union? Every compressed cell the shape may meet
    /// (distance <= tol) must be covered; the frame guarantees the shape's
    /// bounding box is inside the compressed extent when it was passed as `extra`.
    pub fn covers_shape(&self, shape: &Shape, tol: f64) -> bool {
        let bb = shape.bbox().inflate(tol);
        let (w, h) = (self.w(), self.h());
        if !(self.xs[0] < bb.lo[0]
            && bb.hi[0] < self.xs[w]
            && self.ys[0] < bb.lo[1]
            && bb.hi[1] < self.ys[h])
        {
            return false;
        }
        for j in 0..h {
            for i in 0..w {
                let c = self.cell(i, j);
                if !c.intersects(&bb) || self.is_covered(i, j) {
                    continue;
                }
                if shape.dist_box(&c) <= tol {
                    return false;
                }
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(x0: f64, y0: f64, x1: f64, y1: f64) -> Aabb {
        Aabb::new([x0, y0], [x1, y1])
    }

    #[test]
    fn frame_of_four_rects_has_a_hole() {
        let rects = [
            r(0., 0., 3., 1.),
            r(0., 2., 3., 3.),
            r(0., 0., 1., 3.),
            r(2., 0., 3., 3.),
        ];
        let c = Compressed::new(&rects, &[]);
        assert!(c.union_has_hole());
        assert_eq!(c.union_components(), 1);
        let c2 = Compressed::new(&rects[..3], &[]);
        assert!(!c2.union_has_hole());
    }

    #[test]
    fn corner_touching_rects_make_no_hole_in_between() {
        // two rects touching at one corner: connected, and the complement
        // (two open quadrants meeting at that corner) is one unbounded piece.
        let rects = [r(0., 0., 1., 1.), r(1., 1., 2., 2.)];
        let c = Compressed::new(&rects, &[]);
        assert!(!c.union_has_hole());
        assert_eq!(c.union_components(), 1);
    }

    #[test]
    fn covers_shape_is_exact_on_aligned_edges() {
        let rects = [r(0., 0., 1., 1.), r(1., 0., 2., 1.)];
        let goal = Shape::rect([1.0, 0.5], [1.8, 0.8], 0.0);
        let c = Compressed::new(&rects, &[goal.bbox().inflate(1e-9)]);
        assert!(c.covers_shape(&goal, 1e-9));
        // touching the union's boundary from inside is conservatively refused
        let flush = Shape::rect([1.0, 0.5], [2.0, 1.0], 0.0);
        let c = Compressed::new(&rects, &[flush.bbox().inflate(1e-9)]);
        assert!(!c.covers_shape(&flush, 1e-9));
        let bigger = Shape::rect([1.0, 0.5], [2.2, 1.0], 0.0);
        let c = Compressed::new(&rects, &[bigger.bbox().inflate(1e-9)]);
        assert!(!c.covers_shape(&bigger, 1e-9));
    }
}

//! Exact winding numbers of closed polylines around points.

use super::Pt;

/// The winding number of a closed polyline around a point, or the fact that
/// the point lies on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Winding {
    Number(i64),
    OnCurve,
}

/// Winding number of the closed polyline `pts` (last vertex joins the first)
/// around `p`. Exact: every side decision is a robust orientation test.
pub fn winding_number(pts: &[Pt], p: Pt) -> Winding {
    let n = pts.len();
    let mut w: i64 = 0;
    for i in 0..n {
        let a = pts[i];
        let b = pts[(i + 1) % n];
        let o = robust::orient2d(
            robust::Coord { x: a[0], y: a[1] },
            robust::Coord { x: b[0], y: b[1] },
            robust::Coord { x: p[0], y: p[1] },
        );
        if o == 0.0
            && p[0] >= a[0].min(b[0])
            && p[0] <= a[0].max(b[0])
            && p[1] >= a[1].min(b[1])
            && p[1] <= a[1].max(b[1])
        {
            return Winding::OnCurve;
        }
        if a[1] <= p[1] {
            if b[1] > p[1] && o > 0.0 {
                w += 1;
            }
        } else if b[1] <= p[1] && o < 0.0 {
            w -= 1;
        }
    }
    Winding::Number(w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_winds_once_each_way() {
        let sq = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert_eq!(winding_number(&sq, [0.5, 0.5]), Winding::Number(1));
        let rev: Vec<_> = sq.iter().rev().copied().collect();
        assert_eq!(winding_number(&rev, [0.5, 0.5]), Winding::Number(-1));
        assert_eq!(winding_number(&sq, [2.0, 0.5]), Winding::Number(0));
        assert_eq!(winding_number(&sq, [1.0, 0.5]), Winding::OnCurve);
        assert_eq!(winding_number(&sq, [0.0, 0.0]), Winding::OnCurve);
    }

    #[test]
    fn double_loop_winds_twice() {
        let mut pts = Vec::new();
        for k in 0..16 {
            let t = k as f64 / 8.0 * std::f64::consts::PI * 2.0;
            pts.push([t.cos(), t.sin()]);
        }
        assert_eq!(winding_number(&pts, [0.0, 0.0]), Winding::Number(2));
    }
}

//! Occupancy maps in the ROS map_server convention (PGM P5 or P2).

use crate::geometry::Aabb;

/// What the map says about one pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MapCell {
    Free,
    /// Occupied or unknown: both count as obstacle.
    Obstacle,
}

/// A decoded occupancy map placed in the plane.
#[derive(Debug, Clone)]
pub struct OccupancyMap {
    pub width: usize,
    pub height: usize,
    pub resolution: f64,
    /// World coordinates of the lower-left corner.
    pub origin: [f64; 2],
    /// Row-major, row 0 at the BOTTOM (y = origin.y); `true` = obstacle.
    pub obstacle: Vec<bool>,
}

impl OccupancyMap {
    pub fn extent(&self) -> Aabb {
        Aabb::new(
            self.origin,
            [
                self.origin[0] + self.width as f64 * self.resolution,
                self.origin[1] + self.height as f64 * self.resolution,
            ],
        )
    }
    /// Pixel (col, row-from-bottom) is an obstacle.
    #[inline]
    pub fn is_obstacle(&self, col: usize, row: usize) -> bool {
        self.obstacle[row * self.width + col]
    }
    pub fn pixel_box(&self, col: usize, row: usize) -> Aabb {
        let r = self.resolution;
        Aabb::new(
            [
                self.origin[0] + col as f64 * r,
                self.origin[1] + row as f64 * r,
            ],
            [
                self.origin[0] + (col + 1) as f64 * r,
                self.origin[1] + (row + 1) as f64 * r,
            ],
        )
    }
    pub fn pixel_center(&self, col: usize, row: usize) -> [f64; 2] {
        self.pixel_box(col, row).center()
    }
    /// Pixel columns (or rows, `axis` 1) whose closed extent meets [lo, hi],
    /// clipped to the image; `None` if none does.
    pub fn closed_range(&self, axis: usize, lo: f64, hi: f64) -> Option<(usize, usize)> {
        let n = if axis == 0 { self.width } else { self.height };
        let a = ((lo - self.origin[axis]) / self.resolution - 1e-9).floor();
        let b = ((hi - self.origin[axis]) / self.resolution + 1e-9).floor();
        clip(a, b, n)
    }
    /// Pixels whose interior meets the open interval (lo, hi), clipped.
    pub fn open_range(&self, axis: usize, lo: f64, hi: f64) -> Option<(usize, usize)> {
        let n = if axis == 0 { self.width } else { self.height };
        let a = ((lo - self.origin[axis]) / self.resolution + 1e-9).floor();
        let b = ((hi - self.origin[axis]) / self.resolution - 1e-9).ceil() - 1.0;
        clip(a, b, n)
    }
    /// The pixels (column, row) whose closed extent meets the closed box `b`,
    /// row by row; `None` when none does. The one scan behind every map
    /// predicate, so they agree on which pixels a box touches.
    pub fn closed_pixels(&self, b: &Aabb) -> Option<impl Iterator<Item = (usize, usize)>> {
        let (c0, c1) = self.closed_range(0, b.lo[0], b.hi[0])?;
        let (r0, r1) = self.closed_range(1, b.lo[1], b.hi[1])?;
        Some((r0..=r1).flat_map(move |r| (c0..=c1).map(move |c| (c, r))))
    }
    /// The pixels whose interior meets the open box `b`; `None` when none does.
    pub fn open_pixels(&self, b: &Aabb) -> Option<impl Iterator<Item = (usize, usize)>> {
        let (c0, c1) = self.open_range(0, b.lo[0], b.hi[0])?;
        let (r0, r1) = self.open_range(1, b.lo[1], b.hi[1])?;
        Some((r0..=r1).flat_map(move |r| (c0..=c1).map(move |c| (c, r))))
    }
    /// The pixel containing `p`, if `p` is at least `tol` inside it.
    pub fn pixel_at(&self, p: [f64; 2], tol: f64) -> Option<(usize, usize)> {
        let fx = (p[0] - self.origin[0]) / self.resolution;
        let fy = (p[1] - self.origin[1]) / self.resolution;
        if !(fx >= 0.0 && fy >= 0.0) {
            return None;
        }
        let (c, r) = (fx.floor() as usize, fy.floor() as usize);
        if c >= self.width || r >= self.height {
            return None;
        }
        let b = self.pixel_box(c, r);
        let inside = p[0] - b.lo[0] >= tol
            && b.hi[0] - p[0] >= tol
            && p[1] - b.lo[1] >= tol
            && b.hi[1] - p[1] >= tol;
        inside.then_some((c, r))
    }
}

fn clip(a: f64, b: f64, n: usize) -> Option<(usize, usize)> {
    if !(a.is_finite() && b.is_finite()) || n == 0 {
        return None;
    }
    let a = a.max(0.0);
    let b = b.min(n as f64 - 1.0);
    if a > b {
        None
    } else {
        Some((a as usize, b as usize))
    }
}

/// Why a PGM file could not be decoded.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PgmError {
    #[error("not a PGM image (expected magic `P5` or `P2`)")]
    BadMagic,
    #[error("truncated or malformed PGM header")]
    BadHeader,
    #[error("PGM maxval {0} is not supported (1..=255)")]
    BadMaxval(u64),
    #[error("PGM pixel data is truncated: expected {expected} values, found {found}")]
    Truncated { expected: usize, found: usize },
    #[error("PGM pixel value {0} exceeds maxval")]
    BadValue(u64),
    #[error("PGM image is empty or too large ({0} x {1})")]
    BadSize(u64, u64),
}

/// Decodes PGM bytes into raw pixel values scaled to 0..=255, rows top to bottom.
pub fn decode_pgm(bytes: &[u8]) -> Result<(usize, usize, Vec<u8>), PgmError> {
    let binary = match bytes.get(0..2) {
        Some(b"P5") => true,
        Some(b"P2") => false,
        _ => return Err(PgmError::BadMagic),
    };
    let mut pos = 2;
    let mut header = [0u64; 3];
    for h in header.iter_mut() {
        *h = next_number(bytes, &mut pos).ok_or(PgmError::BadHeader)?;
    }
    let [w, h, maxval] = header;
    if w == 0 || h == 0 || w.saturating_mul(h) > (1u64 << 32) {
        return Err(PgmError::BadSize(w, h));
    }
    if maxval == 0 || maxval > 255 {
        return Err(PgmError::BadMaxval(maxval));
    }
    let n = (w * h) as usize;
    let scale = |v: u64| ((v * 255 + maxval / 2) / maxval) as u8;
    let mut out = Vec::with_capacity(n);
    if binary {
        // exactly one whitespace byte after maxval
        if pos >= bytes.len() || !bytes[pos].is_ascii_whitespace() {
            return Err(PgmError::BadHeader);
        }
        pos += 1;
        let data = &bytes[pos..];
        if data.len() < n {
            return Err(PgmError::Truncated {
                expected: n,
                found: data.len(),
            });
        }
        for &v in &data[..n] {
            if u64::from(v) > maxval {
                return Err(PgmError::BadValue(u64::from(v)));
            }
            out.push(scale(u64::from(v)));
        }
    } else {
        for found in 0..n {
            let v =
                next_number(bytes, &mut pos).ok_or(PgmError::Truncated { expected: n, found })?;
            if v > maxval {
                return Err(PgmError::BadValue(v));
            }
            out.push(scale(v));
        }
    }
    Ok((w as usize, h as usize, out))
}

fn next_number(bytes: &[u8], pos: &mut usize) -> Option<u64> {
    loop {
        while *pos < bytes.len() && bytes[*pos].is_ascii_whitespace() {
            *pos += 1;
        }
        if *pos < bytes.len() && bytes[*pos] == b'#' {
            while *pos < bytes.len() && bytes[*pos] != b'\n' {
                *pos += 1;
            }
            continue;
        }
        break;
    }
    let start = *pos;
    while *pos < bytes.len() && bytes[*pos].is_ascii_digit() {
        *pos += 1;
    }
    if start == *pos || *pos - start > 12 {
        return None;
    }
    std::str::from_utf8(&bytes[start..*pos]).ok()?.parse().ok()
}

/// Applies the ROS thresholds: p = (255 - v)/255 (v/255 when negated);
/// p > occupied is an obstacle, p < free is free, else unknown = obstacle.
/// Flips rows so that row 0 is the bottom of the image.
pub fn classify(
    width: usize,
    height: usize,
    values: &[u8],
    occupied: f64,
    free: f64,
    negate: bool,
) -> Vec<bool> {
    let mut out = vec![true; width * height];
    for top_row in 0..height {
        let row = height - 1 - top_row;
        for col in 0..width {
            let v = f64::from(values[top_row * width + col]);
            let p = if negate {
                v / 255.0
            } else {
                (255.0 - v) / 255.0
            };
            out[row * width + col] = p >= free || p > occupied;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p2_and_p5_decode_the_same() {
        let p2 = b"P2\n# comment\n3 2\n255\n255 0 255\n0 0 255\n";
        let mut p5 = b"P5\n3 2\n255\n".to_vec();
        p5.extend_from_slice(&[255, 0, 255, 0, 0, 255]);
        assert_eq!(decode_pgm(p2).expect("P2"), decode_pgm(&p5).expect("P5"));
    }

    #[test]
    fn rows_flip_and_thresholds_apply() {
        // top row: free, occupied ; bottom row: unknown (p = 0.5), free
        let vals = [255u8, 0, 128, 254];
        let obs = classify(2, 2, &vals, 0.65, 0.196, false);
        // row 0 is the bottom image row
        assert_eq!(obs, vec![true, false, false, true]);
    }

    #[test]
    fn bad_pgm_is_an_error() {
        assert_eq!(decode_pgm(b"P6\n1 1\n255\n\0"), Err(PgmError::BadMagic));
        assert_eq!(
            decode_pgm(b"P5\n2 2\n255\n\0"),
            Err(PgmError::Truncated {
                expected: 4,
                found: 1
            })
        );
        assert!(decode_pgm(b"P5\n").is_err());
        assert_eq!(decode_pgm(b"P2 1 1 300 5"), Err(PgmError::BadMaxval(300)));
    }
}

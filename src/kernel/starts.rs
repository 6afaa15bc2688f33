//! How X_init is taken apart for the class claims.

use crate::geometry::Shape;

/// The start regions the class analysis takes by slices (rect, polygon,
/// disc, annulus); the certificate checker asks the same.
pub fn is_sliced_region(s: &Shape) -> bool {
    matches!(
        s,
        Shape::Rect { .. } | Shape::Polygon(_) | Shape::Disc { .. } | Shape::Annulus { .. }
    )
}

//! The trusted kernel: everything `certificate::check` relies on besides the
//! spec and exact geometry. It never sees the grid, the topology or a
//! solver: the dynamics model ([`model`]), walls and sides ([`walls`]), the
//! outer LP as exact data ([`rows`]), the Farkas-ray verification in exact
//! rational arithmetic ([`exact`]), the connected-component labeling that
//! decides whether a union of rectangles has a hole ([`label`]), and
//! X_init taken apart into points, segments across the control axis,
//! slanted curves, regions and union members ([`starts::StartSet`], also
//! what the falsifier sweeps). The class analysis builds its programs from
//! the same functions, so producer and checker cannot disagree on the model.
//! [`policy`] bounds a trained policy in closed loop, for `prove` and the
//! policy certificates.

pub mod exact;
pub mod label;
pub mod model;
pub mod policy;
pub mod rows;
pub mod space3;
pub mod starts;
pub mod walls;

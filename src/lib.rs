//! topocert: decides, before training, whether a continuous policy can solve
//! a constrained control problem in the plane, and proves it when it cannot.
//!
//! Pipeline: [`spec`] → [`geometry`] → [`grid`] → [`topology`] →
//! [`analysis`] (verdicts) → [`certificate`] (claims and the independent
//! checker) → [`render`]. The library never prints and never exits.
#![deny(clippy::unwrap_used)]
#![cfg_attr(test, allow(clippy::unwrap_used))]

pub mod analysis;
pub mod certificate;
pub mod classes;
pub mod confirm;
pub mod falsify;
pub mod files;
pub mod fpu;
pub mod geometry;
pub mod grid;
pub mod kernel;
pub mod prove;
pub mod render;
pub mod rl;
pub mod sim;
pub mod spec;
pub mod topology;
pub mod verdict;

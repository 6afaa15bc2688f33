//! Learning: MUPO (the paper's Gaussian-mixture policy) and the continuous
//! baselines SAC and DSAC, on candle (CPU; nothing here assumes the device).
//!
//! Determinism: every random number (initialization, exploration noise,
//! replay sampling, start states) comes from one seeded ChaCha8 stream, so
//! the same spec, seed and thread count give the same run.

pub mod agent;
pub mod buffer;
pub mod config;
pub use crate::fpu;
pub mod nn;
pub mod run;
pub mod starts;
pub mod train;

pub use agent::Agent;
pub use config::{Algo, FwdKl, Hyper, Preset};
pub use train::{Rollout, Trainer, rollouts};

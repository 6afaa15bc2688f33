//! Stage one of the spec: serde types that mirror the TOML exactly.
//!
//! Every value is `Spanned` so that validation can point into the source.
//! Nothing here checks meaning; `validate` does that and is the only reader.

use serde::{Deserialize, Deserializer, de};
use toml::Spanned;

pub type P = Spanned<Arr<f64, 2>>;

/// A TOML array of exactly `N` elements: serde's `[T; N]` reads the first
/// `N` and ignores any more, so `at = [1, 1, "z"]` would pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arr<T, const N: usize>(pub [T; N]);

impl<'de, T: Deserialize<'de>, const N: usize> Deserialize<'de> for Arr<T, N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v: Vec<T> = Vec::deserialize(d)?;
        let n = v.len();
        v.try_into().map(Arr).map_err(|_| {
            de::Error::invalid_length(n, &format!("an array of exactly {N} elements").as_str())
        })
    }
}

impl<T, const N: usize> std::ops::Deref for Arr<T, N> {
    type Target = [T; N];
    fn deref(&self) -> &[T; N] {
        &self.0
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSpec {
    pub version: Spanned<i64>,
    pub name: Spanned<String>,
    #[serde(default)]
    pub description: Option<Spanned<String>>,
    pub space: Spanned<RawSpace>,
    #[serde(default)]
    pub footprint: Option<Spanned<RawFootprint>>,
    #[serde(default)]
    pub obstacles: Vec<Spanned<RawObstacle>>,
    #[serde(default)]
    pub map: Option<Spanned<RawMap>>,
    pub init: Spanned<RawShape>,
    pub goal: Spanned<RawShape>,
    #[serde(default)]
    pub dynamics: Option<Spanned<RawDynamics>>,
    #[serde(default)]
    /// `[train]`: `env` is binding, the other keys are the trainer's, so the
    /// table is kept as it is and read by `validate` (unknown keys warn).
    pub train: Option<Spanned<toml::Table>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSpace {
    pub axes: Spanned<Vec<Spanned<String>>>,
    /// Two entries in the plane, three with a third axis (`validate` checks
    /// that the count matches `axes`).
    pub bounds: Spanned<Vec<Arr<f64, 2>>>,
    pub cell: Spanned<RawCell>,
    /// Three-axis specs: which axis wraps around (at most one).
    #[serde(default)]
    pub periodic: Option<Spanned<Vec<bool>>>,
    /// Three-axis specs: the name of the axis that is time.
    #[serde(default)]
    pub time_axis: Option<Spanned<String>>,
}

/// `space.cell`: one edge for every axis, or one per axis.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum RawCell {
    One(f64),
    PerAxis(Vec<f64>),
}

/// `motion` of an obstacle on a time axis.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMotion {
    #[serde(default)]
    pub velocity: Option<P>,
    #[serde(default)]
    pub waypoints: Option<Spanned<Vec<Arr<f64, 3>>>>,
}

/// `heading` of X_init / X_goal on a heading axis: `"any"` or `[lo, hi]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum RawHeading {
    Word(String),
    Interval(Arr<f64, 2>),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFootprint {
    pub kind: Spanned<String>,
    #[serde(default)]
    pub radius: Option<Spanned<f64>>,
    /// `rect`: its size at heading 0, centred on the reference point.
    #[serde(default)]
    pub size: Option<P>,
    /// `polygon`: its vertices at heading 0 about the reference point.
    #[serde(default)]
    pub points: Option<Spanned<Vec<Arr<f64, 2>>>>,
}

/// An obstacle: an optional name plus the keys of a shape.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawObstacle {
    #[serde(default)]
    pub name: Option<Spanned<String>>,
    pub kind: Spanned<String>,
    #[serde(default)]
    pub at: Option<P>,
    #[serde(default)]
    pub from: Option<P>,
    #[serde(default)]
    pub to: Option<P>,
    #[serde(default)]
    pub points: Option<Spanned<Vec<Arr<f64, 2>>>>,
    #[serde(default)]
    pub center: Option<P>,
    #[serde(default)]
    pub size: Option<P>,
    #[serde(default)]
    pub angle: Option<Spanned<f64>>,
    #[serde(default)]
    pub radius: Option<Spanned<f64>>,
    #[serde(default)]
    pub holes: Option<Spanned<Vec<Vec<Arr<f64, 2>>>>>,
    #[serde(default)]
    pub inner: Option<Spanned<f64>>,
    #[serde(default)]
    pub outer: Option<Spanned<f64>>,
    #[serde(default)]
    pub parts: Option<Spanned<Vec<Spanned<RawShape>>>>,
    /// Time axis only: how the obstacle moves.
    #[serde(default)]
    pub motion: Option<Spanned<RawMotion>>,
    /// Time axis only: the closed interval of times the obstacle exists.
    #[serde(default)]
    pub exists: Option<Spanned<Arr<f64, 2>>>,
}

/// A shape: one struct with every shape key optional; validation checks
/// which keys the `kind` allows (serde's tagged enums lose spans).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawShape {
    pub kind: Spanned<String>,
    #[serde(default)]
    pub at: Option<P>,
    #[serde(default)]
    pub from: Option<P>,
    #[serde(default)]
    pub to: Option<P>,
    #[serde(default)]
    pub points: Option<Spanned<Vec<Arr<f64, 2>>>>,
    #[serde(default)]
    pub center: Option<P>,
    #[serde(default)]
    pub size: Option<P>,
    #[serde(default)]
    pub angle: Option<Spanned<f64>>,
    #[serde(default)]
    pub radius: Option<Spanned<f64>>,
    #[serde(default)]
    pub holes: Option<Spanned<Vec<Vec<Arr<f64, 2>>>>>,
    #[serde(default)]
    pub inner: Option<Spanned<f64>>,
    #[serde(default)]
    pub outer: Option<Spanned<f64>>,
    #[serde(default)]
    pub parts: Option<Spanned<Vec<Spanned<RawShape>>>>,
    /// `[init]` / `[goal]` on a time axis: the slice the set lies in.
    #[serde(default)]
    pub at_time: Option<Spanned<f64>>,
    /// `[init]` / `[goal]` on a heading axis: `"any"` or `[lo, hi]`.
    #[serde(default)]
    pub heading: Option<Spanned<RawHeading>>,
}

impl RawObstacle {
    /// The shape keys of an obstacle, without its name (and without its
    /// motion, which the three-axis validation takes first).
    pub fn into_shape(self) -> (Option<Spanned<String>>, RawShape) {
        (
            self.name,
            RawShape {
                kind: self.kind,
                at: self.at,
                from: self.from,
                to: self.to,
                points: self.points,
                center: self.center,
                size: self.size,
                angle: self.angle,
                radius: self.radius,
                holes: self.holes,
                inner: self.inner,
                outer: self.outer,
                parts: self.parts,
                at_time: None,
                heading: None,
            },
        )
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMap {
    pub image: Spanned<String>,
    pub resolution: Spanned<f64>,
    pub origin: P,
    #[serde(default)]
    pub occupied_thresh: Option<Spanned<f64>>,
    #[serde(default)]
    pub free_thresh: Option<Spanned<f64>>,
    #[serde(default)]
    pub negate: Option<Spanned<bool>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCost {
    #[serde(default)]
    pub track: Option<Spanned<f64>>,
    #[serde(default)]
    pub speed: Option<Spanned<f64>>,
    #[serde(default)]
    pub effort: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDynamics {
    pub model: Spanned<String>,
    pub progress_axis: Spanned<String>,
    pub progress_rate: Spanned<f64>,
    pub control_axis: Spanned<String>,
    #[serde(default)]
    pub initial_velocity: Option<Spanned<f64>>,
    #[serde(default)]
    pub velocity_bounds: Option<Spanned<Arr<f64, 2>>>,
    pub accel_bounds: Spanned<Arr<f64, 2>>,
    pub dt: Spanned<f64>,
    pub horizon: Spanned<f64>,
    #[serde(default)]
    pub reference: Option<Spanned<f64>>,
    #[serde(default)]
    pub speed_reference: Option<Spanned<f64>>,
    #[serde(default)]
    pub cost: Option<Spanned<RawCost>>,
}

//! The policy network as `prove` and `check` read it, without candle: the
//! tensors of a run's `policy.safetensors` (safetensors' own reader), the
//! architecture from its `run.json`, and a bound of the f32 network that
//! `act` runs on any set of inputs given as affine forms (THEOREMS.md §8).
//!
//! The bound speaks about the f32 arithmetic of `act` whatever the order of
//! its sums (gemm's kernels differ by CPU and batch size): every dot
//! product of n terms is within `gamma_{n+1} (sum |w||x| + |b|)` of the
//! exact one, plus `(2n + 2) 2^-126` for results flushed to zero and
//! `sum |w| 2^-126` for subnormal inputs read as zero. GELU is
//! `nn::gelu_scalar`'s (Abramowitz-Stegun erf), within [`GELU_F32_ERR`]
//! of the exact GELU; the action is libm's f64 tanh of the f32 mean.

use super::affine::{self, Af, U32, U64, gamma, up};

/// `|gelu_f32(x) - gelu(x)| <= GELU_F32_REL |x| + GELU_F32_ABS` for the f32
/// GELU that `act` runs (`rl::nn`): the erf approximation's 1.5e-7, its
/// exp's 2e-7 and the f32 roundings come to under 1e-6 |x|
/// (`gelu_f32_is_within_its_stated_bound` measures the worst ratio on 4
/// million points); the bound doubles that.
pub const GELU_F32_REL: f64 = 2e-6;
pub const GELU_F32_ABS: f64 = 1e-36;
/// The smallest normal f32: a result below it may be flushed to zero.
const MIN_NORMAL32: f64 = f32::MIN_POSITIVE as f64;
/// Relative error of libm's f64 tanh, erf and exp, stated with a margin
/// (they are within 1 to 2 ulp).
const LIBM_REL: f64 = 8.0 * U64;

/// One dense layer with its effective weights as centre and radius (a
/// spectrally normalized layer's f32 scale is known only to an interval).
#[derive(Debug, Clone)]
pub struct Layer {
    pub inp: usize,
    pub out: usize,
    /// `[out][inp]`, row-major.
    wc: Vec<f64>,
    wr: Vec<f64>,
    b: Vec<f64>,
}

#[derive(Debug, Clone)]
pub struct Mlp {
    pub layers: Vec<Layer>,
}

/// How the deterministic action picks its component (`act`'s rule).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Gate {
    /// One component: no gate.
    Single,
    /// The largest gate probability, the first on ties (`mode_blend: null`).
    Argmax,
    /// The argmax component blended with the runner-up near gate ties
    /// (`mode_blend: [lo, hi]`, the paper preset; two components):
    /// `rl::agent::mode_action`.
    Blend { lo: f64, hi: f64 },
}

impl Gate {
    /// The rule as certificates name it.
    pub fn rule(&self) -> String {
        match self {
            Gate::Single => "single".into(),
            Gate::Argmax => "argmax".into(),
            Gate::Blend { lo, hi } => format!("argmax-blend:{lo}:{hi}"),
        }
    }
}

/// A run's policy: sub-policy (per component the means, then the log
/// stds), the gate, and the factor on the means.
#[derive(Debug, Clone)]
pub struct PolicyNet {
    pub sub: Mlp,
    pub gate_net: Option<Mlp>,
    pub gate: Gate,
    pub k: usize,
    pub d: usize,
    pub obs_dim: usize,
    /// `Policy::mean_scale` as f32 (candle's affine casts it).
    mean_scale: f32,
}

/// What the architecture of a run file says, enough to read its tensors.
#[derive(Debug, Clone, serde::Deserialize)]
struct RunArch {
    config: ArchConfig,
}

#[derive(Debug, Clone, serde::Deserialize)]
struct ArchConfig {
    algo: String,
    obs_dim: usize,
    act_dim: usize,
    hyper: ArchHyper,
}

#[derive(Debug, Clone, serde::Deserialize)]
struct ArchHyper {
    hidden: usize,
    layers: usize,
    components: usize,
    mode_blend: Option<[f64; 2]>,
    lipschitz: f64,
    #[serde(default)]
    lipschitz_mean_only: bool,
    #[serde(default = "one")]
    dsac_mean_scale: f64,
}

fn one() -> f64 {
    1.0
}

/// Largest width or depth a policy may have here (the checker's loops are
/// sized by it).
const MAX_WIDTH: usize = 4096;
const MAX_LAYERS: usize = 16;

impl PolicyNet {
    /// Reads a run's policy from the bytes of its `run.json` and
    /// `policy.safetensors`. Refuses what the bound does not model: a
    /// blended gate (`mode_blend`), shapes that disagree, non-finite
    /// weights.
    pub fn from_run(run_json: &[u8], tensors: &[u8]) -> Result<PolicyNet, String> {
        let arch: RunArch =
            serde_json::from_slice(run_json).map_err(|e| format!("run.json: {e}"))?;
        let c = &arch.config;
        let h = &c.hyper;
        for (what, v, max) in [
            ("obs_dim", c.obs_dim, MAX_WIDTH),
            ("act_dim", c.act_dim, MAX_WIDTH),
            ("hidden", h.hidden, MAX_WIDTH),
            ("layers", h.layers, MAX_LAYERS),
            ("components", h.components, 64),
        ] {
            if v == 0 && what != "layers" || v > max {
                return Err(format!("run.json: {what} = {v} is outside 1..={max}"));
            }
        }
        let algo = c.algo.as_str();
        let k = if algo == "mupo" { h.components } else { 1 };
        // one component has nothing to blend with (mode_action returns it)
        let blend = match h.mode_blend {
            Some([lo, hi]) if k > 1 => {
                if k != 2 {
                    return Err(format!(
                        "the run blends {k} components near gate ties (mode_blend); prove bounds the blend of two"
                    ));
                }
                if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi) {
                    return Err(format!(
                        "run.json: mode_blend [{lo}, {hi}] is not 0 <= lo < hi"
                    ));
                }
                Some(Gate::Blend { lo, hi })
            }
            _ => None,
        };
        let st = safetensors::SafeTensors::deserialize(tensors)
            .map_err(|e| format!("policy.safetensors: {e}"))?;
        let get = |name: &str, shape: &[usize]| -> Result<Vec<f32>, String> {
            let t = st
                .tensor(name)
                .map_err(|_| format!("policy.safetensors lacks tensor {name}"))?;
            if t.dtype() != safetensors::Dtype::F32 || t.shape() != shape {
                return Err(format!(
                    "tensor {name} is {:?} {:?}, the run's architecture says F32 {shape:?}",
                    t.dtype(),
                    t.shape()
                ));
            }
            let v: Vec<f32> = t
                .data()
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect();
            if v.iter().any(|x| !x.is_finite()) {
                return Err(format!("tensor {name} holds a value that is not finite"));
            }
            Ok(v)
        };
        let sizes = |out: usize| {
            let mut s = vec![c.obs_dim];
            s.extend(std::iter::repeat_n(h.hidden, h.layers));
            s.push(out);
            s
        };
        let mlp = |prefix: &str, out: usize, sn: Option<f64>| -> Result<Mlp, String> {
            let s = sizes(out);
            let n = s.len() - 1;
            let per = sn.map(|b| b.powf(1.0 / n as f64));
            let mut layers = Vec::with_capacity(n);
            for i in 0..n {
                let (inp, out) = (s[i], s[i + 1]);
                let w = get(&format!("{prefix}.layers.{i}.weight"), &[out, inp])?;
                let b = get(&format!("{prefix}.layers.{i}.bias"), &[out])?;
                let scale = match per {
                    None => (1.0, 1.0),
                    Some(per) => {
                        let u = get(&format!("{prefix}.layers.{i}.u"), &[out, 1])?;
                        let v = get(&format!("{prefix}.layers.{i}.v"), &[inp, 1])?;
                        sn_scale(&w, &u, &v, out, inp, per as f32)
                            .map_err(|e| format!("{prefix}.layers.{i}: {e}"))?
                    }
                };
                layers.push(Layer::new(&w, &b, inp, out, scale));
            }
            Ok(Mlp { layers })
        };
        let sn = (algo == "mupo").then_some(if h.lipschitz_mean_only {
            1.0
        } else {
            h.lipschitz
        });
        let mean_scale = match algo {
            "mupo" if h.lipschitz_mean_only => h.lipschitz,
            "dsac" => h.dsac_mean_scale,
            "mupo" | "sac" => 1.0,
            other => return Err(format!("run.json: unknown algo {other:?}")),
        };
        let sub = mlp("policy.sub", k * 2 * c.act_dim, sn)?;
        let gate_net = if k > 1 {
            Some(mlp("policy.gate", k, None)?)
        } else {
            None
        };
        Ok(PolicyNet {
            sub,
            gate_net,
            gate: match blend {
                Some(b) => b,
                None if k > 1 => Gate::Argmax,
                None => Gate::Single,
            },
            k,
            d: c.act_dim,
            obs_dim: c.obs_dim,
            mean_scale: mean_scale as f32,
        })
    }

    /// The f32 means (pre-tanh) of every component's action, component
    /// major, for inputs that enclose the f32 observation.
    pub fn means<const N: usize>(&self, obs: &[Af<N>]) -> Vec<Af<N>> {
        let out = self.sub.eval(obs);
        let mut m = Vec::with_capacity(self.k * self.d);
        for j in 0..self.k {
            for i in 0..self.d {
                let x = out[j * 2 * self.d + i];
                m.push(if self.mean_scale == 1.0 {
                    x
                } else {
                    // fl32(x * s): one f32 rounding
                    let y = affine::lin(&[(self.mean_scale as f64, x)], 0.0);
                    y.widen(U32 * y.mag() + MIN_NORMAL32)
                });
            }
        }
        m
    }

    /// The gate's logits (f32), None without a gate.
    pub fn logits<const N: usize>(&self, obs: &[Af<N>]) -> Option<Vec<Af<N>>> {
        self.gate_net.as_ref().map(|g| g.eval(obs))
    }
}

/// The logit clamp of `Policy::gate_probs`.
const GATE_CLAMP: f64 = 10.0;
/// Logits this far apart (after the clamp) give f32 softmax probabilities
/// in the same order: exp's relative error is far below 1e-4.
const GATE_MARGIN: f64 = 1e-4;

/// The components the argmax gate may pick for logits in these forms:
/// `j` is ruled out when some other component's clamped logit certainly
/// exceeds `j`'s by the margin.
pub fn candidates<const N: usize>(logits: &[Af<N>]) -> Vec<usize> {
    let ranges: Vec<(f64, f64)> = logits
        .iter()
        .map(|l| {
            let (lo, hi) = l.range();
            (
                lo.clamp(-GATE_CLAMP, GATE_CLAMP),
                hi.clamp(-GATE_CLAMP, GATE_CLAMP),
            )
        })
        .collect();
    (0..logits.len())
        .filter(|&j| {
            !ranges
                .iter()
                .enumerate()
                .any(|(i, r)| i != j && r.0 - ranges[j].1 > GATE_MARGIN)
        })
        .collect()
}

/// The f32 scale `fl(fl(1 / sigma) * per)` of a spectrally normalized
/// layer, with `sigma = fl(fl(u^T W) v)` in any order of summation, as an
/// interval.
fn sn_scale(
    w: &[f32],
    u: &[f32],
    v: &[f32],
    out: usize,
    inp: usize,
    per: f32,
) -> Result<(f64, f64), String> {
    let mut sigma = 0.0f64;
    let mut mag = 0.0f64;
    let mut t_mag = 0.0f64;
    for j in 0..inp {
        let mut t = 0.0f64;
        let mut tm = 0.0f64;
        for i in 0..out {
            let p = u[i] as f64 * w[i * inp + j] as f64;
            t += p;
            tm += p.abs();
        }
        sigma += t * v[j] as f64;
        mag += tm * (v[j] as f64).abs();
        t_mag += up(tm * (1.0 + gamma(out, U32)) + out as f64 * MIN_NORMAL32) * (v[j] as f64).abs();
    }
    // the f64 sums of nonnegative terms above, made upper bounds
    let sum_up = 1.0 + gamma(2 * out * inp + 2, U64);
    let (mag, t_mag) = (mag * sum_up, t_mag * sum_up);
    // f32: u^T W per column (out terms), then the product with v (inp terms)
    let err32 = gamma(out, U32) * mag
        + gamma(inp, U32) * t_mag
        + (2 * (out + inp) + 2) as f64 * MIN_NORMAL32;
    let err64 = gamma(2 * out * inp + 2, U64) * mag;
    let e = up(err32 + err64);
    let (slo, shi) = (sigma - e, sigma + e);
    if slo.is_nan() || slo <= 0.0 || !shi.is_finite() {
        return Err(format!(
            "the spectral norm estimate u^T W v = {sigma:e} is not certainly positive"
        ));
    }
    let per = per as f64;
    // 1/sigma and the product with per: two f32 roundings, outward
    let r = 1.0 + 2.0 * U32 + 4.0 * U64;
    Ok((per / shi / r, per / slo * r))
}

impl Layer {
    /// Effective weights `fl(w * s)` for the f32 scale `s` in `scale`.
    pub(super) fn new(w: &[f32], b: &[f32], inp: usize, out: usize, scale: (f64, f64)) -> Layer {
        let (slo, shi) = scale;
        let sc = 0.5 * slo + 0.5 * shi;
        let srad = up(shi - sc).max(up(sc - slo));
        let mut wc = Vec::with_capacity(w.len());
        let mut wr = Vec::with_capacity(w.len());
        for &x in w {
            let x = x as f64;
            // a subnormal weight reads as 0 under denormals-are-zero
            let daz = if x != 0.0 && x.abs() < MIN_NORMAL32 {
                up(x.abs() * shi.max(1.0) * (1.0 + 4.0 * U64))
            } else {
                0.0
            };
            if slo == 1.0 && shi == 1.0 {
                wc.push(x);
                wr.push(daz);
            } else {
                let c = x * sc;
                wc.push(c);
                // the scale's radius, the f32 product's rounding (or its
                // flush to zero), and this product's own rounding
                wr.push(up(x.abs() * srad
                    + (c.abs() + x.abs() * srad) * (U32 + 2.0 * U64)
                    + MIN_NORMAL32
                    + daz));
            }
        }
        Layer {
            inp,
            out,
            wc,
            wr,
            b: b.iter().map(|&x| x as f64).collect(),
        }
    }

    /// The f32 outputs `fl(W x + b)` for f32 inputs enclosed by `x`.
    pub(super) fn dense<const N: usize>(&self, x: &[Af<N>]) -> Vec<Af<N>> {
        let n = self.inp;
        let mags: Vec<f64> = x.iter().map(Af::mag).collect();
        let g32 = gamma(n + 1, U32);
        let g64 = gamma(2 * n + 1, U64);
        let flush = (2 * n + 2) as f64 * MIN_NORMAL32;
        (0..self.out)
            .map(|i| {
                let row = &self.wc[i * n..(i + 1) * n];
                let rrow = &self.wr[i * n..(i + 1) * n];
                let b = self.b[i];
                let (mut c, mut g, mut r) = (b, [0.0; N], 0.0);
                let (mut m64, mut m32, mut mr) = (b.abs(), b.abs(), 0.0);
                // sum |w|: a subnormal input reads as 0 under
                // denormals-are-zero, which moves its term by |w| 2^-126
                let mut wsum = 0.0;
                for j in 0..n {
                    let w = row[j];
                    wsum += w.abs() + rrow[j];
                    let a = &x[j];
                    c += w * a.c;
                    for (gk, ak) in g.iter_mut().zip(&a.g) {
                        *gk += w * ak;
                    }
                    r += w.abs() * a.r;
                    m64 += w.abs() * (a.c.abs() + a.g.iter().map(|x| x.abs()).sum::<f64>());
                    m32 += w.abs() * mags[j];
                    mr += rrow[j] * mags[j];
                }
                // the sums above are f64 sums of n nonnegative terms: each
                // is within gamma_n of its exact value, so scaling by
                // (1 + g64) makes them upper bounds
                let sum_up = 1.0 + g64;
                let (r, mr, m32, m64) = (r * sum_up, mr * sum_up, m32 * sum_up, m64 * sum_up);
                let daz = wsum * sum_up * MIN_NORMAL32;
                let err = g64 * m64 + g32 * up(m32 + mr) + flush + daz;
                Af {
                    c,
                    g,
                    r: up(up(r) + up(mr) + err),
                }
            })
            .collect()
    }
}

impl Mlp {
    /// The f32 forward pass (GELU between layers, linear output) on inputs
    /// that enclose the f32 values fed.
    pub fn eval<const N: usize>(&self, x: &[Af<N>]) -> Vec<Af<N>> {
        let mut h = x.to_vec();
        let n = self.layers.len();
        for (i, l) in self.layers.iter().enumerate() {
            h = l.dense(&h);
            if i + 1 < n {
                h = h.iter().map(gelu_f32).collect();
            }
        }
        h
    }
}

/// Exact GELU in f64 (libm's erf).
pub fn gelu64(x: f64) -> f64 {
    0.5 * x * (1.0 + libm::erf(x * std::f64::consts::FRAC_1_SQRT_2))
}

/// d/dx GELU = Phi(x) + x phi(x).
fn gelu_d64(x: f64) -> f64 {
    let cdf = 0.5 * (1.0 + libm::erf(x * std::f64::consts::FRAC_1_SQRT_2));
    let pdf = (-0.5 * x * x).exp() * 0.398_942_280_401_432_7;
    cdf + x * pdf
}

/// `|GELU''(x)| = phi(x) |2 - x^2|`.
fn gelu_d2_abs(x: f64) -> f64 {
    (-0.5 * x * x).exp() * 0.398_942_280_401_432_7 * (2.0 - x * x).abs()
}

/// The largest `|GELU''|` on `[lo, hi]`: at an end, or at a critical point
/// of `phi(x) (2 - x^2)` inside (0 and +-2, where its derivative `x phi(x)
/// (x^2 - 4)` vanishes), with a margin for libm's exp.
fn gelu_d2_max(lo: f64, hi: f64) -> f64 {
    let mut m = gelu_d2_abs(lo).max(gelu_d2_abs(hi));
    for c in [-2.0, 0.0, 2.0] {
        if lo <= c && c <= hi {
            m = m.max(gelu_d2_abs(c));
        }
    }
    m * (1.0 + 1e-9) + 1e-300
}
/// Grid intervals of the linear relaxation of GELU ([`gelu_f32`]).
const GELU_GRID: usize = 4;

/// The f32 GELU of `act` on values enclosed by `a`: the exact GELU by its
/// best linear fit on the form's range (below), then `act`'s f32 GELU
/// within [`GELU_F32_REL`] of it.
///
/// On `[lo, hi]`, with `lambda` the secant's slope (any slope is sound),
/// `g(x) = gelu(x) - lambda x` lies between its least and largest values on
/// a grid of spacing `h`, widened by `M h^2 / 8` (linear interpolation of a
/// function with `|g''| <= M` errs by at most that; `g'' = gelu''`, and `M`
/// is its largest magnitude on the range, [`gelu_d2_max`]), so
/// `gelu(x) = lambda x + (gmax + gmin) / 2` within `(gmax - gmin) / 2`: a
/// quarter of the mean value theorem's remainder where GELU curves. Where
/// the range is a point or very wide, the mean value form is used.
pub fn gelu_f32<const N: usize>(a: &Af<N>) -> Af<N> {
    let (lo, hi) = a.range();
    // (keeping whichever of the two has the smaller remainder proved less
    // on the paper Bypass SAC: the secant's slope serves the next layer)
    let exact = if hi > lo && hi - lo < 16.0 && lo.is_finite() && hi.is_finite() {
        gelu_linear(a, lo, hi)
    } else {
        gelu_mean_value(a, lo, hi)
    };
    let m = a.mag();
    exact.widen(GELU_F32_REL * m + GELU_F32_ABS)
}

/// The exact GELU on `[lo, hi]` by the secant slope and a grid (see
/// [`gelu_f32`]).
fn gelu_linear<const N: usize>(a: &Af<N>, lo: f64, hi: f64) -> Af<N> {
    let h = (hi - lo) / GELU_GRID as f64;
    // the grid's ends are lo and hi themselves: the secant reuses them
    let xs: [f64; GELU_GRID + 1] = std::array::from_fn(|i| {
        if i == GELU_GRID {
            hi
        } else {
            lo + i as f64 * h
        }
    });
    let fs = xs.map(gelu64);
    let lambda = (fs[GELU_GRID] - fs[0]) / (hi - lo);
    let (mut gmin, mut gmax) = (f64::INFINITY, f64::NEG_INFINITY);
    for (&x, &f) in xs.iter().zip(&fs) {
        let lx = lambda * x;
        let g = f - lx;
        // libm's erf, GELU's own roundings and those of lambda x and g
        let e = LIBM_REL * 4.0 * x.abs() + 4.0 * U64 * (f.abs() + lx.abs()) + 1e-300;
        gmin = gmin.min(g - e);
        gmax = gmax.max(g + e);
    }
    // the grid's points cover [lo, hi] with gaps of at most h (plus the
    // rounding of lo + i h, far below the slack)
    let gap = up(gelu_d2_max(lo, hi) * h * h / 8.0 * (1.0 + 1e-6) + 1e-300);
    let (gmin, gmax) = (gmin - gap, gmax + gap);
    let mid = 0.5 * gmin + 0.5 * gmax;
    let half = up(up(gmax - mid).max(up(mid - gmin)));
    affine::lin(&[(lambda, *a)], mid).widen(half)
}

/// The exact GELU by the mean value theorem: GELU' increases on [-sqrt 2,
/// sqrt 2] and decreases outside it, so its range on an interval is at
/// the ends and at those two points.
fn gelu_mean_value<const N: usize>(a: &Af<N>, lo: f64, hi: f64) -> Af<N> {
    let s2 = std::f64::consts::SQRT_2;
    let slack = 1e-13;
    let (dl, dh) = (gelu_d64(lo), gelu_d64(hi));
    let mut dmin = dl.min(dh);
    let mut dmax = dl.max(dh);
    if lo <= -s2 && -s2 <= hi {
        dmin = dmin.min(gelu_d64(-s2));
    }
    if lo <= s2 && s2 <= hi {
        dmax = dmax.max(gelu_d64(s2));
    }
    let fc = gelu64(a.c);
    let fe = LIBM_REL * 4.0 * a.c.abs() + 1e-300;
    affine::mean_value(a, (fc - fe, fc + fe), (dmin - slack, dmax + slack))
}

/// libm's f64 tanh of the f32 values enclosed by `a`: tanh' = 1 - tanh^2
/// is largest at 0 and smallest at the end farthest from it.
pub fn tanh64<const N: usize>(a: &Af<N>) -> Af<N> {
    let (lo, hi) = a.range();
    let (tl, th) = (lo.tanh(), hi.tanh());
    let dmin = 1.0 - tl.abs().max(th.abs()).powi(2);
    let dmax = if lo <= 0.0 && 0.0 <= hi {
        1.0
    } else {
        1.0 - tl.abs().min(th.abs()).powi(2)
    };
    let slack = 1e-14;
    let t = a.c.tanh();
    let te = LIBM_REL * t.abs() + 1e-300;
    let out = affine::mean_value(a, (t - te, t + te), (dmin - slack, dmax + slack));
    // the value itself: libm's rounding of tanh at the point act evaluates
    out.widen(LIBM_REL * out.mag())
}

/// The f32 gate probability of component `c1` of two, for logits in these
/// forms, when `c1` is the argmax (so at least one half, within the f32
/// softmax's error): `1 / (1 + exp(l_2 - l_1))` on the clamped logits'
/// ranges, widened by 1e-5 relative for candle's f32 softmax (its exp,
/// sum and division err by a few f32 ulp).
pub fn argmax_probability<const N: usize>(logits: &[Af<N>], c1: usize) -> (f64, f64) {
    let r = |l: &Af<N>| {
        let (lo, hi) = l.range();
        (
            lo.clamp(-GATE_CLAMP, GATE_CLAMP),
            hi.clamp(-GATE_CLAMP, GATE_CLAMP),
        )
    };
    let (a, b) = (r(&logits[c1]), r(&logits[1 - c1]));
    let p = |d: f64| 1.0 / (1.0 + d.exp());
    let (plo, phi) = (p(b.1 - a.0), p(b.0 - a.1));
    (
        (plo * (1.0 - 1e-5) - 1e-30).max(0.5 - 1e-5),
        (phi * (1.0 + 1e-5) + 1e-30).min(1.0),
    )
}

/// `rl::agent::mode_action`'s blend for two components, in the vehicle's
/// two actions: `a1`, `a2` the squashed means of the argmax component and
/// the other, `p1` an interval of the argmax's gate probability (at least
/// one half). Where the actions' distance certainly reaches `hi`, `gamma`
/// is 1, `w = p1 + (1 - p1)` is exactly 1 in f64 (`1 - p1` is exact for
/// an f32 `p1` in [1/4, 1]) and the action is `a1` itself; else `w` is an
/// interval and the blend `w x + (1 - w) y` runs in the forms' arithmetic.
pub fn blend<const N: usize>(
    a1: [Af<N>; 2],
    a2: [Af<N>; 2],
    p1: (f64, f64),
    lo: f64,
    hi: f64,
) -> [Af<N>; 2] {
    use super::real::Real;
    let half = |j: usize| (a1[j] - a2[j]) / Af::c(2.0);
    let (h0, h1) = (half(0), half(1));
    let d2 = h0 * h0 + h1 * h1;
    let (d2lo, d2hi) = d2.range();
    if d2lo.max(0.0).sqrt() * (1.0 - 1e-12) >= hi {
        return a1;
    }
    let dlo = d2lo.max(0.0).sqrt() * (1.0 - 1e-12);
    let dhi = d2hi.max(0.0).sqrt() * (1.0 + 1e-12) + 1e-300;
    let span = hi - lo;
    let g = |d: f64| (d - lo) / span;
    let (glo, ghi) = (
        (g(dlo) - 1e-12).clamp(0.0, 1.0),
        (g(dhi) + 1e-12).clamp(0.0, 1.0),
    );
    // w = p1 + (1 - p1) gamma grows with both
    let wlo = (p1.0 + (1.0 - p1.0) * glo) * (1.0 - 1e-12);
    let whi = ((p1.1 + (1.0 - p1.1) * ghi) * (1.0 + 1e-12)).min(1.0 + 1e-12);
    if !(p1.0 >= 0.25 && p1.1 <= 1.0 && wlo <= whi) {
        let any = Af::interval(-1.0, 1.0);
        return [any, any];
    }
    let w = Af::interval(wlo, whi);
    let one = Af::c(1.0);
    [w * a1[0] + (one - w) * a2[0], w * a1[1] + (one - w) * a2[1]]
}

#[cfg(test)]
mod tests {
    use super::*;
    type Af = super::Af<{ super::affine::NS_POINT }>;

    /// Every point's exact GELU lies within the bound's remainder less the
    /// f32 allowance (the f32 function itself: tests/prove.rs).
    #[test]
    fn gelu_bound_contains_the_gelu_of_every_point() {
        for (c, g, r) in [
            (0.3, 0.2, 0.01),
            (-1.4, 0.5, 0.0),
            (4.0, 1.0, 0.1),
            (-6.0, 0.01, 0.0),
        ] {
            let a = Af::on_start(c, g, r);
            let out = gelu_f32(&a);
            for i in 0..=100 {
                let e = -1.0 + i as f64 / 50.0;
                for d in [-r, 0.0, r] {
                    // a value the form holds (act's f32 pre-activations
                    // are among them: the dense bound holds their rounding)
                    let x = c + g * e + d;
                    let y = gelu64(x);
                    let slack = GELU_F32_REL * a.mag();
                    assert!(
                        (y - out.at(e)).abs() <= out.r - 0.9 * slack,
                        "c {c} e {e}: {y} vs {out:?}"
                    );
                }
            }
        }
    }

    /// The secant-and-grid relaxation leaves about a quarter of the mean
    /// value theorem's remainder where GELU curves most.
    #[test]
    fn the_linear_gelu_relaxation_is_tighter_than_the_mean_value_form() {
        for (c, g) in [(0.0, 0.5), (0.3, 0.1), (-1.0, 0.05)] {
            let a = Af::on_start(c, g, 0.0);
            let (lo, hi) = a.range();
            let lin = gelu_linear(&a, lo, hi);
            let mv = gelu_mean_value(&a, lo, hi);
            assert!(lin.r < 0.4 * mv.r, "c {c} g {g}: {} vs {}", lin.r, mv.r);
            for i in 0..=1000 {
                let e = -1.0 + i as f64 / 500.0;
                let y = gelu64(c + g * e);
                assert!((y - lin.at(e)).abs() <= lin.r, "c {c} e {e}");
            }
        }
    }

    #[test]
    fn candidates_follow_the_clamped_logits() {
        let l = |c: f64, r: f64| Af::on_start(c, 0.0, r);
        assert_eq!(candidates(&[l(1.0, 0.1), l(0.0, 0.1)]), vec![0]);
        assert_eq!(candidates(&[l(0.0, 0.1), l(1.0, 0.1)]), vec![1]);
        assert_eq!(candidates(&[l(0.0, 0.6), l(1.0, 0.6)]), vec![0, 1]);
        // both clamped at 10: a tie, either may be reported as possible
        assert_eq!(candidates(&[l(20.0, 1.0), l(30.0, 1.0)]), vec![0, 1]);
    }
}

//! `prove`: that a given policy is safe and reaches the goal from every
//! start of X_init, piece by piece, with a certificate `check` re-verifies.
//!
//! X_init (a segment) is cut into dyadic pieces: piece `(depth, index)` is
//! the starts `a + s (b - a)` with `s` in `[index / 2^depth, (index + 1) /
//! 2^depth]`. Each piece is bounded in closed loop ([`bound::Loop`]); one
//! that is not proven is split, down to `max_depth`. What is left is
//! *fails* where `act`'s own code fails from a start in it, else
//! *undecided at this depth*. The partition depends only on the depths;
//! threads and time change neither it nor any piece's outcome (a time limit
//! only stops the splitting early, and says so).
//!
//! Trusted: `kernel::policy` (the bound and the simulator parameters it
//! reads); the search here is not: `check` re-runs the bound on every
//! piece the certificate lists.

use crate::certificate::PolicyVerdict;
use crate::certificate::policy::{self, PolicyCertificate, PolicyClaim};
use crate::geometry::Pt;
use crate::spec::Problem;
use rayon::prelude::*;
use serde::Serialize;

pub use crate::kernel::policy::{Gap, Gate, Init, Loop, MAX_DEPTH, Policy, PolicyNet, Proven};

/// How far to split.
#[derive(Debug, Clone)]
pub struct Options {
    /// Pieces are first `2^start_depth` equal parts.
    pub start_depth: u32,
    /// A piece is not split below this depth.
    pub max_depth: u32,
    /// Stop splitting after this many seconds (the rest is undecided).
    pub time_limit: Option<f64>,
    /// Only part `k` of `2^m` equal dyadic parts of X_init, `(m, k)`
    /// (`--pieces K/N` with N = 2^m): the parts' pieces meet exactly.
    pub part: Option<(u32, u64)>,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            start_depth: 4,
            max_depth: 18,
            time_limit: None,
            part: None,
        }
    }
}

/// What a piece of X_init is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    Proven,
    /// `act` fails from a start in it.
    Fails,
    /// Neither proven at this depth nor shown to fail.
    Undecided,
}

/// One piece of the partition.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Piece {
    pub depth: u32,
    pub index: u64,
    /// Its parameter interval `[s0, s1]` along X_init (a rectangle's x).
    pub s: [f64; 2],
    /// A rectangle X_init's y parameter interval.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t: Option<[f64; 2]>,
    pub status: Status,
    /// A proven piece's box of last positions.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal_box: Option<[f64; 4]>,
    /// Why a piece is not proven (the bound's first gap at its depth).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub why: Option<String>,
    /// A failing piece's start from which `act` fails.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start: Option<Pt>,
}

impl Piece {
    pub fn params(depth: u32, index: u64) -> [f64; 2] {
        crate::kernel::policy::params(depth, index)
    }
}

/// The result of [`prove`].
#[derive(Debug, Clone, Serialize)]
pub struct Proof {
    /// Every piece, in order along X_init.
    pub pieces: Vec<Piece>,
    /// Length of X_init proven, and all of it (areas for a rectangle, as
    /// `measure` says).
    pub proven_length: f64,
    pub length: f64,
    /// `length` or `area`.
    pub measure: &'static str,
    /// `proven_length / length`.
    pub fraction: f64,
    /// The time limit stopped the splitting.
    pub stopped_early: bool,
    /// Pieces bounded in all.
    pub bounded: usize,
}

impl Proof {
    pub fn count(&self, s: Status) -> usize {
        self.pieces.iter().filter(|p| p.status == s).count()
    }

    /// Length (or area) of X_init in pieces of this status: a piece of
    /// depth `d` is `2^-d` of it.
    pub fn length_of(&self, s: Status) -> f64 {
        self.pieces
            .iter()
            .filter(|p| p.status == s)
            .map(|p| 0.5f64.powi(p.depth as i32) * self.length)
            .sum::<f64>()
            + 0.0
    }
}

/// `K/N` (`--pieces`): part K of N, N a power of two up to 2^20 and
/// K < N, as `(m, K)` with N = 2^m ([`Options::part`]).
pub fn parse_part(s: &str) -> Result<(u32, u64), String> {
    let bad = || format!("expected K/N with N a power of two up to 2^20 and 0 <= K < N, got {s:?}");
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let k: u64 = k.trim().parse().map_err(|_| bad())?;
    let n: u64 = n.trim().parse().map_err(|_| bad())?;
    if !n.is_power_of_two() || n > 1 << 20 || k >= n {
        return Err(bad());
    }
    Ok((n.trailing_zeros(), k))
}

/// A piece's `s` interval: its share of X_init's parameter (a segment's,
/// a polyline's arc length), or a rectangle's x.
fn piece_s(init: &Init, depth: u32, index: u64) -> [f64; 2] {
    match init.starts(depth, index) {
        crate::kernel::policy::Starts::Box { s, .. } if matches!(init, Init::Rect(..)) => s,
        _ => crate::kernel::policy::params(depth, index),
    }
}

/// A rectangle's piece's `t` interval (its y).
fn piece_t(init: &Init, depth: u32, index: u64) -> Option<[f64; 2]> {
    match init.starts(depth, index) {
        crate::kernel::policy::Starts::Box { t, .. } if matches!(init, Init::Rect(..)) => Some(t),
        _ => None,
    }
}

/// Pieces bounded between two looks at the clock.
const CHUNK: usize = 256;

/// The outcome of one piece's bound, with its parameters.
type Bounded = (u32, u64, Result<Proven, Gap>);

/// A goal box with some room (1e-9 of the box's scale on every side) when
/// the wider box still lies in X_goal, so that a checker whose rounding
/// margins grow a little still finds the last positions inside it.
fn padded(p: &Problem, b: [f64; 4]) -> [f64; 4] {
    let pad = 1e-9 * (1.0 + b.iter().map(|x| x.abs()).fold(0.0, f64::max));
    let w = [b[0] - pad, b[1] - pad, b[2] + pad, b[3] + pad];
    if p.goal
        .contains_box(&crate::certificate::arr_rect(&w), 0.0, p.tolerance())
    {
        w
    } else {
        b
    }
}

/// `act`'s own rollouts: which of these starts fail.
pub type Falsifier<'a> = dyn Fn(&[Pt]) -> Result<Vec<bool>, String> + Sync + 'a;

/// Proves `net` on `p` piece by piece. `fails(starts)` runs `act`'s own
/// rollouts and says which starts fail; `progress(done, depth)` is told
/// each level's count.
pub fn prove(
    p: &Problem,
    net: &Policy,
    opts: &Options,
    fails: &Falsifier,
    progress: &(dyn Fn(usize, u32) + Sync),
) -> Result<Proof, String> {
    let init = Init::of(p)?;
    if opts.start_depth > opts.max_depth || opts.max_depth > MAX_DEPTH {
        return Err(format!(
            "--max-depth must be at least the start depth {} and at most {MAX_DEPTH}",
            opts.start_depth
        ));
    }
    let lp = Loop::new(p, net)?;
    let t0 = std::time::Instant::now();
    // the first level: all of X_init, or the pieces of one part
    let (m, k) = opts.part.unwrap_or((0, 0));
    if m > opts.max_depth || k >= 1u64 << m {
        return Err(format!(
            "part {k} of 2^{m}: the part must be below 2^{m}, and 2^{m} parts need --max-depth {m} or more"
        ));
    }
    let d0 = opts.start_depth.max(m);
    let per = 1u64 << (d0 - m);
    let mut level: Vec<(u32, u64)> = (k * per..(k + 1) * per).map(|i| (d0, i)).collect();
    let mut done: Vec<(u32, u64, Proven)> = Vec::new();
    // unproven at the deepest level (None: not bounded, the time ran out)
    let mut left: Vec<(u32, u64, Option<Gap>)> = Vec::new();
    let mut stopped_early = false;
    let mut bounded = 0;
    let over = || {
        opts.time_limit
            .is_some_and(|t| t0.elapsed().as_secs_f64() > t)
    };
    'levels: while !level.is_empty() {
        let depth = level[0].0;
        let mut next = Vec::new();
        // in chunks, so that a time limit stops within a deep level too
        let mut rest = level.as_slice();
        while !rest.is_empty() {
            if over() {
                stopped_early = true;
                left.extend(rest.iter().chain(&next).map(|&(d, i)| (d, i, None)));
                break 'levels;
            }
            let (chunk, tail) = rest.split_at(rest.len().min(CHUNK));
            rest = tail;
            let out: Vec<Bounded> = chunk
                .par_iter()
                .map(|&(d, i)| (d, i, lp.bound_starts(&init.starts(d, i))))
                .collect();
            bounded += out.len();
            progress(bounded, depth);
            for (d, i, r) in out {
                match r {
                    Ok(pr) => done.push((d, i, pr)),
                    Err(_) if d < opts.max_depth => {
                        next.push((d + 1, 2 * i));
                        next.push((d + 1, 2 * i + 1));
                    }
                    Err(g) => left.push((d, i, Some(g))),
                }
            }
        }
        level = next;
    }
    // what is left: fails where act fails from the piece's midpoint
    let mids: Vec<Pt> = left
        .iter()
        .map(|&(d, i, _)| init.starts(d, i).middle())
        .collect();
    let failed = if mids.is_empty() {
        vec![]
    } else {
        fails(&mids)?
    };
    let mut pieces: Vec<Piece> = done
        .into_iter()
        .map(|(depth, index, pr)| Piece {
            depth,
            index,
            s: piece_s(&init, depth, index),
            t: piece_t(&init, depth, index),
            status: Status::Proven,
            goal_box: Some(crate::certificate::rect_arr(&pr.goal_box)),
            why: None,
            start: None,
        })
        .collect();
    for (((depth, index, r), mid), f) in left.into_iter().zip(mids).zip(failed) {
        let why = match r {
            None => "not bounded: the time limit stopped the splitting".to_string(),
            Some(g) => g.words(),
        };
        pieces.push(Piece {
            depth,
            index,
            s: piece_s(&init, depth, index),
            t: piece_t(&init, depth, index),
            status: if f { Status::Fails } else { Status::Undecided },
            goal_box: None,
            why: Some(why),
            start: f.then_some(mid),
        });
    }
    pieces.sort_by(|x, y| {
        x.s[0].total_cmp(&y.s[0]).then(
            x.t.map(|t| t[0])
                .unwrap_or(0.0)
                .total_cmp(&y.t.map(|t| t[0]).unwrap_or(0.0)),
        )
    });
    let length = init.measure();
    let proven: f64 = pieces
        .iter()
        .filter(|x| x.status == Status::Proven)
        .map(|x| 0.5f64.powi(x.depth as i32))
        .sum::<f64>()
        + 0.0;
    Ok(Proof {
        pieces,
        proven_length: proven * length,
        length,
        measure: init.measure_kind(),
        fraction: proven,
        stopped_early,
        bounded,
    })
}

/// The certificate of a proof: its proven pieces, with the spec and the
/// policy named as `policy` says (paths relative to the certificate).
pub fn certificate(
    p: &Problem,
    proof: &Proof,
    steps: u32,
    policy: crate::certificate::PolicyRef,
    spec_path: String,
) -> PolicyCertificate {
    let proven: Vec<&Piece> = proof
        .pieces
        .iter()
        .filter(|x| x.status == Status::Proven)
        .collect();
    let pieces: Vec<[u64; 2]> = proven.iter().map(|x| [x.depth as u64, x.index]).collect();
    let fraction = policy::cover(&pieces).map_or(0.0, |c| c as f64 / (1u64 << MAX_DEPTH) as f64);
    let verdict = if fraction == 1.0 {
        PolicyVerdict::Proved
    } else {
        PolicyVerdict::Partial
    };
    PolicyCertificate {
        schema: crate::certificate::SCHEMA.into(),
        schema_version: crate::certificate::SCHEMA_VERSION,
        tool_version: env!("CARGO_PKG_VERSION").into(),
        axes: None,
        spec: crate::certificate::SpecRef {
            path: spec_path,
            sha256: p.source.sha256.clone(),
            map_sha256: p.source.map_sha256.clone(),
        },
        policy: Some(policy),
        verdict: verdict.as_str().into(),
        reason: None,
        required_modes: None,
        tolerance: p.tolerance(),
        claims: vec![PolicyClaim::PiecesProven {
            id: "pieces-proven".into(),
            steps,
            goal_boxes: proven
                .iter()
                .map(|x| padded(p, x.goal_box.unwrap_or([0.0; 4])))
                .collect(),
            pieces,
            fraction,
        }],
    }
}

/// Where a policy `prove` reads comes from: a run's checkpoint folder
/// (the bytes of its run file and tensors) or an ONNX file (its bytes).
/// The certificate names these bytes by sha256.
pub enum Source {
    Run {
        checkpoint: std::path::PathBuf,
        run: Vec<u8>,
        tensors: Vec<u8>,
    },
    Onnx {
        path: std::path::PathBuf,
        bytes: Vec<u8>,
    },
}

/// A policy as `prove` reads it: its files and the network the bound
/// evaluates.
pub struct RunPolicy {
    pub source: Source,
    pub net: Policy,
}

/// Whether a policy path names an ONNX file (by its extension).
pub fn is_onnx(path: &std::path::Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("onnx"))
}

impl RunPolicy {
    /// Reads a run directory (or its checkpoint/ folder) of `train`, or an
    /// ONNX file (`*.onnx`).
    pub fn read(dir: &std::path::Path) -> Result<RunPolicy, String> {
        if is_onnx(dir) {
            let bytes = crate::files::read_bounded(dir, crate::kernel::policy::onnx::MAX_BYTES)
                .map_err(|e| format!("{}: {e}", dir.display()))?;
            let net = crate::kernel::policy::OnnxNet::from_bytes(&bytes)
                .map_err(|e| format!("{}: {e}", dir.display()))?;
            return Ok(RunPolicy {
                source: Source::Onnx {
                    path: dir.to_path_buf(),
                    bytes,
                },
                net: Policy::Onnx(net),
            });
        }
        let ck = crate::rl::train::checkpoint_dir(dir).map_err(|e| e.to_string())?;
        let read = |name: &str, cap: u64| {
            let p = ck.join(name);
            crate::files::read_bounded(&p, cap).map_err(|e| format!("{}: {e}", p.display()))
        };
        let run = read("run.json", crate::files::MAX_RUN_BYTES)?;
        let tensors = read("policy.safetensors", crate::files::MAX_CERT_BYTES)?;
        let net =
            PolicyNet::from_run(&run, &tensors).map_err(|e| format!("{}: {e}", ck.display()))?;
        Ok(RunPolicy {
            source: Source::Run {
                checkpoint: ck,
                run,
                tensors,
            },
            net: Policy::Run(net),
        })
    }

    /// How a certificate written to `cert` names this policy.
    pub fn reference(&self, cert: &std::path::Path) -> crate::certificate::PolicyRef {
        let dir = cert
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(std::path::Path::new("."));
        let file = |path: &std::path::Path, bytes: &[u8]| crate::certificate::FileRef {
            path: crate::certificate::relative_path(path, dir),
            sha256: crate::spec::sha256_hex(bytes),
        };
        let gate = self.net.rule();
        match &self.source {
            Source::Run {
                checkpoint,
                run,
                tensors,
            } => crate::certificate::PolicyRef {
                tensors: Some(file(&checkpoint.join("policy.safetensors"), tensors)),
                run: Some(file(&checkpoint.join("run.json"), run)),
                model: None,
                gate,
            },
            Source::Onnx { path, bytes } => crate::certificate::PolicyRef {
                tensors: None,
                run: None,
                model: Some(file(path, bytes)),
                gate,
            },
        }
    }
}

/// [`prove`] for a run of `train` on `p` (the spec it was trained on) or
/// an ONNX policy: the pieces left over are judged by `act`'s own rollouts
/// (candle for a run, tract for an ONNX file; a build without the "onnx"
/// feature leaves an ONNX policy's pieces undecided).
pub fn prove_run(
    p: &Problem,
    pol: &RunPolicy,
    opts: &Options,
    progress: &(dyn Fn(usize, u32) + Sync),
) -> Result<Proof, String> {
    match &pol.source {
        Source::Run { checkpoint, .. } => {
            let loaded = crate::rl::train::load_policy_on(checkpoint, p, false)
                .map_err(|e| e.to_string())?;
            let fails = |starts: &[Pt]| -> Result<Vec<bool>, String> {
                let r = crate::rl::rollouts(&loaded.sim, &loaded.agent, starts, false)
                    .map_err(|e| e.to_string())?;
                Ok(r.iter().map(|x| !(x.safe && x.reached_goal)).collect())
            };
            prove(p, &pol.net, opts, &fails, progress)
        }
        Source::Onnx { path, .. } => {
            // what the bound refuses, before tract loads the model
            Loop::new(p, &pol.net)?;
            if std::env::var_os("TRACT_AMX_BF16").is_some() {
                return Err(
                    "TRACT_AMX_BF16 is set: tract would run f32 matrix products in bf16, which the proof does not bound; unset it"
                        .into(),
                );
            }
            #[cfg(feature = "onnx")]
            {
                let sim = crate::sim::Sim::from_problem(p).map_err(|e| e.to_string())?;
                let model =
                    crate::falsify::onnx::OnnxPolicy::load(path, sim.obs_dim(), sim.act_dim())?;
                let fails = |starts: &[Pt]| -> Result<Vec<bool>, String> {
                    let r = crate::rl::rollouts(&sim, &model, starts, false)
                        .map_err(|e| e.to_string())?;
                    Ok(r.iter().map(|x| !(x.safe && x.reached_goal)).collect())
                };
                prove(p, &pol.net, opts, &fails, progress)
            }
            #[cfg(not(feature = "onnx"))]
            {
                let _ = path;
                let none =
                    |starts: &[Pt]| -> Result<Vec<bool>, String> { Ok(vec![false; starts.len()]) };
                prove(p, &pol.net, opts, &none, progress)
            }
        }
    }
}

/// Writes the certificate of `proof` to `cert` (atomically), naming the
/// spec at `spec_path` and the policy relative to it.
pub fn write_certificate(
    p: &Problem,
    spec_path: &std::path::Path,
    proof: &Proof,
    pol: &RunPolicy,
    cert: &std::path::Path,
) -> Result<(), String> {
    let steps = Loop::new(p, &pol.net)?.steps();
    let c = certificate(
        p,
        proof,
        steps,
        pol.reference(cert),
        crate::certificate::spec_path_for(spec_path, cert),
    );
    let text = serde_json::to_string_pretty(&c).map_err(|e| e.to_string())?;
    crate::files::write_atomic(cert, format!("{text}\n").as_bytes()).map_err(|e| e.to_string())
}

/// Joins policy certificates of the same spec, policy, gate and step
/// count (parts proven on different machines, `--pieces K/N`) into one
/// written to `out`: the union of their pieces, a piece that lies inside
/// another counted once (dyadic pieces are nested or disjoint, so that is
/// the only overlap). The paths are re-based to `out`'s folder. Not
/// trusted: `check` re-verifies the result.
pub fn merge(
    inputs: &[(std::path::PathBuf, PolicyCertificate)],
    out: &std::path::Path,
) -> Result<PolicyCertificate, String> {
    let Some((first_path, first)) = inputs.first() else {
        return Err("no certificates to merge".into());
    };
    let dir_of = |p: &std::path::Path| {
        p.parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(std::path::Path::new("."))
            .to_path_buf()
    };
    let out_dir = dir_of(out);
    let rebase = |cert: &std::path::Path, rel: &str| {
        crate::certificate::relative_path(&dir_of(cert).join(rel), &out_dir)
    };
    // (steps, pieces, goal boxes) of a certificate's one claim
    type Listed = (u32, Vec<[u64; 2]>, Vec<[f64; 4]>);
    let claim = |c: &PolicyCertificate| -> Result<Listed, String> {
        match c.claims.as_slice() {
            [
                PolicyClaim::PiecesProven {
                    steps,
                    pieces,
                    goal_boxes,
                    ..
                },
            ] => Ok((*steps, pieces.clone(), goal_boxes.clone())),
            _ => Err("a policy certificate has one pieces-proven claim".into()),
        }
    };
    let (steps, _, _) = claim(first)?;
    let pol = first
        .policy
        .clone()
        .ok_or_else(|| format!("{}: not a policy certificate", first_path.display()))?;
    let mut all: Vec<([u64; 2], [f64; 4])> = Vec::new();
    for (path, c) in inputs {
        let same = c.spec.sha256 == first.spec.sha256
            && c.spec.map_sha256 == first.spec.map_sha256
            && c.policy.as_ref().is_some_and(|q| {
                let sha =
                    |f: &Option<crate::certificate::FileRef>| f.as_ref().map(|f| f.sha256.clone());
                sha(&q.tensors) == sha(&pol.tensors)
                    && sha(&q.run) == sha(&pol.run)
                    && sha(&q.model) == sha(&pol.model)
                    && q.gate == pol.gate
            })
            && c.tolerance == first.tolerance;
        if !same {
            return Err(format!(
                "{} names another spec, policy, gate rule or tolerance than {}",
                path.display(),
                first_path.display()
            ));
        }
        let (st, pieces, boxes) = claim(c).map_err(|e| format!("{}: {e}", path.display()))?;
        if st != steps || pieces.len() != boxes.len() {
            return Err(format!(
                "{}: another step count, or a piece without its goal box",
                path.display()
            ));
        }
        all.extend(pieces.into_iter().zip(boxes));
    }
    // coarsest first: a piece inside one already kept is counted once
    all.sort_by_key(|(pc, _)| (pc[0], pc[1]));
    let mut kept: Vec<([u64; 2], [f64; 4])> = Vec::new();
    for (pc, bx) in all {
        let inside = kept.iter().any(|(q, _)| {
            pc[0] >= q[0] && pc[0] <= MAX_DEPTH as u64 && (pc[1] >> (pc[0] - q[0])) == q[1]
        });
        if !inside {
            kept.push((pc, bx));
        }
    }
    kept.sort_by(|x, y| {
        crate::kernel::policy::params(x.0[0] as u32, x.0[1])[0]
            .total_cmp(&crate::kernel::policy::params(y.0[0] as u32, y.0[1])[0])
    });
    let pieces: Vec<[u64; 2]> = kept.iter().map(|k| k.0).collect();
    let fraction = policy::cover(&pieces)? as f64 / (1u64 << MAX_DEPTH) as f64;
    let verdict = if fraction == 1.0 {
        PolicyVerdict::Proved
    } else {
        PolicyVerdict::Partial
    };
    let mut m = first.clone();
    m.schema_version = crate::certificate::SCHEMA_VERSION;
    m.tool_version = env!("CARGO_PKG_VERSION").into();
    m.spec.path = rebase(first_path, &first.spec.path);
    let mut pol = pol;
    for f in [&mut pol.tensors, &mut pol.run, &mut pol.model]
        .into_iter()
        .flatten()
    {
        f.path = rebase(first_path, &f.path);
    }
    m.policy = Some(pol);
    m.verdict = verdict.as_str().into();
    m.claims = vec![PolicyClaim::PiecesProven {
        id: "pieces-proven".into(),
        steps,
        goal_boxes: kept.iter().map(|k| k.1).collect(),
        pieces,
        fraction,
    }];
    Ok(m)
}

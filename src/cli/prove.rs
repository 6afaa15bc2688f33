//! `topocert prove`: a certificate that a trained policy is safe and
//! reaches the goal from every start of X_init.

use super::train::{load_spec, set_threads};
use super::{ProveExit, out, write_atomic};
use clap::Parser;
use std::path::{Path, PathBuf};
use topocert::prove::{self, Options, RunPolicy, Status};

#[derive(Parser)]
#[command(
    about = "Prove that a trained policy is safe and reaches the goal from every start of X_init",
    after_help = "Examples:\n  topocert prove specs/pillar-point.toml --policy proofs/experiments/pillar-point-default/mupo\n  topocert prove specs/pillar-point.toml --policy policy.onnx --cert onnx.policy.cert.json\n  topocert prove specs/pillar-region.toml --policy runs/pr-mupo-s0 --render pr.png\n  topocert prove specs/pillar-point.toml --policy runs/pp-sac-s0 --max-depth 18 --json - | jq .fraction\n  topocert prove specs/pillar-point.toml --policy runs/pp-mupo-s0 --cert pp.policy.cert.json && topocert check pp.policy.cert.json\n\nX_init (a segment, a polyline by arc length, or an axis-aligned rectangle in boxes that\nhalve the longer side) is cut into dyadic pieces; each is bounded in closed loop (the f32\nnetwork act runs, the simulator's step, the motion within each step) and split when not\nproven, down to --max-depth. A piece left over is `fails` when act fails from its\nmidpoint, else `undecided`. The point mass with [dynamics] and the vehicle-3dof are\nsupported; runs with the argmax gate, and on the vehicle with mode_blend. An ONNX file\n(*.onnx) is read as an MLP: Gemm, MatMul, Add, Relu, Tanh, Clip on the action's path.\nExit codes: 0 all of X_init (with --pieces: all of the part) proven, 1 a failing start\nwas found, 2 bad input, 3 pieces undecided and none shown to fail."
)]
pub struct Args {
    /// The spec.
    pub spec: PathBuf,
    /// Run directory of `train` (or its checkpoint/ folder), or an ONNX
    /// MLP (`*.onnx`) of the contract `falsify` runs.
    #[arg(long)]
    pub policy: PathBuf,
    /// Write the certificate to PATH (`topocert check PATH` re-verifies it).
    #[arg(long, value_name = "PATH")]
    pub cert: Option<PathBuf>,
    /// Write the proof document as JSON to PATH, or `-` for stdout.
    #[arg(long, value_name = "PATH|-")]
    pub json: Option<String>,
    /// Split pieces down to this depth (a piece is 2^-depth of X_init).
    #[arg(long, value_name = "N", default_value_t = 18,
          value_parser = super::count_in::<4, { prove::MAX_DEPTH as u64 }>)]
    pub max_depth: usize,
    /// Stop splitting after this many seconds; the rest is undecided.
    #[arg(long, value_name = "S")]
    pub time_limit: Option<f64>,
    /// Draw X_init by status and the reach tubes of a few pieces to PATH
    /// (.svg or .png).
    #[arg(long, value_name = "PATH")]
    pub render: Option<PathBuf>,
    /// Prove only part K of N equal dyadic parts of X_init (K from 0, N a
    /// power of two); `topocert merge-proofs` joins the parts' certificates.
    #[arg(long, value_name = "K/N", value_parser = prove::parse_part)]
    pub pieces: Option<(u32, u64)>,
    /// Threads for the pieces, 1 to 256.
    #[arg(long, default_value_t = 1, value_parser = super::count_in::<1, { super::MAX_THREADS }>)]
    pub threads: usize,
}

#[derive(Parser)]
#[command(
    about = "Join the policy certificates of parts of X_init (prove --pieces K/N) into one",
    after_help = "Examples:\n  topocert prove specs/pillar-point.toml --policy runs/pp-mupo --pieces 0/2 --cert part0.json\n  topocert prove specs/pillar-point.toml --policy runs/pp-mupo --pieces 1/2 --cert part1.json\n  topocert merge-proofs part0.json part1.json -o pp.policy.cert.json && topocert check pp.policy.cert.json\n\nThe certificates must name the same spec, policy files, gate rule and step count. Their\npieces are joined; a piece inside another (dyadic pieces are nested or disjoint) is counted\nonce. The verdict is proved when the pieces cover X_init, else partial. check re-verifies\nthe result. Exit codes: 0 written, 2 bad input."
)]
pub struct MergeArgs {
    /// The certificates to join.
    #[arg(required = true)]
    pub certs: Vec<PathBuf>,
    /// Where to write the joined certificate.
    #[arg(short, long, value_name = "PATH")]
    pub out: PathBuf,
}

pub fn run_merge(a: MergeArgs) -> super::RenderExit {
    use super::RenderExit;
    if let Err(e) = super::check_outputs(&[("--out", a.out.as_path())]) {
        eprintln!("error: {e}");
        return RenderExit::BadInput;
    }
    let mut inputs = Vec::new();
    for c in &a.certs {
        let bytes = match topocert::files::read_bounded(c, topocert::files::MAX_CERT_BYTES) {
            Ok(b) => b,
            Err(e) => {
                eprintln!("error: {}: {e}", c.display());
                return RenderExit::BadInput;
            }
        };
        match serde_json::from_slice::<topocert::certificate::policy::PolicyCertificate>(&bytes) {
            Ok(cert) => inputs.push((c.clone(), cert)),
            Err(e) => {
                eprintln!("error: {} is not a policy certificate: {e}", c.display());
                return RenderExit::BadInput;
            }
        }
    }
    let merged = match prove::merge(&inputs, &a.out) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("error: {e}");
            return RenderExit::BadInput;
        }
    };
    let text = serde_json::to_string_pretty(&merged).unwrap_or_default();
    if let Err(e) = write_atomic(&a.out, format!("{text}\n").as_bytes()) {
        eprintln!("error: {e}");
        return RenderExit::BadInput;
    }
    let f = match merged.claims.first() {
        Some(topocert::certificate::policy::PolicyClaim::PiecesProven {
            fraction, pieces, ..
        }) => (*fraction, pieces.len()),
        None => (0.0, 0),
    };
    out(&format!(
        "{}: {} certificates joined, {} pieces, {:.4}% of X_init, verdict {}\n",
        a.out.display(),
        a.certs.len(),
        f.1,
        100.0 * f.0,
        merged.verdict
    ));
    RenderExit::Written
}

pub fn run(a: Args) -> ProveExit {
    set_threads(a.threads);
    // with `--json -` stdout holds the document alone; the summary goes to stderr
    let json_on_stdout = a.json.as_deref() == Some("-");
    let say = |s: &str| {
        if json_on_stdout {
            eprint!("{s}");
        } else {
            out(s);
        }
    };
    let outputs: Vec<(&str, &Path)> = [
        (
            "--json",
            a.json.as_deref().filter(|j| *j != "-").map(Path::new),
        ),
        ("--cert", a.cert.as_deref()),
        ("--render", a.render.as_deref()),
    ]
    .into_iter()
    .filter_map(|(k, v)| v.map(|v| (k, v)))
    .collect();
    if let Err(e) = super::check_outputs(&outputs) {
        eprintln!("error: {e}");
        return ProveExit::BadInput;
    }
    if a.time_limit.is_some_and(|t| !(t.is_finite() && t > 0.0)) {
        eprintln!("error: --time-limit must be a positive number of seconds");
        return ProveExit::BadInput;
    }
    let Some(problem) = load_spec(&a.spec) else {
        return ProveExit::BadInput;
    };
    let pol = match RunPolicy::read(&a.policy) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("error: {e}");
            return ProveExit::BadInput;
        }
    };
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {elapsed} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    let progress = |n: usize, depth: u32| {
        bar.set_message(format!("{n} pieces bounded, depth {depth}"));
        bar.tick();
    };
    let opts = Options {
        max_depth: a.max_depth as u32,
        time_limit: a.time_limit,
        part: a.pieces,
        ..Options::default()
    };
    let t0 = std::time::Instant::now();
    let proof = match prove::prove_run(&problem, &pol, &opts, &progress) {
        Ok(p) => p,
        Err(e) => {
            bar.finish_and_clear();
            eprintln!("error: {e}");
            return ProveExit::BadInput;
        }
    };
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    let fails_n = proof.count(Status::Fails);
    let und = proof.count(Status::Undecided);
    say(&format!(
        "{}: {} on {}: proved on {:.4}% of X_init ({:.6} of {:.6}, {}), {} pieces ({} bounded) in {:.2} s\n",
        problem.name,
        a.policy.display(),
        a.spec.display(),
        100.0 * proof.fraction,
        proof.proven_length,
        proof.length,
        proof.measure,
        proof.pieces.len(),
        proof.bounded,
        secs
    ));
    let init = match prove::Init::of(&problem) {
        Ok(i) => i,
        Err(e) => {
            eprintln!("error: {e}");
            return ProveExit::BadInput;
        }
    };
    let label = |st: Status| {
        if st == Status::Fails {
            "fails    "
        } else {
            "undecided"
        }
    };
    if !matches!(init, prove::Init::Rect(..)) {
        // runs of neighbouring pieces that are not proven, by status, from
        // the first piece's first start to the last's last
        let first = |p: &prove::Piece| init.starts(p.depth, p.index).ends().0;
        let last = |p: &prove::Piece| init.starts(p.depth, p.index).ends().1;
        let mut i = 0;
        let ps = &proof.pieces;
        while i < ps.len() {
            if ps[i].status == Status::Proven {
                i += 1;
                continue;
            }
            let mut j = i;
            while j + 1 < ps.len()
                && ps[j + 1].status == ps[i].status
                && ps[j + 1].s[0] == ps[j].s[1]
            {
                j += 1;
            }
            let start = ps[i..=j].iter().find_map(|p| p.start);
            say(&format!(
                "  {} from {:?} to {:?} (s in [{:.7}, {:.7}], {} pieces){}: {}\n",
                label(ps[i].status),
                first(&ps[i]),
                last(&ps[j]),
                ps[i].s[0],
                ps[j].s[1],
                j - i + 1,
                start
                    .map(|s| format!(", act fails from {s:?}"))
                    .unwrap_or_default(),
                ps[i].why.as_deref().unwrap_or("")
            ));
            i = j + 1;
        }
    } else {
        // a rectangle: the pieces that are not proven, as boxes
        let left: Vec<&prove::Piece> = proof
            .pieces
            .iter()
            .filter(|p| p.status != Status::Proven)
            .collect();
        for p in left.iter().take(12) {
            let (a, b) = init.starts(p.depth, p.index).ends();
            let bx = [a[0], a[1], b[0], b[1]];
            say(&format!(
                "  {} x in [{:.5}, {:.5}], y in [{:.5}, {:.5}]{}: {}\n",
                label(p.status),
                bx[0],
                bx[2],
                bx[1],
                bx[3],
                p.start
                    .map(|s| format!(", act fails from {s:?}"))
                    .unwrap_or_default(),
                p.why.as_deref().unwrap_or("")
            ));
        }
        if left.len() > 12 {
            say(&format!(
                "  ... and {} more pieces not proven\n",
                left.len() - 12
            ));
        }
    }
    if proof.stopped_early {
        say("  the time limit stopped the splitting early\n");
    }
    if let Some(cp) = &a.cert
        && let Err(e) = prove::write_certificate(&problem, &a.spec, &proof, &pol, cp)
    {
        eprintln!("error: {e}");
        return ProveExit::BadInput;
    }
    if let Some(path) = &a.render
        && let Err(e) = render(&problem, &pol, &proof, path)
    {
        eprintln!("error: {e}");
        return ProveExit::BadInput;
    }
    if let Some(j) = &a.json {
        let doc = serde_json::to_string_pretty(&proof).unwrap_or_default();
        if j == "-" {
            out(&format!("{doc}\n"));
        } else if let Err(e) = write_atomic(Path::new(j), doc.as_bytes()) {
            eprintln!("error: {e}");
            return ProveExit::BadInput;
        }
    }
    if fails_n > 0 {
        ProveExit::Fails
    } else if und > 0 {
        ProveExit::Undecided
    } else {
        ProveExit::Proved
    }
}

/// The picture: the pieces by status, and the tubes of the first and last
/// proven pieces and of the pieces beside what is not proven.
fn render(
    p: &topocert::spec::Problem,
    pol: &RunPolicy,
    proof: &prove::Proof,
    path: &Path,
) -> Result<(), String> {
    use topocert::render::sweep::{ProofView, proof_picture};
    let init = prove::Init::of(p)?;
    let (a, b) = match &init {
        prove::Init::Segment(a, b) | prove::Init::Rect(a, b) => (*a, *b),
        prove::Init::Polyline { pts, .. } => (pts[0], pts[pts.len() - 1]),
    };
    let starts = |x: &prove::Piece| init.starts(x.depth, x.index);
    let lp = prove::Loop::new(p, &pol.net)?;
    let ps = &proof.pieces;
    let mut chosen: Vec<usize> = Vec::new();
    let mut push = |i: usize| {
        if i < ps.len() && !chosen.contains(&i) && chosen.len() < 6 {
            chosen.push(i);
        }
    };
    // the ends, and around the first run of pieces that are not proven:
    // the proven piece before it, one in its middle, the proven one after
    push(0);
    push(ps.len().saturating_sub(1));
    if let Some(i) = ps.iter().position(|x| x.status != Status::Proven) {
        let j = (i..ps.len())
            .find(|&j| ps[j].status == Status::Proven)
            .unwrap_or(ps.len());
        if i > 0 {
            push(i - 1);
        }
        push((i + j) / 2);
        push(j);
    }
    chosen.sort_unstable();
    let tubes = chosen
        .iter()
        .map(|&i| {
            let pc = &ps[i];
            let (r, tube) = lp.tube_starts(&starts(pc));
            let label = match pc.t {
                None => format!("s in [{:.5}, {:.5}]", pc.s[0], pc.s[1]),
                Some(t) => format!(
                    "s in [{:.4}, {:.4}], t in [{:.4}, {:.4}]",
                    pc.s[0], pc.s[1], t[0], t[1]
                ),
            };
            (label, tube, r.is_ok())
        })
        .collect();
    let status = |x: &prove::Piece| match x.status {
        Status::Proven => 0,
        Status::Fails => 1,
        Status::Undecided => 2,
    };
    let boxes = matches!(init, prove::Init::Rect(..)).then(|| {
        ps.iter()
            .map(|x| {
                let (lo, hi) = starts(x).ends();
                (topocert::geometry::Aabb::new(lo, hi), status(x))
            })
            .collect()
    });
    let paths = if matches!(init, prove::Init::Rect(..)) {
        Vec::new()
    } else {
        ps.iter()
            .map(|x| {
                let (p0, p1) = starts(x).ends();
                (p0, p1, status(x))
            })
            .collect()
    };
    let view = ProofView {
        init: (a, b),
        boxes,
        paths,
        pieces: ps
            .iter()
            .map(|x| {
                let st = match x.status {
                    Status::Proven => 0,
                    Status::Fails => 1,
                    Status::Undecided => 2,
                };
                (x.s, st)
            })
            .collect(),
        tubes,
        caption: format!(
            "{}: proved on {:.4}% of X_init; reach tubes of {} pieces",
            p.name,
            100.0 * proof.fraction,
            chosen.len()
        ),
    };
    // through a temporary file beside it: nothing half-written
    let tmp = topocert::files::Temp::beside(path);
    proof_picture(p, &view, tmp.path()).map_err(|e| e.to_string())?;
    tmp.persist(path)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

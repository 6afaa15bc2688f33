//! `topocert act`: one closed-loop rollout of a trained policy.

use super::train::{load_spec, set_threads};
use super::{ActExit, out, write_atomic};
use clap::Parser;
use std::path::PathBuf;
use topocert::rl::rollouts;
use topocert::rl::train::{GateRule, WithGate, load_policy_on, mode_changes};

#[derive(Parser)]
#[command(
    about = "Roll a trained policy out from one start and print its trajectory",
    after_help = "Examples:\n  topocert act runs/bypass-mupo-s0 --spec specs/bypass.toml --start 0,0.0245466\n  topocert act runs/ring-mupo-s0 --spec specs/ring.toml --start 1.75,0 --json - | jq .reached_goal\n  topocert act runs/bypass-mupo-s0 --spec specs/bypass.toml --start 0,0.006 --gate hysteresis:0.1\n\nThe start is a point of the spec's plane (axis order of [space] axes).\nExit codes: 0 safe and reached the goal, 1 violated a constraint or missed the goal, 2 bad input."
)]
pub struct Args {
    /// Run directory (or its checkpoint/ folder).
    pub checkpoint: PathBuf,
    /// The spec the policy acts on.
    #[arg(long)]
    pub spec: PathBuf,
    /// Start point `a0,a1`.
    #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
    pub start: [f64; 2],
    /// Write the rollout as JSON to PATH, or `-` for stdout.
    #[arg(long, value_name = "PATH|-")]
    pub json: Option<String>,
    /// Roll out a policy trained on another spec (same observation layout).
    #[arg(long)]
    other_spec: bool,
    /// The gate at run time: `blend` (the trained policy's own action) or
    /// `hysteresis:EPS` (a latched mode that changes only when another
    /// component's gate weight exceeds the active one's by EPS, in [0, 1)).
    #[arg(long, value_name = "blend|hysteresis:EPS", default_value = "blend", value_parser = GateRule::parse)]
    pub gate: GateRule,
}

fn parse_point(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 2 {
        return Err(format!("expected two numbers `a0,a1`, got {s:?}"));
    }
    let mut p = [0.0; 2];
    for (i, x) in parts.iter().enumerate() {
        p[i] = x
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{x:?} is not a finite number"))?;
    }
    Ok(p)
}

pub fn run(a: Args) -> ActExit {
    set_threads(1);
    if let Some(j) = a.json.as_deref().filter(|j| *j != "-")
        && let Err(e) = super::check_outputs(&[("--json", std::path::Path::new(j))])
    {
        eprintln!("error: {e}");
        return ActExit::BadInput;
    }
    let Some(problem) = load_spec(&a.spec) else {
        return ActExit::BadInput;
    };
    let loaded = match load_policy_on(&a.checkpoint, &problem, a.other_spec) {
        Ok(l) => {
            super::train::warn_unverified(&a.checkpoint, &l.run);
            l
        }
        Err(e) => {
            eprintln!("error: {e}");
            return ActExit::BadInput;
        }
    };
    if !problem.bounds.contains(a.start) {
        eprintln!(
            "error: start {:?} lies outside the space {:?}..{:?}",
            a.start, problem.bounds.lo, problem.bounds.hi
        );
        return ActExit::BadInput;
    }
    let ctrl = WithGate::new(&loaded.agent, a.gate);
    let r = match rollouts(&loaded.sim, &ctrl, &[a.start], true) {
        Ok(mut v) => v.remove(0),
        Err(e) => {
            eprintln!("error: {e}");
            return ActExit::BadInput;
        }
    };
    let changes = r.trace.as_deref().map_or(0, |t| mode_changes(t).count());
    if problem.init.dist_point(a.start) > problem.tolerance() {
        eprintln!("note: start {:?} is not in X_init", a.start);
    }
    let text = topocert::rl::train::ActDocument {
        checkpoint: a.checkpoint.display().to_string(),
        algo: loaded.run.config.algo.name(),
        iteration: loaded.run.progress.iteration,
        spec: a.spec.display().to_string(),
        start: r.start,
        reached_goal: r.reached_goal,
        safe: r.safe,
        worst_h: r.worst_h,
        ret: r.ret,
        steps: r.steps,
        terminal: r.terminal,
        first_mode: r.first_mode,
        gate: a.gate,
        mode_changes: changes,
        envelope_exceeded: r.envelope_exceeded,
        trajectory: r.trace.as_deref(),
    }
    .json();
    match a.json.as_deref() {
        Some("-") => out(&text),
        other => {
            if let Some(path) = other
                && let Err(e) = write_atomic(std::path::Path::new(path), text.as_bytes())
            {
                eprintln!("error: {path}: {e}");
                return ActExit::BadInput;
            }
            let mut s = format!(
                "{} policy (iteration {}) from {:?}: {}, {}; worst h {:+.4}, return {:.2}, {} steps, mode {} at t = 0{}\n",
                loaded.run.config.algo.name(),
                loaded.run.progress.iteration,
                r.start,
                if r.safe {
                    "safe"
                } else {
                    "VIOLATES the constraint"
                },
                if r.reached_goal {
                    "reached the goal"
                } else {
                    "missed the goal"
                },
                r.worst_h,
                r.ret,
                r.steps,
                r.first_mode,
                match a.gate {
                    GateRule::Blend => String::new(),
                    g => format!(
                        ", gate {g}: {changes} latch switch{}",
                        if changes == 1 { "" } else { "es" }
                    ),
                }
            );
            if r.envelope_exceeded > 0.0 {
                s.push_str(&format!(
                    "  the model left the [dynamics] acceleration envelope on {:.1}% of steps\n",
                    100.0 * r.envelope_exceeded
                ));
            }
            s.push_str("      t        a0        a1   action0   action1 mode        h\n");
            if let Some(tr) = &r.trace {
                let every = (tr.len() / 30).max(1);
                for (i, st) in tr.iter().enumerate() {
                    if i % every == 0 || i + 1 == tr.len() || st.h > 0.0 {
                        s.push_str(&format!(
                            "{:7.2} {:9.3} {:9.3} {:9.4} {:9.4} {:4} {:+8.4}\n",
                            st.t,
                            st.position[0],
                            st.position[1],
                            st.action[0],
                            st.action[1],
                            st.mode,
                            st.h
                        ));
                    }
                }
            }
            out(&s);
        }
    }
    if r.safe && r.reached_goal {
        ActExit::Safe
    } else {
        ActExit::Failed
    }
}

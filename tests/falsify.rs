//! The falsifier on hand-written controllers whose failing starts and mode
//! switches are known: a steep but continuous controller must be caught
//! failing between its two classes; a discontinuous one switches safely.

mod common;

use common::{pass_pillar as setup, state_of, toward};
use std::path::Path;
use topocert::confirm::{Examined, Finding, examine};
use topocert::falsify;
use topocert::rl::train::{
    Components, Controller, GateRule, TrainError, WithGate, mode_changes, rollouts,
};

/// Steers toward the lane y* = 2 side(y) and holds 1 m/s along x.
struct Lane {
    side: Side,
}

/// How a [`Lane`] picks its side from y.
enum Side {
    /// `clamp(y / eps, -1, 1)`: continuous.
    Steep(f64),
    /// The sign of y: bifurcated.
    Sign,
    /// Holds y until x = 3, then this side: one mode, and too late to
    /// clear the pillar from below.
    Late(f64),
    /// The sign of y beyond `band`, the opposite sign within it: its gate
    /// changes mode back and forth along y = 0 (a sliding mode into the
    /// pillar) from every start inside the band.
    Chatter(f64),
}

impl Side {
    fn of(&self, y: f64) -> f64 {
        let sign = if y >= 0.0 { 1.0 } else { -1.0 };
        match *self {
            Side::Steep(e) => (y / e).clamp(-1.0, 1.0),
            Side::Sign => sign,
            Side::Late(s) => s,
            Side::Chatter(band) if y.abs() < band => -sign,
            Side::Chatter(_) => sign,
        }
    }
}

impl Controller for Lane {
    fn act(&self, obs: &[f32], n: usize) -> Result<(Vec<[f64; 2]>, Vec<usize>), TrainError> {
        let mut acts = Vec::with_capacity(n);
        let mut modes = Vec::with_capacity(n);
        for o in obs.chunks(6).take(n) {
            let (x, y, vx, vy) = state_of(o);
            let side = self.side.of(y);
            let target = match self.side {
                Side::Late(_) if x < 3.0 => y,
                _ if x < 6.5 => 2.0 * side,
                _ => 0.0,
            };
            acts.push(toward(target, y, vx, vy));
            modes.push(usize::from(side < 0.0));
        }
        Ok((acts, modes))
    }
}

/// A mixture of two lane controllers behind a state-dependent gate that
/// chatters. Component 0 steers to y = +2, component 1 to y = -2, both to
/// y = 0 past the pillar (x >= 6.5). The gate's weight of component 0:
/// beyond |y| = `band` it favours the side of y, 0.9 / 0.1; within the band
/// the other side, 0.45 / 0.55 (its argmax swings across y = 0 into the
/// pillar); past the pillar 0.9 / 0.1 for component 0.
struct GatedLane {
    band: f64,
}

impl GatedLane {
    fn parts(&self, o: &[f32]) -> ([f64; 2], [[f64; 2]; 2]) {
        let (x, y, vx, vy) = state_of(o);
        let sign = if y >= 0.0 { 1.0 } else { -1.0 };
        let w0 = if x >= 6.5 {
            0.9
        } else if y.abs() < self.band {
            0.5 - 0.05 * sign
        } else {
            0.5 + 0.4 * sign
        };
        let lane = |side: f64| toward(if x < 6.5 { 2.0 * side } else { 0.0 }, y, vx, vy);
        ([w0, 1.0 - w0], [lane(1.0), lane(-1.0)])
    }
}

impl Controller for GatedLane {
    /// The gate's argmax component (the first on ties), its action alone.
    fn act(&self, obs: &[f32], n: usize) -> Result<(Vec<[f64; 2]>, Vec<usize>), TrainError> {
        let (mut acts, mut modes) = (Vec::new(), Vec::new());
        for o in obs.chunks(6).take(n) {
            let (w, a) = self.parts(o);
            let m = usize::from(w[1] > w[0]);
            acts.push(a[m]);
            modes.push(m);
        }
        Ok((acts, modes))
    }

    fn components(&self, obs: &[f32], n: usize) -> Result<Option<Components>, TrainError> {
        let (mut weights, mut actions) = (Vec::new(), Vec::new());
        for o in obs.chunks(6).take(n) {
            let (w, a) = self.parts(o);
            weights.extend(w);
            actions.extend(a);
        }
        Ok(Some(Components {
            k: 2,
            weights,
            actions,
        }))
    }
}

#[test]
fn bisection_finds_the_failing_start_of_a_steep_continuous_controller() {
    let (p, sim, piece) = setup();
    let ctrl = Lane {
        side: Side::Steep(0.02),
    };
    // 100 starts: none at y = 0, none inside the narrow failing interval
    let sweep = falsify::sweep(&p, &sim, &ctrl, &piece, 100).expect("sweep");
    assert!(sweep.iter().all(|o| o.ok()), "every swept start succeeds");
    let classes: std::collections::BTreeSet<&str> =
        sweep.iter().map(|o| o.class.as_str()).collect();
    assert_eq!(classes.len(), 2, "{classes:?}");
    let f = falsify::falsify(&p, &sim, &ctrl, &piece, &sweep, 1e-9).expect("falsify");
    assert_eq!(f.failures.len(), 1, "{:?}", f.jumps);
    let fail = &f.failures[0];
    assert!(
        matches!(fail.found_by, topocert::falsify::FoundBy::Bisection { .. }),
        "{}",
        fail.found_by
    );
    assert!(!fail.safe && fail.worst_h > 0.0);
    // the failing start lies where the lane target cannot clear the pillar
    assert!(fail.start[1].abs() < 0.02, "{:?}", fail.start);
    let (t, q) = (
        fail.violation_time.expect("time"),
        fail.violation_place.expect("place"),
    );
    assert!(t > 0.0 && ((q[0] - 5.0).powi(2) + q[1].powi(2)).sqrt() <= 1.0 + 1e-9);
    assert!(f.jumps.is_empty());
}

#[test]
fn a_bifurcated_controller_switches_modes_safely_at_the_known_start() {
    let (p, sim, piece) = setup();
    let ctrl = Lane { side: Side::Sign };
    let sweep = falsify::sweep(&p, &sim, &ctrl, &piece, 100).expect("sweep");
    assert!(sweep.iter().all(|o| o.ok()));
    let f = falsify::falsify(&p, &sim, &ctrl, &piece, &sweep, 1e-9).expect("falsify");
    // no failing start exists: the class changes by a jump at y = 0
    assert!(f.failures.is_empty());
    assert_eq!(f.jumps.len(), 1);
    let j = &f.jumps[0];
    assert!(j.right.s - j.left.s <= 1e-9);
    let sw = falsify::mode_switches(&p, &sim, &ctrl, &piece, &sweep, 1e-9).expect("switches");
    assert_eq!(sw.len(), 1);
    let w = &sw[0];
    assert!(w.both_safe);
    // the switch is at y = 0, i.e. the middle of the segment
    assert!((w.left.s - 0.5).abs() < 1e-8 && (w.right.s - 0.5).abs() < 1e-8);
    assert_ne!(w.left.first_mode, w.right.first_mode);
    assert_ne!(w.left.class, w.right.class);
}

#[test]
fn a_region_of_starts_is_swept_along_its_slices_the_certified_one_first() {
    // bypass-point's geometry with X_init a rect x in [-0.25, 0], |y| <= 3
    // (every start at the goal's x, 30 +- 0.3, when the 10 s horizon ends)
    let text = std::fs::read_to_string("specs/bypass-point.toml").expect("spec");
    let (from, to) = (
        text.find("[init]").expect("init"),
        text.find("[goal]").expect("goal"),
    );
    let text = format!(
        "{}[init]\nkind = \"rect\"\ncenter = [-0.125, 0.0]\nsize = [0.25, 6.0]\n\n{}",
        &text[..from],
        &text[to..]
    );
    let p = topocert::spec::load_bytes(
        Path::new("bypass-region.toml"),
        text.as_bytes(),
        &Default::default(),
    )
    .expect("spec");
    let a = topocert::analysis::verify(&p);
    assert_eq!(
        a.report.verdict,
        topocert::analysis::Verdict::ContinuousInfeasible
    );
    let pieces = falsify::pieces(&p, &a.report).expect("pieces");
    // the certified slice, then the middle and the far end of the box
    assert_eq!(pieces.len(), 3);
    let x: Vec<f64> = pieces.iter().map(|pc| pc.points[0][0]).collect();
    assert!(
        (x[1] + 0.125).abs() < 1e-9 && (x[2] + 0.2).abs() < 1e-9,
        "{x:?}"
    );
    let piece = &pieces[0];
    // the slice one cell in from the end nearest the car, the whole height
    let x0 = a.report.critical_states[0][0];
    assert!((x0 + 0.05).abs() < 1e-9, "{x0}");
    assert!(piece.points.iter().all(|q| q[0] == x0));
    assert!((piece.points[0][1] + 3.0).abs() < 1e-6 && (piece.points[1][1] - 3.0).abs() < 1e-6);
    assert!(
        piece.source.contains("slice x0 = -0.050"),
        "{}",
        piece.source
    );
}

/// Examines a hand-written controller on the pillar's segment of starts.
fn examined(ctrl: &dyn Controller, modes: usize) -> topocert::confirm::PolicyResult {
    let (p, sim, piece) = setup();
    let policy = Examined {
        ctrl,
        modes,
        run: Path::new("hand-written"),
        algo: "lane",
        iteration: 0,
    };
    examine(&p, &sim, &[], &[piece], &policy, 100, 1e-9).expect("examine")
}

#[test]
fn a_confirmation_names_each_way_it_can_fail() {
    let bifurcated = examined(&Lane { side: Side::Sign }, 2);
    let continuous = examined(
        &Lane {
            side: Side::Steep(0.02),
        },
        1,
    );
    assert!(bifurcated.all_ok() && bifurcated.failures() == 0);
    assert_eq!(continuous.failures(), 1);
    let must_fail = |m, b| Finding::of(true, "continuous-infeasible", m, b, None);
    assert_eq!(must_fail(&bifurcated, &continuous), Finding::Confirmed);
    assert_eq!(
        Finding::of(false, "no-obstruction", &bifurcated, &continuous, None),
        Finding::NotCertified {
            verdict: "no-obstruction".into()
        }
    );
    // a continuous policy that never fails contradicts the certificate:
    // the bifurcated controller as the "baseline" jumps once, at y = 0
    let loud = must_fail(&bifurcated, &bifurcated);
    // (no [dynamics] here: nothing leaves an envelope)
    assert_eq!(
        loud,
        Finding::BaselineNeverFails {
            jumps: 1,
            envelope_exceeded: 0.0
        }
    );
    assert!(
        loud.words().ends_with("fails somewhere."),
        "{}",
        loud.words()
    );
    assert!(
        loud.words()
            .starts_with("POSSIBLE VERIFIER OR SIMULATOR MISMATCH")
    );
    // a gate that slides along y = 0 into the pillar: the mode switch at
    // y = 0 fails, and its trajectory changes mode on the way
    let chatter = examined(
        &Lane {
            side: Side::Chatter(0.5),
        },
        2,
    );
    let Finding::SwitchFails { gate } = must_fail(&chatter, &continuous) else {
        panic!("{:?}", must_fail(&chatter, &continuous));
    };
    assert!(!gate.safe && gate.start[1].abs() < 1e-6, "{:?}", gate.start);
    assert!(gate.changes.len() >= 2, "{:?}", gate.changes);
    let first = &gate.changes[0];
    assert!(first.t > 0.0 && first.position[0] < 4.0, "{first:?}");
    assert_ne!(first.from, first.to);
    // its picture: one dot and one label per gate change
    let dir = tempfile::tempdir().expect("tmp");
    let (p, _, _) = setup();
    let drawn = topocert::confirm::report::gate_pictures(&p, &gate, dir.path()).expect("draw");
    assert_eq!(drawn.len(), 2);
    let svg = std::fs::read_to_string(dir.path().join("switch.svg")).expect("svg");
    // (and one in the legend for each of the first 8)
    let n = gate.changes.len();
    assert_eq!(svg.matches("<circle").count(), n + n.min(8), "{svg}");
    for (i, c) in gate.changes.iter().enumerate().take(8) {
        let label = format!(
            "{}: t = {:.2} s: mode {} -&gt; {}",
            i + 1,
            c.t,
            c.from,
            c.to
        );
        assert!(svg.contains(&label), "{label}");
    }
    let violating = gate.trajectory.iter().filter(|s| s.h > 0.0).count();
    assert!(violating > 0);
    let png = std::fs::metadata(dir.path().join("switch.png")).expect("png");
    assert!(png.len() > 1000);
    // the same failures from a mixture whose training had not converged by
    // its rule: the budget ran out, with an estimate from its curve
    let ev = |iteration, goal_rate| topocert::rl::train::EvalSummary {
        iteration,
        mean_return: 0.0,
        worst_h: 0.0,
        goal_rate,
        safe_rate: 1.0,
    };
    let short = topocert::rl::run::convergence(&[ev(500, 0.5), ev(1000, 1.0)], 3, 500);
    let f = Finding::of(
        true,
        "continuous-infeasible",
        &chatter,
        &continuous,
        Some(&short),
    );
    assert_eq!(f, Finding::BudgetRanOut { training: short });
    assert!(f.words().contains("about 2000 iterations"), "{}", f.words());
    // a mixture that keeps one mode from every start, and passes above
    // from where it does not hit the pillar
    let one = examined(
        &Lane {
            side: Side::Late(1.0),
        },
        2,
    );
    let (ok, n) = (one.pieces[0].ok, one.pieces[0].starts);
    assert!(ok > 0 && ok < n, "{ok}/{n}");
    let above = one.pieces[0]
        .sweep
        .iter()
        .find(|o| o.ok())
        .expect("a success");
    assert_eq!(
        must_fail(&one, &continuous),
        Finding::OneClass {
            mode: 0,
            class: Some(above.class.clone())
        }
    );
}

#[test]
fn a_latched_gate_switches_at_most_once_where_its_argmax_chatters() {
    let (p, sim, _) = setup();
    let ctrl = GatedLane { band: 1.0 };
    // y0 = 0.1, inside the band: the gate's argmax picks component 1 (down),
    // then changes mode each time y crosses 0, in a swing that grows (each
    // change acts a step late) but stays inside the band until the pillar
    let start = [0.0, 0.1];
    let argmax = rollouts(&sim, &ctrl, &[start], true)
        .expect("rollout")
        .remove(0);
    let tr = argmax.trace.as_ref().expect("trace");
    assert_eq!(argmax.first_mode, 1);
    assert_eq!(mode_changes(tr).count(), 4);
    assert!(!argmax.safe && argmax.terminal && !argmax.reached_goal);
    assert_eq!(argmax.steps, 46);
    // hysteresis:0 is the argmax without a blend: the same rollout
    let zero = WithGate::new(&ctrl, GateRule::Hysteresis { eps: 0.0 });
    assert_eq!(
        rollouts(&sim, &zero, &[start], true).expect("rollout")[0],
        argmax
    );
    // latched with eps = 0.2: the 0.1 differences inside the band never
    // switch it; it keeps going down, passes below the pillar, and switches
    // once, to component 0, past it (x >= 6.5), where both steer to y = 0
    let latched = WithGate::new(&ctrl, GateRule::Hysteresis { eps: 0.2 });
    let r = rollouts(&sim, &latched, &[start], true)
        .expect("rollout")
        .remove(0);
    let tr = r.trace.as_ref().expect("trace");
    let changes: Vec<_> = mode_changes(tr).collect();
    assert_eq!(changes.len(), 1);
    let (t, q, from, to) = changes[0];
    assert_eq!((from, to), (1, 0));
    // at t = 7.0 s, at (6.55, -2.00): the first state past x = 6.5
    assert!((t - 7.0).abs() < 1e-9, "{t}");
    assert!(
        (q[0] - 6.55).abs() < 1e-6 && (q[1] + 2.0).abs() < 1e-3,
        "{q:?}"
    );
    assert!(r.safe && r.reached_goal && !r.terminal);
    assert_eq!((r.first_mode, r.steps), (1, 120));
    // it passes 2 m below the pillar's centre: clearance 1 m, h = -0.999
    assert!((r.worst_h + 0.9992).abs() < 1e-4, "{}", r.worst_h);
    // component 1 for the first 70 steps (to t = 7.0 s), component 0 after
    let modes: Vec<usize> = tr.iter().map(|st| st.mode).collect();
    assert_eq!(modes.iter().filter(|&&m| m == 1).count(), 70);
    assert!(modes[..70].iter().all(|&m| m == 1) && modes[70..].iter().all(|&m| m == 0));
    // a controller without gate weights cannot be latched
    let plain = Lane { side: Side::Sign };
    let e = rollouts(
        &sim,
        &WithGate::new(&plain, GateRule::Hysteresis { eps: 0.2 }),
        &[start],
        false,
    )
    .expect_err("no gate weights");
    assert!(
        e.to_string()
            .contains("--gate hysteresis needs the gate's weights"),
        "{e}"
    );
    // the examination: without the latch it fails at its mode switch, with
    // it the sweep is clean on both sides of every switch (y0 = -1, 0, 1)
    let continuous = examined(
        &Lane {
            side: Side::Steep(0.02),
        },
        1,
    );
    let must_fail = |m, b| Finding::of(true, "continuous-infeasible", m, b, None);
    let chattering = examined(&ctrl, 2);
    assert_eq!(chattering.gate, GateRule::Blend);
    let pc = &chattering.pieces[0];
    assert_eq!((pc.ok, pc.unsafe_starts, pc.starts), (52, 48, 100));
    assert_eq!(pc.switches.len(), 3);
    assert!(matches!(
        must_fail(&chattering, &continuous),
        Finding::SwitchFails { .. }
    ));
    let held = examined(&latched, 2);
    assert_eq!(held.gate, GateRule::Hysteresis { eps: 0.2 });
    let pc = &held.pieces[0];
    assert_eq!((pc.ok, pc.starts), (100, 100));
    assert_eq!(pc.switches.len(), 3);
    assert!(pc.switches.iter().all(|w| w.both_safe));
    assert_eq!(must_fail(&held, &continuous), Finding::Confirmed);
    // the switch picture of the latched rollout shows where the latch switched
    let o = &pc.sweep[52];
    let gate = topocert::confirm::gate_trace(&sim, &latched, o).expect("trace");
    assert_eq!(gate.gate, GateRule::Hysteresis { eps: 0.2 });
    assert_eq!(gate.changes.len(), 1);
    assert!(gate.safe && gate.reached_goal);
    let dir = tempfile::tempdir().expect("tmp");
    topocert::confirm::report::gate_pictures(&p, &gate, dir.path()).expect("draw");
    let svg = std::fs::read_to_string(dir.path().join("switch.svg")).expect("svg");
    assert!(svg.contains("gate hysteresis:0.2"), "{svg}");
    assert!(svg.contains("1 latch switch)"));
    let c = &gate.changes[0];
    assert!(svg.contains(&format!(
        "1: t = {:.2} s: mode {} -&gt; {}",
        c.t, c.from, c.to
    )));
}

/// `found_by` keeps its words on the wire (the JSON documents and the
/// reports print them) and reads them back; other words are refused.
#[test]
fn found_by_reads_and_writes_the_words_the_reports_print() {
    use topocert::falsify::FoundBy;
    let b = FoundBy::Bisection {
        from: "pillar: right (-y)".into(),
        to: "pillar: left (+y)".into(),
    };
    for (f, words) in [
        (FoundBy::Sweep, "\"sweep\""),
        (
            b,
            "\"bisection between `pillar: right (-y)` and `pillar: left (+y)`\"",
        ),
    ] {
        assert_eq!(serde_json::to_string(&f).unwrap(), words);
        assert_eq!(serde_json::from_str::<FoundBy>(words).unwrap(), f);
    }
    assert!(serde_json::from_str::<FoundBy>("\"luck\"").is_err());
}

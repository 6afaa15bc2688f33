//! The repair loop on scripted controllers whose failing starts are known:
//! which starts each round trains near, on which held-out grid it is
//! judged, and when it stops.

mod common;

use common::{pass_pillar as setup, state_of, toward};
use std::path::Path;
use topocert::confirm::repair::{self, Options, RepairError, Retrain, RoundTraining, Stop};
use topocert::confirm::{Examined, PolicyResult, examine};
use topocert::falsify::Piece;
use topocert::rl::starts::StartMix;
use topocert::rl::train::{Controller, TrainError};
use topocert::sim::Sim;

/// Passes the pillar on the side of y (mode 0 above, 1 below), except that
/// from inside `hole` (a band of y) it holds its lane until x = 4.5 and so
/// drives into the pillar.
struct Holed {
    hole: Option<(f64, f64)>,
}

impl Controller for Holed {
    fn act(&self, obs: &[f32], n: usize) -> Result<(Vec<[f64; 2]>, Vec<usize>), TrainError> {
        let (mut acts, mut modes) = (Vec::new(), Vec::new());
        for o in obs.chunks(6).take(n) {
            let (x, y, vx, vy) = state_of(o);
            let side = if y >= 0.0 { 1.0 } else { -1.0 };
            let held = self.hole.is_some_and(|(lo, hi)| (lo..=hi).contains(&y)) && x < 4.5;
            let target = if held {
                y
            } else if x < 6.5 {
                2.0 * side
            } else {
                0.0
            };
            acts.push(toward(target, y, vx, vy));
            modes.push(usize::from(side < 0.0));
        }
        Ok((acts, modes))
    }
}

/// A "training" that installs round k's scripted hole and records the
/// start mixture it was given.
struct Scripted {
    holes: Vec<Option<(f64, f64)>>,
    now: Holed,
    mixes: Vec<StartMix>,
    /// The rounds it was told to continue from.
    restarts: Vec<usize>,
    /// The round whose training diverges, if any.
    diverge_at: Option<usize>,
}

impl Retrain for Scripted {
    fn round(&mut self, round: usize, mix: &StartMix) -> Result<RoundTraining, RepairError> {
        self.mixes.push(mix.clone());
        if self.diverge_at == Some(round) {
            return Err(RepairError::Diverged(format!("round {round} diverged")));
        }
        self.now = Holed {
            hole: self.holes[round - 1],
        };
        Ok(RoundTraining {
            run: format!("scripted/round-{round}"),
            iterations: 100,
            wall_s: 0.0,
            warm_start: None,
            reused: false,
        })
    }

    fn restart_from(&mut self, round: usize) -> Result<(), String> {
        self.restarts.push(round);
        self.now = Holed {
            hole: if round == 0 {
                Some(HOLE)
            } else {
                self.holes[round - 1]
            },
        };
        Ok(())
    }

    fn judge(
        &self,
        f: &mut dyn FnMut(&Examined) -> Result<PolicyResult, TrainError>,
    ) -> Result<PolicyResult, TrainError> {
        f(&Examined {
            ctrl: &self.now,
            modes: 2,
            run: Path::new("scripted"),
            algo: "scripted",
            iteration: self.mixes.len() as u64,
        })
    }
}

const HOLE: (f64, f64) = (0.30, 0.355);

/// A scripted training with round k's hole `holes[k - 1]`, starting from
/// the policy with [`HOLE`].
fn scripted(holes: Vec<Option<(f64, f64)>>, diverge_at: Option<usize>) -> Scripted {
    Scripted {
        holes,
        now: Holed { hole: Some(HOLE) },
        mixes: Vec::new(),
        restarts: Vec::new(),
        diverge_at,
    }
}

/// [`repair::repair`] of `first` on the pass-pillar piece with `opts`.
fn run(
    s: &mut Scripted,
    first: &PolicyResult,
    opts: &Options,
) -> Result<repair::Repair, RepairError> {
    let (p, sim, piece) = setup();
    repair::repair(
        &p,
        &sim,
        std::slice::from_ref(&piece),
        first,
        opts,
        s,
        &mut |_| {},
    )
}

/// The confirmation's examination of the holed controller: 101 starts,
/// y = -2 + 0.04 i, of which only y = 0.32 lies in the hole.
fn first(
    p: &topocert::spec::Problem,
    sim: &Sim,
    piece: &Piece,
    hole: Option<(f64, f64)>,
) -> PolicyResult {
    let ctrl = Holed { hole };
    let ex = Examined {
        ctrl: &ctrl,
        modes: 2,
        run: Path::new("scripted"),
        algo: "scripted",
        iteration: 0,
    };
    examine(p, sim, &[], std::slice::from_ref(piece), &ex, 101, 1e-9).expect("examine")
}

fn options() -> Options {
    Options {
        rounds: 3,
        iterations: 100,
        share: 0.5,
        radius: 0.04,
        starts: 101,
        tol: 1e-9,
    }
}

fn in_hole(q: [f64; 2]) -> bool {
    (HOLE.0..=HOLE.1).contains(&q[1])
}

#[test]
fn a_failing_start_is_trained_near_and_the_round_is_judged_on_starts_it_never_swept() {
    let (p, sim, piece) = setup();
    let first = first(&p, &sim, &piece, Some(HOLE));
    assert!(!first.all_ok());
    assert_eq!(first.pieces[0].unsafe_starts, 1);
    // round 1 keeps the hole, round 2 closes it
    let mut s = scripted(vec![Some(HOLE), None, None], None);
    let mut heard = Vec::new();
    let rep = repair::repair(
        &p,
        &sim,
        std::slice::from_ref(&piece),
        &first,
        &options(),
        &mut s,
        &mut |r| heard.push((r.round, r.clean)),
    )
    .expect("repair");
    assert_eq!(rep.stop, Stop::Clean);
    assert_eq!(rep.chosen, Some(2));
    assert!(s.restarts.is_empty());
    assert_eq!(heard, vec![(1, false), (2, true)]);
    assert_eq!(rep.rounds.len(), 2);
    // round 1 trains near the failing swept start y = 0.32 and the mode
    // switch at y = 0, with the stated share and radius
    let r1 = &rep.rounds[0];
    assert_eq!(r1.added.len(), 2, "{:?}", r1.added);
    assert!((r1.added[0][1] - 0.32).abs() < 1e-12, "{:?}", r1.added);
    assert!(r1.added[1][1].abs() < 1e-8, "{:?}", r1.added);
    assert_eq!(s.mixes[0].focus, r1.added);
    assert_eq!((s.mixes[0].share, s.mixes[0].radius), (0.5, 0.04));
    // judged on the grid moved by 0.618 of a step: y = -2 + 0.04 (i + 0.618),
    // of which y = 0.30472 and 0.34472 lie in the hole
    assert!((r1.held_out.offset - 0.618_033_988_749_895).abs() < 1e-12);
    assert_eq!(r1.held_out.starts, 100);
    assert_eq!((r1.held_out.unsafe_starts, r1.held_out.failures), (2, 2));
    assert_eq!((r1.held_out.switches, r1.held_out.switches_failing), (1, 0));
    assert!(!r1.clean);
    // no judged start is one of the confirmation's 101
    for r in &rep.rounds {
        for o in &r.result.pieces[0].sweep {
            let i = (o.s * 100.0).round();
            assert!(
                (o.s - i / 100.0).abs() > 1e-6,
                "s = {} was swept before",
                o.s
            );
        }
    }
    // round 2 adds round 1's two held-out failures and keeps the earlier starts
    let r2 = &rep.rounds[1];
    assert_eq!(r2.added.len(), 2, "{:?}", r2.added);
    assert!(r2.added.iter().all(|q| in_hole(*q)), "{:?}", r2.added);
    assert_eq!(r2.focus, 4);
    assert_eq!(s.mixes[1].focus.len(), 4);
    assert_eq!(&s.mixes[1].focus[..2], &r1.added[..]);
    assert!((r2.held_out.offset - repair::offset(2)).abs() < 1e-15);
    assert_eq!((r2.held_out.ok, r2.held_out.starts), (100, 100));
    assert!(r2.clean);
}

#[test]
fn the_rounds_stop_at_the_cap_when_the_policy_stays_broken() {
    let (p, sim, piece) = setup();
    let first = first(&p, &sim, &piece, Some(HOLE));
    let mut s = scripted(vec![Some(HOLE); 3], None);
    let rep = run(&mut s, &first, &options()).expect("repair");
    assert_eq!(rep.stop, Stop::RoundCap);
    assert_eq!(rep.rounds.len(), 3);
    assert_eq!(s.mixes.len(), 3);
    let offsets: Vec<f64> = rep.rounds.iter().map(|r| r.held_out.offset).collect();
    for (k, o) in offsets.iter().enumerate() {
        assert!((o - repair::offset(k + 1)).abs() < 1e-15);
        assert!(*o > 0.0 && *o < 1.0);
    }
    assert!(offsets[0] != offsets[1] && offsets[1] != offsets[2] && offsets[0] != offsets[2]);
    for r in &rep.rounds {
        assert!(!r.clean);
        assert!(r.held_out.unsafe_starts >= 1, "round {}", r.round);
        // every failing judged start lies in the hole
        for o in r.result.pieces[0].sweep.iter().filter(|o| !o.ok()) {
            assert!(in_hole(o.start), "{:?}", o.start);
        }
    }
    // the focus only grows
    let sizes: Vec<usize> = s.mixes.iter().map(|m| m.focus.len()).collect();
    assert!(sizes.windows(2).all(|w| w[0] <= w[1]), "{sizes:?}");
    // more rounds than the offsets keep apart are refused
    let too_many = Options {
        rounds: repair::MAX_ROUNDS + 1,
        ..options()
    };
    let e = run(&mut s, &first, &too_many).expect_err("refused");
    assert!(e.to_string().contains("1 to 10 rounds"), "{e}");
    // the first ten offsets are 0.055 of a step apart and from 0 and 1
    let all: Vec<f64> = (1..=repair::MAX_ROUNDS).map(repair::offset).collect();
    for (i, a) in all.iter().enumerate() {
        assert!(a.min(1.0 - a) >= 0.055, "{a}");
        for b in &all[i + 1..] {
            assert!((a - b).abs() >= 0.055, "{a} {b}");
        }
    }
}

#[test]
fn a_clean_policy_is_not_retrained() {
    let (p, sim, piece) = setup();
    let first = first(&p, &sim, &piece, None);
    assert!(first.all_ok());
    let mut s = scripted(vec![], None);
    let rep = run(&mut s, &first, &options()).expect("repair");
    assert_eq!(rep.stop, Stop::NothingToRepair);
    assert!(rep.rounds.is_empty() && s.mixes.is_empty());
}

#[test]
fn a_round_that_judges_worse_is_not_continued_from_and_the_best_round_is_kept() {
    let (p, sim, piece) = setup();
    let first = first(&p, &sim, &piece, Some(HOLE));
    // round 2 widens the hole (more failing starts), round 3 keeps it wide
    let wide = Some((0.10, 0.60));
    let mut s = scripted(vec![Some(HOLE), wide, wide], None);
    let rep = run(&mut s, &first, &options()).expect("repair");
    assert_eq!(rep.stop, Stop::RoundCap);
    let fails: Vec<usize> = rep.rounds.iter().map(|r| r.held_out.failures).collect();
    assert_eq!(fails[0], 2, "{fails:?}");
    assert!(fails[1] > fails[0] && fails[2] > fails[0], "{fails:?}");
    // round 3 continued from round 1, and round 1's policy is the repaired
    // one, made current again at the end
    let from: Vec<usize> = rep.rounds.iter().map(|r| r.from_round).collect();
    assert_eq!(from, vec![0, 1, 1]);
    assert_eq!(s.restarts, vec![1, 1]);
    assert_eq!(rep.chosen, Some(1));
    assert_eq!(rep.repaired().map(|r| r.round), Some(1));
    assert_eq!(s.now.hole, Some(HOLE));
}

#[test]
fn a_diverged_round_ends_the_repair_as_a_divergence() {
    let (p, sim, piece) = setup();
    let first = first(&p, &sim, &piece, Some(HOLE));
    let mut s = scripted(vec![Some(HOLE); 3], Some(2));
    let e = run(&mut s, &first, &options()).expect_err("diverged");
    assert_eq!(e, RepairError::Diverged("round 2 diverged".into()));
    assert_eq!(s.mixes.len(), 2);
}

//! A training run on disk: the loop of iterations with its CSV logs
//! (`train.csv` every 100 iterations, `eval.csv` at every evaluation),
//! checkpoints, and progress reported through a callback, so that the
//! command line only prints.

use super::train::{EvalSummary, TrainError, Trainer};
use std::io::Write;
use std::path::Path;
use std::time::Instant;

/// What a run reports as it goes.
#[derive(Debug, Clone, Copy)]
pub enum Progress<'a> {
    /// Every 100 iterations (and at the end): the mean return and worst
    /// constraint value of the last 50 training episodes, and the mean
    /// update time since the last report.
    Log {
        iteration: u64,
        total: u64,
        recent_return: f64,
        recent_worst_h: f64,
        ms_per_update: f64,
        last_eval: Option<&'a EvalSummary>,
    },
    /// An evaluation on the fixed starts.
    Eval {
        iteration: u64,
        total: u64,
        eval: &'a EvalSummary,
        elapsed_s: f64,
    },
}

/// What a finished run did.
#[derive(Debug, Clone)]
pub struct RunSummary {
    pub iterations: u64,
    pub env_steps: u64,
    pub wall_s: f64,
    pub median_ms_per_update: f64,
    pub eval: Option<EvalSummary>,
    /// Stopped before its iteration total: the last
    /// `stop_after_ok_evals` evaluations were safe and at the goal.
    pub converged: bool,
    /// With `keep_best`: the evaluation of the policy in `best/`.
    pub best: Option<EvalSummary>,
}

/// The JSON document `topocert train` prints when a run ends (keys
/// sorted, as every document of the CLI).
#[derive(Debug, Clone, serde::Serialize)]
pub struct TrainDocument<'a> {
    pub run: String,
    pub algo: &'a str,
    pub iterations: u64,
    pub env_steps: u64,
    pub wall_s: f64,
    pub median_ms_per_update: f64,
    pub eval: Option<&'a EvalSummary>,
    pub converged: bool,
    pub best: Option<&'a EvalSummary>,
    pub gate: Option<&'a super::train::GateRecord>,
}

impl TrainDocument<'_> {
    /// Pretty JSON with a final newline.
    pub fn json(&self) -> String {
        crate::files::sorted_json(self)
    }
}

/// Safe and at the goal from every fixed evaluation start.
pub fn eval_ok(e: &EvalSummary) -> bool {
    e.goal_rate >= 1.0 && e.safe_rate >= 1.0
}

/// Is evaluation `a` better than `b`: safe and at the goal everywhere
/// first, then the higher mean return (the earlier one on ties).
pub fn better(a: &EvalSummary, b: &EvalSummary) -> bool {
    (eval_ok(a), a.mean_return) > (eval_ok(b), b.mean_return)
}

/// The evaluations in a run's `eval.csv`, in order (none when it has none).
pub fn read_evals(dir: &Path) -> Vec<EvalSummary> {
    let Ok(text) = std::fs::read_to_string(dir.join("eval.csv")) else {
        return Vec::new();
    };
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let v: Vec<f64> = l.split(',').filter_map(|x| x.parse().ok()).collect();
            (v.len() == 5).then(|| EvalSummary {
                iteration: v[0] as u64,
                mean_return: v[1],
                worst_h: v[2],
                goal_rate: v[3],
                safe_rate: v[4],
            })
        })
        .collect()
}

/// How many evaluations at the end of `evals` were safe and at the goal.
pub fn ok_streak(evals: &[EvalSummary]) -> u32 {
    evals.iter().rev().take_while(|e| eval_ok(e)).count() as u32
}

/// Where a run's evaluation stands against its stopping rule.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Convergence {
    pub iteration: u64,
    /// Consecutive evaluations at the end that were safe and at the goal,
    /// and how many the rule asks for.
    pub streak: u32,
    pub needed: u32,
    pub converged: bool,
    /// The last evaluation's goal and safe rates.
    pub goal_rate: f64,
    pub safe_rate: f64,
    /// An estimate of the iterations the rule would need, from the curve:
    /// the missing streak after the last evaluation when it was already
    /// safe and at the goal, else the trend of goal rate x safe rate over
    /// the last half of the curve; `None` when that trend is not rising.
    pub estimate: Option<u64>,
}

/// [`Convergence`] of evaluations taken every `every` iterations against a
/// rule of `needed` consecutive successes.
pub fn convergence(evals: &[EvalSummary], needed: u32, every: u64) -> Convergence {
    let streak = ok_streak(evals);
    let last = evals.last();
    let iteration = last.map_or(0, |e| e.iteration);
    let score = |e: &EvalSummary| e.goal_rate * e.safe_rate;
    let estimate = if streak > 0 || needed == 0 {
        Some(iteration + u64::from(needed.saturating_sub(streak)) * every)
    } else {
        // the least-squares slope of the score over the last half
        let tail = &evals[evals.len() / 2..];
        let n = tail.len() as f64;
        let mx = tail.iter().map(|e| e.iteration as f64).sum::<f64>() / n;
        let my = tail.iter().map(score).sum::<f64>() / n;
        let sxy: f64 = tail
            .iter()
            .map(|e| (e.iteration as f64 - mx) * (score(e) - my))
            .sum();
        let sxx: f64 = tail.iter().map(|e| (e.iteration as f64 - mx).powi(2)).sum();
        let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
        let now = last.map_or(0.0, score);
        (slope > 0.0)
            .then(|| iteration + ((1.0 - now) / slope).ceil() as u64 + u64::from(needed) * every)
    };
    Convergence {
        iteration,
        streak,
        needed,
        converged: needed > 0 && streak >= needed,
        goal_rate: last.map_or(0.0, |e| e.goal_rate),
        safe_rate: last.map_or(0.0, |e| e.safe_rate),
        estimate,
    }
}

pub const TRAIN_HEADER: &str = "iteration,env_steps,episodes,episode_return,episode_worst_h,critic_loss,actor_loss,alpha,ms_per_update";
pub const EVAL_HEADER: &str = "iteration,mean_return,worst_h,goal_rate,safe_rate";

fn eval_row(it: u64, e: &EvalSummary) -> String {
    format!(
        "{it},{:.4},{:.4},{:.3},{:.3}",
        e.mean_return, e.worst_h, e.goal_rate, e.safe_rate
    )
}

/// Trains `t` to its iteration total in `dir`: logs, evaluations and
/// checkpoints (every `checkpoint_every` iterations and at the end). With
/// `stop_after_ok_evals` it stops (and checkpoints) as soon as that many
/// consecutive evaluations were safe and at the goal; with `keep_best` each
/// evaluation better than the best so far ([`better`]) saves the run to
/// `best/`. A resumed run first drops the log rows past its checkpoint and
/// takes its streak from `eval.csv` and its best from `best/`. A non-finite
/// loss stops it with [`TrainError::NotFinite`] naming the last checkpoint.
pub fn run(
    t: &mut Trainer,
    dir: &Path,
    on: &mut dyn FnMut(Progress),
) -> Result<RunSummary, TrainError> {
    std::fs::create_dir_all(dir).map_err(|source| TrainError::Io {
        path: dir.into(),
        source,
    })?;
    let train_csv = dir.join("train.csv");
    let eval_csv = dir.join("eval.csv");
    truncate_csv(&train_csv, t.iteration)?;
    truncate_csv(&eval_csv, t.iteration)?;
    let h = t.config.hyper.clone();
    let total = h.iterations;
    let start = Instant::now();
    if t.iteration == 0 {
        // the untrained policy, so the log shows what training gained
        let e = t.evaluate()?;
        append(&eval_csv, EVAL_HEADER, &eval_row(0, &e))?;
    }
    let needed = h.stop_after_ok_evals;
    let mut streak = ok_streak(&read_evals(dir));
    let mut best = if h.keep_best { best_so_far(dir) } else { None };
    let mut last_saved = t.iteration;
    let mut log = Log::default();
    let converged = |streak: u32| needed > 0 && streak >= needed;
    while t.iteration < total && !converged(streak) {
        let stats = t.iterate().map_err(|e| match e {
            TrainError::NotFinite {
                iteration, what, ..
            } => TrainError::NotFinite {
                iteration,
                what,
                kept: last_saved,
            },
            e => e,
        })?;
        log.add(&stats);
        let it = t.iteration;
        if it.is_multiple_of(100) || it == total {
            log.write(t, &train_csv, total, on)?;
        }
        if it.is_multiple_of(h.eval_every) || it == total {
            let e = t.evaluate()?;
            append(&eval_csv, EVAL_HEADER, &eval_row(it, &e))?;
            streak = if eval_ok(&e) { streak + 1 } else { 0 };
            if h.keep_best && best.as_ref().is_none_or(|b| better(&e, b)) {
                t.save_as(dir, "best")?;
                best = Some(e.clone());
            }
            on(Progress::Eval {
                iteration: it,
                total,
                eval: &e,
                elapsed_s: start.elapsed().as_secs_f64(),
            });
        }
        if it.is_multiple_of(h.checkpoint_every) || it == total || converged(streak) {
            t.save(dir)?;
            last_saved = it;
        }
    }
    log.update_ms.sort_by(f64::total_cmp);
    Ok(RunSummary {
        iterations: t.iteration,
        env_steps: t.env_steps,
        wall_s: start.elapsed().as_secs_f64(),
        median_ms_per_update: log
            .update_ms
            .get(log.update_ms.len() / 2)
            .copied()
            .unwrap_or(0.0),
        eval: t.last_eval.clone(),
        converged: converged(streak),
        best,
    })
}

/// The evaluation of the policy a run kept in `best/`, if any.
fn best_so_far(dir: &Path) -> Option<EvalSummary> {
    let ck = dir.join("best");
    super::train::read_run(&ck).ok()?.progress.last_eval
}

/// The training log between two rows: update times and the last losses
/// (the actor's from the last update that had one: it is delayed).
#[derive(Default)]
struct Log {
    ms_sum: f64,
    ms_n: u64,
    last: Option<super::agent::Losses>,
    update_ms: Vec<f64>,
}

impl Log {
    fn add(&mut self, stats: &super::train::IterStats) {
        let Some(l) = stats.losses else {
            return;
        };
        self.ms_sum += stats.update_ms;
        self.ms_n += 1;
        self.update_ms.push(stats.update_ms);
        self.last = match self.last {
            Some(prev) if l.actor.is_none() => Some(super::agent::Losses {
                actor: prev.actor,
                fwd_kl: prev.fwd_kl,
                ..l
            }),
            _ => Some(l),
        };
    }

    fn write(
        &mut self,
        t: &Trainer,
        csv: &Path,
        total: u64,
        on: &mut dyn FnMut(Progress),
    ) -> Result<(), TrainError> {
        let (ret, worst) = recent(t);
        let l = self.last.unwrap_or_default();
        let ms = if self.ms_n > 0 {
            self.ms_sum / self.ms_n as f64
        } else {
            0.0
        };
        let line = format!(
            "{},{},{},{ret:.4},{worst:.4},{:.6},{},{:.6},{ms:.3}",
            t.iteration,
            t.env_steps,
            t.episodes,
            l.critic,
            l.actor.map(|x| format!("{x:.6}")).unwrap_or_default(),
            l.alpha,
        );
        append(csv, TRAIN_HEADER, &line)?;
        on(Progress::Log {
            iteration: t.iteration,
            total,
            recent_return: ret,
            recent_worst_h: worst,
            ms_per_update: ms,
            last_eval: t.last_eval.as_ref(),
        });
        self.ms_sum = 0.0;
        self.ms_n = 0;
        Ok(())
    }
}

/// Appends `line` to a CSV, writing `header` first when the file is new.
fn append(path: &Path, header: &str, line: &str) -> Result<(), TrainError> {
    let new = !path.exists();
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|source| TrainError::Io {
            path: path.into(),
            source,
        })?;
    let text = if new {
        format!("{header}\n{line}\n")
    } else {
        format!("{line}\n")
    };
    f.write_all(text.as_bytes())
        .map_err(|source| TrainError::Io {
            path: path.into(),
            source,
        })
}

/// Drops CSV rows past `iteration` (left by a run interrupted after its
/// last checkpoint), so a resumed log has each iteration once.
fn truncate_csv(path: &Path, iteration: u64) -> Result<(), TrainError> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(());
    };
    let kept: Vec<&str> = text
        .lines()
        .enumerate()
        .filter(|(i, l)| {
            *i == 0
                || l.split(',')
                    .next()
                    .and_then(|x| x.parse::<u64>().ok())
                    .is_some_and(|it| it <= iteration)
        })
        .map(|(_, l)| l)
        .collect();
    std::fs::write(path, kept.join("\n") + "\n").map_err(|source| TrainError::Io {
        path: path.into(),
        source,
    })
}

fn recent(t: &Trainer) -> (f64, f64) {
    if t.recent.is_empty() {
        return (0.0, 0.0);
    }
    let n = t.recent.len() as f64;
    (
        t.recent.iter().map(|r| r.0).sum::<f64>() / n,
        t.recent
            .iter()
            .map(|r| r.1)
            .fold(f64::NEG_INFINITY, f64::max),
    )
}

//! `confirm`'s repair rounds with real training: each round is a run in
//! `DIR/repair/round-K/` that continues the previous policy
//! ([`Trainer::warm_start`]) with the round's start mixture. A round already
//! complete on disk with the same mixture is used as it is, an interrupted
//! one is resumed, so a second `confirm` repeats nothing.

use indicatif::ProgressBar;
use std::path::PathBuf;
use std::time::Instant;
use topocert::confirm::repair::{RepairError, Retrain, RoundTraining};
use topocert::confirm::{Examined, PolicyResult};
use topocert::rl::starts::StartMix;
use topocert::rl::train::{
    Continuation, GateRule, Loaded, TrainError, Trainer, WithGate, checkpoint_dir, load_policy,
    read_run,
};
use topocert::spec::Problem;

/// The rounds' runs and the policy the last one left.
pub struct Rounds<'a> {
    pub problem: &'a Problem,
    /// `DIR/repair`.
    pub dir: PathBuf,
    /// The policy folder the next round starts from (at first the run's
    /// `best/` if it kept one, else the run).
    pub from: PathBuf,
    /// The policy folder repair started from.
    pub origin: PathBuf,
    pub current: Loaded,
    pub seed: u64,
    pub threads: usize,
    pub iterations: u64,
    pub gate: GateRule,
}

/// Transitions of the loaded policy before the first update, when a
/// round starts without the checkpoint's replay buffer.
const WARMUP: usize = 5_000;

impl Rounds<'_> {
    /// The policy folder of round `k`'s run.
    pub fn round_dir(&self, k: usize) -> PathBuf {
        self.dir.join(format!("round-{k}"))
    }

    fn train(&self, k: usize, mix: &StartMix) -> Result<(u64, bool), RepairError> {
        let rd = self.round_dir(k);
        let _lock = topocert::files::lock_dir(&rd).map_err(|e| e.to_string())?;
        let from = checkpoint_dir(&self.from).map_err(|e| e.to_string())?;
        let mut trainer = if rd.join("checkpoint").exists() {
            let run = checkpoint_dir(&rd)
                .and_then(|ck| read_run(&ck))
                .map_err(|e| e.to_string())?;
            let pp = from.join("policy.safetensors");
            let sha = std::fs::read(&pp)
                .map(|b| topocert::spec::sha256_hex(&b))
                .map_err(|e| format!("{}: {e}", pp.display()))?;
            let same = run.config.starts.as_ref() == Some(mix)
                && run
                    .config
                    .warm_start
                    .as_ref()
                    .is_some_and(|w| w.policy_sha256 == sha)
                && run.config.hyper.iterations == self.iterations
                && run.config.seed == self.seed.wrapping_add(k as u64);
            if !same {
                return Err(RepairError::Failed(format!(
                    "{} holds a repair round of another policy, other starts, another length or another seed; remove {} to repair again",
                    rd.display(),
                    self.dir.display()
                )));
            }
            if run.progress.iteration >= run.config.hyper.iterations {
                eprintln!(
                    "repair round {k}: using the finished run in {}",
                    rd.display()
                );
                return Ok((run.progress.iteration, true));
            }
            eprintln!(
                "repair round {k}: resuming {} at iteration {}",
                rd.display(),
                run.progress.iteration
            );
            Trainer::resume(&rd, self.problem).map_err(|e| e.to_string())?
        } else {
            let c = Continuation {
                iterations: self.iterations,
                seed: self.seed.wrapping_add(k as u64),
                threads: self.threads,
                starts: Some(mix.clone()),
                warmup: WARMUP,
            };
            Trainer::warm_start(self.problem, &from, &c).map_err(|e| e.to_string())?
        };
        let bar = ProgressBar::hidden();
        topocert::rl::run::run(&mut trainer, &rd, &mut |p| super::train::show(&bar, p)).map_err(
            |e| match e {
                TrainError::NotFinite { .. } => {
                    RepairError::Diverged(format!("repair round {k}: {e}"))
                }
                e => RepairError::Failed(e.to_string()),
            },
        )?;
        Ok((trainer.iteration, false))
    }
}

impl Retrain for Rounds<'_> {
    fn round(&mut self, k: usize, mix: &StartMix) -> Result<RoundTraining, RepairError> {
        let t0 = Instant::now();
        eprintln!(
            "repair round {k}: {} iterations from {}, {:.0}% of the episodes starting within {} of {} start(s)",
            self.iterations,
            self.from.display(),
            100.0 * mix.share,
            mix.radius,
            mix.focus.len()
        );
        let (iterations, reused) = self.train(k, mix)?;
        let rd = self.round_dir(k);
        self.current = load_policy(&rd, self.problem).map_err(|e| e.to_string())?;
        self.from = rd.clone();
        Ok(RoundTraining {
            run: rd.display().to_string(),
            iterations,
            wall_s: t0.elapsed().as_secs_f64(),
            warm_start: self.current.run.config.warm_start.clone(),
            reused,
        })
    }

    fn restart_from(&mut self, k: usize) -> Result<(), String> {
        let from = if k == 0 {
            self.origin.clone()
        } else {
            self.round_dir(k)
        };
        eprintln!("repair: back to {}, the best round so far", from.display());
        self.current = load_policy(&from, self.problem).map_err(|e| e.to_string())?;
        self.from = from;
        Ok(())
    }

    fn judge(
        &self,
        f: &mut dyn FnMut(&Examined) -> Result<PolicyResult, TrainError>,
    ) -> Result<PolicyResult, TrainError> {
        let ctrl = WithGate::new(&self.current.agent, self.gate);
        f(&Examined {
            ctrl: &ctrl,
            modes: self.current.agent.policy.k,
            run: &self.from,
            algo: self.current.run.config.algo.name(),
            iteration: self.current.run.progress.iteration,
        })
    }
}

//! A ring replay buffer of transitions, stored flat in f32.

use super::agent::Batch;
use candle_core::{Device, Result, Tensor};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;

pub struct Replay {
    pub cap: usize,
    pub obs_dim: usize,
    pub act_dim: usize,
    obs: Vec<f32>,
    act: Vec<f32>,
    rew: Vec<f32>,
    next: Vec<f32>,
    /// 1 where the transition is absorbing (`Step::absorbing`): no bootstrap.
    terminal: Vec<f32>,
    pub len: usize,
    pub pos: usize,
}

impl Replay {
    pub fn new(cap: usize, obs_dim: usize, act_dim: usize) -> Replay {
        Replay {
            cap,
            obs_dim,
            act_dim,
            obs: vec![0.0; cap * obs_dim],
            act: vec![0.0; cap * act_dim],
            rew: vec![0.0; cap],
            next: vec![0.0; cap * obs_dim],
            terminal: vec![0.0; cap],
            len: 0,
            pos: 0,
        }
    }

    pub fn push(&mut self, obs: &[f32], act: &[f32], rew: f32, next: &[f32], terminal: bool) {
        let (i, o, a) = (self.pos, self.obs_dim, self.act_dim);
        self.obs[i * o..(i + 1) * o].copy_from_slice(obs);
        self.act[i * a..(i + 1) * a].copy_from_slice(act);
        self.rew[i] = rew;
        self.next[i * o..(i + 1) * o].copy_from_slice(next);
        self.terminal[i] = terminal as u8 as f32;
        self.pos = (self.pos + 1) % self.cap;
        self.len = (self.len + 1).min(self.cap);
    }

    /// `n` transitions drawn uniformly with replacement.
    pub fn sample(&self, n: usize, rng: &mut ChaCha8Rng, dev: &Device) -> Result<Batch> {
        let (o, a) = (self.obs_dim, self.act_dim);
        let mut obs = Vec::with_capacity(n * o);
        let mut act = Vec::with_capacity(n * a);
        let mut next = Vec::with_capacity(n * o);
        let mut rew = Vec::with_capacity(n);
        let mut terminal = Vec::with_capacity(n);
        for _ in 0..n {
            let i = rng.random_range(0..self.len);
            obs.extend_from_slice(&self.obs[i * o..(i + 1) * o]);
            act.extend_from_slice(&self.act[i * a..(i + 1) * a]);
            next.extend_from_slice(&self.next[i * o..(i + 1) * o]);
            rew.push(self.rew[i]);
            terminal.push(self.terminal[i]);
        }
        Ok(Batch {
            obs: Tensor::from_vec(obs, (n, o), dev)?,
            act: Tensor::from_vec(act, (n, a), dev)?,
            rew,
            next: Tensor::from_vec(next, (n, o), dev)?,
            terminal,
        })
    }

    /// The stored part, as tensors for a checkpoint.
    pub fn named(&self, dev: &Device) -> Result<Vec<(String, Tensor)>> {
        let (n, o, a) = (self.len.max(1), self.obs_dim, self.act_dim);
        let pad = |v: &[f32], w: usize| {
            let mut x = v[..self.len * w].to_vec();
            x.resize(n * w, 0.0);
            x
        };
        Ok(vec![
            (
                "replay.obs".into(),
                Tensor::from_vec(pad(&self.obs, o), (n, o), dev)?,
            ),
            (
                "replay.act".into(),
                Tensor::from_vec(pad(&self.act, a), (n, a), dev)?,
            ),
            (
                "replay.rew".into(),
                Tensor::from_vec(pad(&self.rew, 1), n, dev)?,
            ),
            (
                "replay.next".into(),
                Tensor::from_vec(pad(&self.next, o), (n, o), dev)?,
            ),
            (
                "replay.terminal".into(),
                Tensor::from_vec(pad(&self.terminal, 1), n, dev)?,
            ),
        ])
    }

    /// Restores what [`Replay::named`] wrote; `len` and `pos` come from the
    /// run's JSON.
    pub fn load(&mut self, t: &HashMap<String, Tensor>, len: usize, pos: usize) -> Result<()> {
        if len > self.cap || pos >= self.cap.max(1) {
            candle_core::bail!(
                "replay state (len {len}, pos {pos}) exceeds capacity {}",
                self.cap
            );
        }
        let get = |k: &str| -> Result<Vec<f32>> {
            t.get(k)
                .ok_or_else(|| candle_core::Error::Msg(format!("checkpoint lacks tensor {k}")))?
                .flatten_all()?
                .to_vec1()
        };
        let fill = |dst: &mut Vec<f32>, src: Vec<f32>, w: usize| -> Result<()> {
            if src.len() < len * w {
                candle_core::bail!("replay tensor too short");
            }
            dst[..len * w].copy_from_slice(&src[..len * w]);
            Ok(())
        };
        fill(&mut self.obs, get("replay.obs")?, self.obs_dim)?;
        fill(&mut self.act, get("replay.act")?, self.act_dim)?;
        fill(&mut self.rew, get("replay.rew")?, 1)?;
        fill(&mut self.next, get("replay.next")?, self.obs_dim)?;
        fill(&mut self.terminal, get("replay.terminal")?, 1)?;
        self.len = len;
        self.pos = pos;
        Ok(())
    }
}

//! The replay buffer: whole episodes of decision points, sampled as sequences of
//! `seq_len` + 1 consecutive decision points (the last one only as the target's next
//! point) so the recurrent actor and mixer tokens unroll over them.

use crate::ess::Episode;
use rand::Rng;
use std::collections::VecDeque;

#[derive(Clone, Debug, Default)]
pub struct ReplayBuffer {
    capacity: usize,
    episodes: VecDeque<Episode>,
}

/// A sampled batch, flattened for tensors. Indices: b (sequence), t (0..=T), i (agent).
#[derive(Clone, Debug, PartialEq)]
pub struct Batch {
    pub b: usize,
    /// T: trained decision points per sequence (the batch holds T + 1).
    pub t: usize,
    pub n: usize,
    /// A: actions per agent.
    pub actions_n: usize,
    pub obs_len: usize,
    pub state_len: usize,
    pub d: usize,
    /// [b, t+1, n, obs_len]
    pub obs: Vec<f32>,
    /// [b, t+1, n]
    pub actions: Vec<i64>,
    pub decided: Vec<bool>,
    pub advanced: Vec<bool>,
    pub alive: Vec<bool>,
    /// [b, t+1, n, A]
    pub avail: Vec<bool>,
    /// [b, t+1, state_len]
    pub state: Vec<f32>,
    /// [b, n, d]: actor input hidden states at the first point of each sequence.
    pub h_in: Vec<f32>,
    /// [b, t+1]
    pub reward: Vec<f32>,
    pub tau: Vec<f32>,
    pub terminal: Vec<bool>,
    /// The point exists (false: padding past the episode's end).
    pub valid: Vec<bool>,
}

impl ReplayBuffer {
    pub fn new(capacity: usize) -> Self {
        ReplayBuffer {
            capacity,
            episodes: VecDeque::new(),
        }
    }

    pub fn push(&mut self, episode: Episode) {
        if episode.points.is_empty() {
            return;
        }
        if self.episodes.len() == self.capacity {
            self.episodes.pop_front();
        }
        self.episodes.push_back(episode);
    }

    pub fn len(&self) -> usize {
        self.episodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.episodes.is_empty()
    }

    pub fn episodes(&self) -> impl Iterator<Item = &Episode> {
        self.episodes.iter()
    }

    /// Samples `b` sequences of `t` + 1 decision points: an episode uniformly, then a
    /// start uniformly among its points. Points past the episode's end are padding.
    pub fn sample(&self, b: usize, t: usize, rng: &mut impl Rng) -> Option<Batch> {
        let first = self.episodes.front()?.points.first()?;
        let n = first.actions.len();
        let a_n = first.avail.len() / n;
        let obs_len = first.obs.len() / n;
        let state_len = first.state.len();
        let d = first.h_in.len() / n;
        let steps = t + 1;
        let mut batch = Batch {
            b,
            t,
            n,
            actions_n: a_n,
            obs_len,
            state_len,
            d,
            obs: vec![0.0; b * steps * n * obs_len],
            actions: vec![0; b * steps * n],
            decided: vec![false; b * steps * n],
            advanced: vec![false; b * steps * n],
            alive: vec![false; b * steps * n],
            avail: vec![false; b * steps * n * a_n],
            state: vec![0.0; b * steps * state_len],
            h_in: vec![0.0; b * n * d],
            reward: vec![0.0; b * steps],
            tau: vec![1.0; b * steps],
            terminal: vec![true; b * steps],
            valid: vec![false; b * steps],
        };
        for s in 0..b {
            let ep = &self.episodes[rng.random_range(0..self.episodes.len())];
            let start = rng.random_range(0..ep.points.len());
            batch.h_in[s * n * d..(s + 1) * n * d].copy_from_slice(&ep.points[start].h_in);
            for k in 0..steps {
                let Some(p) = ep.points.get(start + k) else {
                    break;
                };
                let st = s * steps + k;
                batch.obs[st * n * obs_len..(st + 1) * n * obs_len].copy_from_slice(&p.obs);
                batch.state[st * state_len..(st + 1) * state_len].copy_from_slice(&p.state);
                for i in 0..n {
                    let a = st * n + i;
                    batch.actions[a] = i64::from(p.actions[i]);
                    batch.decided[a] = p.decided[i];
                    batch.advanced[a] = p.advanced[i];
                    batch.alive[a] = p.alive[i];
                }
                batch.avail[st * n * a_n..(st + 1) * n * a_n].copy_from_slice(&p.avail);
                batch.reward[st] = p.reward;
                batch.tau[st] = p.tau as f32;
                batch.terminal[st] = p.terminal;
                batch.valid[st] = true;
            }
        }
        Some(batch)
    }
}

//! The replay buffer: whole episodes of decision points, sampled as sequences of
//! `seq_len` + 1 consecutive decision points (the last one only as the target's next
//! point) so the recurrent actor and mixer tokens unroll over them.

use crate::config::SequenceStart;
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
        self.sample_from(b, t, SequenceStart::Uniform, rng)
    }

    /// [`ReplayBuffer::sample`] with the start drawn by `start`.
    pub fn sample_from(
        &self,
        b: usize,
        t: usize,
        start: SequenceStart,
        rng: &mut impl Rng,
    ) -> Option<Batch> {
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
            let (start, points) = sequence_window(ep.points.len(), t, start, rng);
            batch.h_in[s * n * d..(s + 1) * n * d].copy_from_slice(&ep.points[start].h_in);
            for k in 0..points {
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

/// The first point and the number of points (at most `t` + 1) of a sequence drawn from
/// an episode of `len` points. `cover` draws a window of t + 1 points uniformly among
/// the L + T that overlap the episode and keeps its part inside (a window that starts
/// before point 0 is cut short), so every point lies in exactly T + 1 windows.
pub fn sequence_window(
    len: usize,
    t: usize,
    start: SequenceStart,
    rng: &mut impl Rng,
) -> (usize, usize) {
    match start {
        SequenceStart::Uniform => (rng.random_range(0..len), t + 1),
        SequenceStart::Cover => {
            let v = rng.random_range(0..len + t);
            if v < t {
                (0, v + 1)
            } else {
                (v - t, t + 1)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Per point of an episode of `len`, the share of `draws` windows that hold it.
    fn coverage(len: usize, t: usize, start: SequenceStart, draws: usize) -> Vec<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut hits = vec![0usize; len];
        for _ in 0..draws {
            let (s, points) = sequence_window(len, t, start, &mut rng);
            assert!(s < len && (1..=t + 1).contains(&points));
            assert!(start == SequenceStart::Cover || points == t + 1);
            for h in hits.iter_mut().skip(s).take(points) {
                *h += 1;
            }
        }
        hits.iter().map(|&h| h as f64 / draws as f64).collect()
    }

    #[test]
    fn cover_trains_every_point_equally_and_uniform_does_not() {
        // 20 points, sequences of 4 (t = 3): under `cover` each point lies in 4 of the
        // 23 windows; under `uniform` point 0 lies in 1 of 20 starts, a mid point in 4.
        let (len, t, draws) = (20, 3, 400_000);
        let cover = coverage(len, t, SequenceStart::Cover, draws);
        for (k, c) in cover.iter().enumerate() {
            assert!((c - 4.0 / 23.0).abs() < 0.003, "cover, point {k}: {c}");
        }
        let uniform = coverage(len, t, SequenceStart::Uniform, draws);
        assert!((uniform[0] - 1.0 / 20.0).abs() < 0.003, "{}", uniform[0]);
        assert!((uniform[1] - 2.0 / 20.0).abs() < 0.003, "{}", uniform[1]);
        assert!((uniform[10] - 4.0 / 20.0).abs() < 0.003, "{}", uniform[10]);
        // Windows that would start before point 0 are cut, never shifted: the first
        // point's windows hold 1 to t + 1 points, each as often.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut lengths = [0usize; 5];
        for _ in 0..230_000 {
            let (s, points) = sequence_window(len, t, SequenceStart::Cover, &mut rng);
            if s == 0 {
                lengths[points] += 1;
            }
        }
        for &count in &lengths[1..] {
            assert!(
                (count as f64 / 230_000.0 - 1.0 / 23.0).abs() < 0.003,
                "{lengths:?}"
            );
        }
    }
}

//! The replay buffer: whole episodes of decision points, sampled as sequences of
//! `seq_len` + 1 consecutive decision points (the last one only as the target's next
//! point) so the recurrent actor and mixer tokens unroll over them, optionally after
//! up to `burn_in` earlier points that only refresh the recurrent state.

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
    /// Points per sequence minus one (the batch holds t + 1): the burn-in K, then the
    /// T = t - K trained points, then the target's next point.
    pub t: usize,
    /// K: the most burn-in points of a sequence (0: none, learning.md).
    pub burn_in: usize,
    /// [b]: the burn-in points of each sequence (at most K; fewer when the sequence
    /// starts near its episode's start). Sequence s trains its points
    /// burn[s]..burn[s] + T; the points before only carry the recurrent state there.
    pub burn: Vec<usize>,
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
    /// [b, n, d]: actor input hidden states at the first point of each sequence (the
    /// first burn-in point when there is one), as stored at acting time.
    pub h_in: Vec<f32>,
    /// [b, t+1]
    pub reward: Vec<f32>,
    pub tau: Vec<f32>,
    pub terminal: Vec<bool>,
    /// The point exists (false: padding past the episode's end).
    pub valid: Vec<bool>,
    /// [b, t+1, n, A]: the points' lookahead targets (NaN where none); empty when no
    /// point of the batch has any.
    pub lookahead: Vec<f32>,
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
        self.sample_from(b, t, SequenceStart::Uniform, 0, rng)
    }

    /// [`ReplayBuffer::sample`] with the start drawn by `start`, each sequence preceded
    /// by up to `burn_in` earlier points of its episode (as many as there are): its
    /// hidden state is then the one stored at the first of those, and the learner
    /// unrolls the current networks over them before the trained points.
    pub fn sample_from(
        &self,
        b: usize,
        t: usize,
        start: SequenceStart,
        burn_in: usize,
        rng: &mut impl Rng,
    ) -> Option<Batch> {
        if self.episodes.is_empty() {
            return None;
        }
        let windows: Vec<Window> = (0..b)
            .map(|_| {
                let episode = &self.episodes[rng.random_range(0..self.episodes.len())];
                let (start, points) = sequence_window(episode.points.len(), t, start, rng);
                let burn = start.min(burn_in);
                Window {
                    episode,
                    first: start - burn,
                    burn,
                    points: burn + points,
                }
            })
            .collect();
        Batch::gather(&windows, t, burn_in)
    }
}

/// One sampled sequence: `points` consecutive points of `episode` from `first`, of
/// which the first `burn` are burn-in points.
#[derive(Clone, Copy, Debug)]
pub struct Window<'a> {
    pub episode: &'a Episode,
    pub first: usize,
    pub burn: usize,
    pub points: usize,
}

impl Batch {
    /// T: the trained points per sequence.
    pub fn trained_points(&self) -> usize {
        self.t - self.burn_in
    }

    /// Point k of sequence s is in its trained range (burn[s]..burn[s] + T).
    pub fn trains(&self, s: usize, k: usize) -> bool {
        let from = self.burn[s];
        k >= from && k < from + self.trained_points()
    }

    /// The batch of `windows`, each laid out over burn_in + t + 1 points (padding past
    /// a window's end or its episode's), with the hidden state stored at its first
    /// point. None when there is no window or its first point does not exist.
    pub fn gather(windows: &[Window], t: usize, burn_in: usize) -> Option<Batch> {
        let first = windows.first()?.episode.points.first()?;
        let b = windows.len();
        let n = first.actions.len();
        let a_n = first.avail.len() / n;
        let obs_len = first.obs.len() / n;
        let state_len = first.state.len();
        let d = first.h_in.len() / n;
        let steps = burn_in + t + 1;
        let mut batch = Batch {
            b,
            t: burn_in + t,
            burn_in,
            burn: vec![0; b],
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
            lookahead: Vec::new(),
        };
        for (s, w) in windows.iter().enumerate() {
            batch.burn[s] = w.burn.min(burn_in);
            let h_in = &w.episode.points.get(w.first)?.h_in;
            batch.h_in[s * n * d..(s + 1) * n * d].copy_from_slice(h_in);
            for k in 0..w.points.min(steps) {
                let Some(p) = w.episode.points.get(w.first + k) else {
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
                if !p.lookahead.is_empty() {
                    if batch.lookahead.is_empty() {
                        batch.lookahead = vec![f32::NAN; b * steps * n * a_n];
                    }
                    batch.lookahead[st * n * a_n..(st + 1) * n * a_n].copy_from_slice(&p.lookahead);
                }
            }
        }
        Some(batch)
    }
}

/// The first point and the number of points (at most `t` + 1) of a sequence drawn from
/// an episode of `len` points: `t` trained points, then the target's next point.
/// `cover` draws the first trained point a uniformly among the L + T - 1 values
/// -(T - 1)..L - 1 whose trained points overlap the episode, and keeps the part inside
/// (a window that starts before point 0 is cut short, down to one trained point and
/// its next point), so every point is a trained point of exactly T windows.
pub fn sequence_window(
    len: usize,
    t: usize,
    start: SequenceStart,
    rng: &mut impl Rng,
) -> (usize, usize) {
    match start {
        SequenceStart::Uniform => (rng.random_range(0..len), t + 1),
        SequenceStart::Cover => {
            let v = rng.random_range(0..len + t - 1);
            if v + 1 < t {
                (0, v + 2)
            } else {
                (v + 1 - t, t + 1)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Per point of an episode of `len`, the share of `draws` windows that train it
    /// (every point of a window but its last, the target's next point).
    fn coverage(len: usize, t: usize, start: SequenceStart, draws: usize) -> Vec<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut hits = vec![0usize; len];
        for _ in 0..draws {
            let (s, points) = sequence_window(len, t, start, &mut rng);
            assert!(s < len && (2..=t + 1).contains(&points));
            assert!(start == SequenceStart::Cover || points == t + 1);
            for h in hits.iter_mut().skip(s).take(points - 1) {
                *h += 1;
            }
        }
        hits.iter().map(|&h| h as f64 / draws as f64).collect()
    }

    #[test]
    fn cover_trains_every_point_equally_and_uniform_does_not() {
        // 20 points, sequences of 3 trained points (t = 3) and the target's next one:
        // under `cover` each point is trained by 3 of the 22 windows; under `uniform`
        // point 0 by 1 of the 20 starts, point 1 by 2, a mid point by 3.
        let (len, t, draws) = (20, 3, 400_000);
        let cover = coverage(len, t, SequenceStart::Cover, draws);
        for (k, c) in cover.iter().enumerate() {
            assert!((c - 3.0 / 22.0).abs() < 0.003, "cover, point {k}: {c}");
        }
        let uniform = coverage(len, t, SequenceStart::Uniform, draws);
        assert!((uniform[0] - 1.0 / 20.0).abs() < 0.003, "{}", uniform[0]);
        assert!((uniform[1] - 2.0 / 20.0).abs() < 0.003, "{}", uniform[1]);
        assert!((uniform[10] - 3.0 / 20.0).abs() < 0.003, "{}", uniform[10]);
        // Windows that would start before point 0 are cut, never shifted: the first
        // point's windows hold 2 to t + 1 points (1 to t trained), each as often.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut lengths = [0usize; 5];
        for _ in 0..220_000 {
            let (s, points) = sequence_window(len, t, SequenceStart::Cover, &mut rng);
            if s == 0 {
                lengths[points] += 1;
            }
        }
        assert_eq!(lengths[..2], [0, 0]);
        for &count in &lengths[2..] {
            assert!(
                (count as f64 / 220_000.0 - 1.0 / 22.0).abs() < 0.003,
                "{lengths:?}"
            );
        }
    }

    /// An episode of `len` points whose point k is tagged k in its observation, state,
    /// reward and hidden state (2 agents, 1 action, 1-value rows).
    fn tagged_episode(len: usize) -> Episode {
        let points = (0..len)
            .map(|k| {
                let tag = k as f32;
                crate::ess::DecisionPoint {
                    obs: vec![tag, tag],
                    actions: vec![0, 0],
                    decided: vec![true, true],
                    advanced: vec![true, true],
                    alive: vec![true, true],
                    avail: vec![true, true],
                    state: vec![tag],
                    h_in: vec![tag, tag],
                    reward: tag,
                    tau: 1,
                    terminal: k + 1 == len,
                    lookahead: Vec::new(),
                }
            })
            .collect();
        Episode { points }
    }

    #[test]
    fn burn_in_prefixes_each_sequence_with_its_earlier_points() {
        let mut buffer = ReplayBuffer::new(1);
        buffer.push(tagged_episode(12));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let (k, t) = (3, 4);
        let batch = buffer
            .sample_from(400, t, SequenceStart::Uniform, k, &mut rng)
            .unwrap();
        assert_eq!(
            (batch.t, batch.burn_in, batch.trained_points()),
            (k + t, k, t)
        );
        let steps = k + t + 1;
        let mut seen = [false; 12];
        for s in 0..batch.b {
            let burn = batch.burn[s];
            // The first trained point, as drawn; the sequence starts `burn` before it.
            let start = batch.reward[s * steps + burn] as usize;
            seen[start] = true;
            assert_eq!(burn, start.min(k), "sequence {s}");
            // The hidden state is the one stored at the first burn-in point.
            assert_eq!(batch.h_in[s * 2..s * 2 + 2], [(start - burn) as f32; 2]);
            for j in 0..steps {
                let point = start - burn + j;
                let at = s * steps + j;
                // A sequence with less burn-in ends as early: padding after T + 1 points.
                let inside = point < 12 && j < burn + t + 1;
                assert_eq!(batch.valid[at], inside, "sequence {s}, point {j}");
                if inside {
                    assert_eq!(batch.obs[at * 2..at * 2 + 2], [point as f32; 2]);
                    assert_eq!(batch.state[at], point as f32);
                }
                assert_eq!(batch.trains(s, j), (burn..burn + t).contains(&j));
            }
        }
        assert!(seen.iter().all(|&x| x), "every start drawn: {seen:?}");
        // Without burn-in the batch is the plain one.
        let mut a = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let mut b = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        assert_eq!(
            buffer.sample(8, t, &mut a),
            buffer.sample_from(8, t, SequenceStart::Uniform, 0, &mut b)
        );
    }
}

//! Acting: the actor without gradients, batched over all agents that act at a step
//! (one forward pass), and epsilon-greedy choice among the avail actions. The
//! explained pass gives the same hidden states and Q-values bit for bit, with the
//! attention behind them, so watching a policy never changes what it does.

use crate::nets::{ActorNet, Dims};
use burn::module::Module;
use burn::prelude::*;
use rand::Rng;

/// [`Policy::act`]'s outputs and the attention behind them.
#[derive(Clone, Debug, PartialEq)]
pub struct Explained {
    /// New hidden states, k x d (the central network's: its input, unchanged).
    pub h: Vec<f32>,
    /// Q-values, k x A.
    pub q: Vec<f32>,
    /// Per agent, row-major: the Transformer actor's token-0 weights over its 1 + I
    /// tokens (k x (1 + I): the hidden-state token, then the observation rows in
    /// their order), or the central network's agent-token weights over the 2N state
    /// tokens (k x 2N, robot order); averaged over heads, each row summing to 1. None
    /// for the MLP-GRU actor.
    pub attention: Option<Vec<f32>>,
}

pub struct Policy {
    actor: ActorNet,
    device: Device,
    d: usize,
    dims: Dims,
}

impl Policy {
    /// An acting copy of `actor` (no autodiff) with hidden width `d`.
    pub fn new(actor: &ActorNet, dims: Dims, d: usize) -> Self {
        let actor = actor.valid();
        let device = actor
            .devices()
            .first()
            .cloned()
            .expect("the actor has parameters");
        Policy {
            actor,
            device,
            d,
            dims,
        }
    }

    /// New hidden states (k x d) and Q-values (k x A) of k agents, from their hidden
    /// inputs (k x d) and observations (k x rows x features); the central network reads
    /// the global `state` (rows x 5) instead and gives the Q of `agents`, keeping `h`.
    pub fn act(
        &self,
        h: &[f32],
        obs: &[f32],
        state: &[f32],
        agents: &[usize],
    ) -> (Vec<f32>, Vec<f32>) {
        let e = self.forward(h, obs, state, agents, false);
        (e.h, e.q)
    }

    /// [`Policy::act`] with the attention behind each agent's Q ([`Explained`]); `h` and
    /// `q` are bit for bit `act`'s.
    pub fn act_explained(
        &self,
        h: &[f32],
        obs: &[f32],
        state: &[f32],
        agents: &[usize],
    ) -> Explained {
        self.forward(h, obs, state, agents, true)
    }

    /// True when the central network acts (its attention rows are over the 2N state
    /// tokens, not over the hidden state and observation rows).
    pub fn is_central(&self) -> bool {
        self.actor.central().is_some()
    }

    /// Both passes; `explain` also reads the attention.
    fn forward(
        &self,
        h: &[f32],
        obs: &[f32],
        state: &[f32],
        agents: &[usize],
        explain: bool,
    ) -> Explained {
        let k = agents.len();
        let a = self.dims.actions;
        let to_vec = |t: Tensor<2>| t.into_data().try_to_vec::<f32>().expect("f32 tensor");
        if let Some(central) = self.actor.central() {
            let s = Tensor::<3>::from_data(
                TensorData::new(
                    state.to_vec(),
                    [1, self.dims.state_rows, self.dims.state_features],
                ),
                &self.device,
            );
            let (q_all, attention_all) = if explain {
                let (q, att) = central.forward_explained(s);
                (q, Some(att))
            } else {
                (central.forward(s), None)
            };
            let q_all = q_all.into_data().try_to_vec::<f32>().expect("f32 tensor");
            let q = agents
                .iter()
                .flat_map(|&i| q_all[i * a..(i + 1) * a].iter().copied())
                .collect();
            let attention = attention_all.map(|att| {
                let t = self.dims.state_rows;
                let all = att.into_data().try_to_vec::<f32>().expect("f32 tensor");
                agents
                    .iter()
                    .flat_map(|&i| all[i * t..(i + 1) * t].iter().copied())
                    .collect()
            });
            return Explained {
                h: h.to_vec(),
                q,
                attention,
            };
        }
        let h = Tensor::<2>::from_data(TensorData::new(h.to_vec(), [k, self.d]), &self.device);
        let o = Tensor::<3>::from_data(
            TensorData::new(
                obs.to_vec(),
                [k, self.dims.obs_rows, self.dims.obs_features],
            ),
            &self.device,
        );
        let (h_new, q, attention) = if explain {
            self.actor.step_explained(h, o)
        } else {
            self.actor.step(h, o).map(|(h, q)| (h, q, None))
        }
        .expect("a per-agent actor");
        Explained {
            h: to_vec(h_new),
            q: to_vec(q),
            attention: attention.map(to_vec),
        }
    }

    /// [`Policy::act`] for all N agents of an observation, agent i's hidden input at
    /// `h[i d..(i + 1) d]`.
    pub fn act_all(&self, h: &[f32], obs: &[f32], state: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let agents: Vec<usize> = (0..self.dims.n).collect();
        self.act(h, obs, state, &agents)
    }

    pub fn hidden_size(&self) -> usize {
        self.d
    }

    pub fn dims(&self) -> Dims {
        self.dims
    }
}

/// The greedy action among the avail ones (ties: the lowest index).
pub fn greedy(q: &[f32], avail: &[bool]) -> u16 {
    let mut best: Option<(usize, f32)> = None;
    for (a, (&v, &ok)) in q.iter().zip(avail).enumerate() {
        if ok && best.is_none_or(|(_, b)| v > b) {
            best = Some((a, v));
        }
    }
    best.map_or(0, |(a, _)| a as u16)
}

/// Epsilon-greedy among the avail actions.
pub fn epsilon_greedy(q: &[f32], avail: &[bool], eps: f32, rng: &mut impl Rng) -> u16 {
    if rng.random::<f32>() < eps {
        let valid: Vec<usize> = (0..avail.len()).filter(|&a| avail[a]).collect();
        if valid.is_empty() {
            return 0;
        }
        valid[rng.random_range(0..valid.len())] as u16
    } else {
        greedy(q, avail)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::{RunSpec, Trainer};

    /// A tiny run of `method` on V4.
    pub(crate) fn tiny_trainer(method: &str, extra: &[&str]) -> Trainer {
        let sets: Vec<String> = [
            "network.d=16",
            "network.ff=32",
            "network.heads=2",
            "world.episode_steps=60",
        ]
        .iter()
        .chain(extra)
        .map(|s| s.to_string())
        .collect();
        let spec = RunSpec::new(method, "v4", "paper", 3, &sets).unwrap();
        Trainer::new(spec, &Device::flex()).unwrap()
    }

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn act_explained_gives_act_bit_for_bit_with_attention_rows_summing_to_one() {
        for method in ["ours", "fc_hmarl", "smarl"] {
            let t = tiny_trainer(method, &[]);
            let p = t.policy();
            let dims = p.dims();
            let (n, d) = (dims.n, p.hidden_size());
            let obs_len = dims.obs_rows * dims.obs_features;
            let mut env = t.spec.env(&t.scenario).unwrap();
            let obs = env.reset(11).unwrap();
            let h: Vec<f32> = (0..n * d)
                .map(|x| ((x * 7919) % 13) as f32 / 13.0 - 0.5)
                .collect();
            for agents in [vec![0, 1, 2, 3], vec![1, 3]] {
                let k = agents.len();
                let hs: Vec<f32> = agents
                    .iter()
                    .flat_map(|&i| h[i * d..(i + 1) * d].iter().copied())
                    .collect();
                let os: Vec<f32> = agents
                    .iter()
                    .flat_map(|&i| obs.obs[i * obs_len..(i + 1) * obs_len].iter().copied())
                    .collect();
                let (h_act, q_act) = p.act(&hs, &os, &obs.state, &agents);
                let e = p.act_explained(&hs, &os, &obs.state, &agents);
                assert_eq!(bits(&e.h), bits(&h_act), "{method}: h");
                assert_eq!(bits(&e.q), bits(&q_act), "{method}: q");
                assert_eq!(e.q.len(), k * dims.actions);
                let Some(att) = e.attention else {
                    assert_eq!(method, "smarl", "only the MLP-GRU actor has no attention");
                    continue;
                };
                let width = if p.is_central() {
                    dims.state_rows
                } else {
                    1 + dims.obs_rows
                };
                assert_eq!(att.len(), k * width, "{method}");
                for (row, &i) in att.chunks(width).zip(&agents) {
                    let sum: f32 = row.iter().sum();
                    assert!((sum - 1.0).abs() < 1e-5, "{method}: sums to {sum}");
                    assert!(row.iter().all(|w| (0.0..=1.0).contains(w)));
                    if p.is_central() {
                        continue;
                    }
                    assert!(row[0] > 0.0, "the hidden-state token is never masked");
                    let o = &obs.obs[i * obs_len..(i + 1) * obs_len];
                    for r in 0..dims.obs_rows {
                        let f = &o[r * dims.obs_features..(r + 1) * dims.obs_features];
                        let seen = f[crate::nets::actor::FLAG_FEATURES].iter().sum::<f32>() > 0.0;
                        assert_eq!(row[1 + r] > 0.0, seen, "{method}: agent {i} row {r}");
                    }
                }
            }
        }
    }
}

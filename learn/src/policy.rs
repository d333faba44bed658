//! Acting: the actor without gradients, batched over all agents that act at a step
//! (one forward pass), and epsilon-greedy choice among the avail actions.

use crate::nets::{ActorNet, Dims};
use burn::module::Module;
use burn::prelude::*;
use rand::Rng;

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
        let k = agents.len();
        let a = self.dims.actions;
        if let Some(central) = self.actor.central() {
            let s = Tensor::<3>::from_data(
                TensorData::new(
                    state.to_vec(),
                    [1, self.dims.state_rows, self.dims.state_features],
                ),
                &self.device,
            );
            let q_all = central
                .forward(s)
                .into_data()
                .try_to_vec::<f32>()
                .expect("f32 tensor");
            let q = agents
                .iter()
                .flat_map(|&i| q_all[i * a..(i + 1) * a].iter().copied())
                .collect();
            return (h.to_vec(), q);
        }
        let h = Tensor::<2>::from_data(TensorData::new(h.to_vec(), [k, self.d]), &self.device);
        let o = Tensor::<3>::from_data(
            TensorData::new(
                obs.to_vec(),
                [k, self.dims.obs_rows, self.dims.obs_features],
            ),
            &self.device,
        );
        let (h_new, q) = self.actor.step(h, o).expect("a per-agent actor");
        let h_new = h_new.into_data().try_to_vec::<f32>().expect("f32 tensor");
        let q = q.into_data().try_to_vec::<f32>().expect("f32 tensor");
        (h_new, q)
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

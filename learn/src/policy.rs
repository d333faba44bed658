//! Acting: the actor without gradients, batched over all agents that decide at a
//! step (one forward pass), and epsilon-greedy choice among the avail macro-actions.

use crate::nets::actor::TransformerActor;
use burn::module::Module;
use burn::prelude::*;
use rand::Rng;
use swarm_sim::N_MACRO;

pub struct Policy {
    actor: TransformerActor,
    device: Device,
    d: usize,
    rows: usize,
    features: usize,
}

impl Policy {
    /// An acting copy of `actor` (no autodiff) for observations of `rows` x `features`.
    pub fn new(actor: &TransformerActor, rows: usize) -> Self {
        let actor = actor.valid();
        let device = actor
            .devices()
            .first()
            .cloned()
            .expect("the actor has parameters");
        let [features, d] = actor.embed.weight.dims();
        Policy {
            actor,
            device,
            d,
            rows,
            features,
        }
    }

    /// New hidden states (k x d) and Q-values (k x 4) of k deciding agents, from their
    /// hidden inputs (k x d) and observations (k x rows x features).
    pub fn forward(&self, h: &[f32], obs: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let k = h.len() / self.d;
        let h = Tensor::<2>::from_data(TensorData::new(h.to_vec(), [k, self.d]), &self.device);
        let o = Tensor::<3>::from_data(
            TensorData::new(obs.to_vec(), [k, self.rows, self.features]),
            &self.device,
        );
        let (h_new, q) = self.actor.forward(h, o);
        let h_new = h_new.into_data().try_to_vec::<f32>().expect("f32 tensor");
        let q = q.into_data().try_to_vec::<f32>().expect("f32 tensor");
        (h_new, q)
    }

    pub fn hidden_size(&self) -> usize {
        self.d
    }
}

/// The greedy action among the avail ones (ties: the lowest index).
pub fn greedy(q: &[f32], avail: &[bool; N_MACRO]) -> u8 {
    let mut best: Option<(usize, f32)> = None;
    for (a, (&v, &ok)) in q.iter().zip(avail).enumerate() {
        if ok && best.is_none_or(|(_, b)| v > b) {
            best = Some((a, v));
        }
    }
    best.map_or(0, |(a, _)| a as u8)
}

/// Epsilon-greedy among the avail actions.
pub fn epsilon_greedy(q: &[f32], avail: &[bool; N_MACRO], eps: f32, rng: &mut impl Rng) -> u8 {
    if rng.random::<f32>() < eps {
        let valid: Vec<usize> = (0..N_MACRO).filter(|&a| avail[a]).collect();
        if valid.is_empty() {
            return 0;
        }
        valid[rng.random_range(0..valid.len())] as u8
    } else {
        greedy(q, avail)
    }
}

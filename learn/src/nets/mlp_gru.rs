//! The MLP-GRU actor of the baselines (learning.md): the flattened observation through
//! a linear layer and ReLU, a GRU cell carrying the recurrent hidden state (width
//! network.d), and a linear layer to one Q per action. Shared by all blue agents.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{relu, sigmoid, tanh};

#[derive(Module, Debug)]
pub struct MlpGruActor {
    /// Flattened observation (rows x n_f) to the GRU's input width d.
    pub input: Linear,
    /// The GRU cell's input and hidden projections, gates (reset, update, new) side by side.
    pub gru_x: Linear,
    pub gru_h: Linear,
    /// Hidden state to one Q per action.
    pub q_head: Linear,
    pub hidden: usize,
}

impl MlpGruActor {
    pub fn new(
        d: usize,
        rows: usize,
        n_features: usize,
        n_actions: usize,
        device: &Device,
    ) -> Self {
        let linear = |i, o| LinearConfig::new(i, o).init(device);
        MlpGruActor {
            input: linear(rows * n_features, d),
            gru_x: linear(d, 3 * d),
            gru_h: linear(d, 3 * d),
            q_head: linear(d, n_actions),
            hidden: d,
        }
    }

    /// One decision step for B agent-samples: `h` [B, d], `obs` [B, I, n_f]. Returns the
    /// new hidden state [B, d] and the Q-values [B, actions]. The GRU cell is PyTorch's:
    /// r = s(W_r x + U_r h), z = s(W_z x + U_z h), n = tanh(W_n x + r (U_n h)),
    /// h' = (1 - z) n + z h.
    pub fn forward(&self, h: Tensor<2>, obs: Tensor<3>) -> (Tensor<2>, Tensor<2>) {
        let [b, rows, nf] = obs.dims();
        let d = self.hidden;
        let x = relu(self.input.forward(obs.reshape([b, rows * nf])));
        let gx = self.gru_x.forward(x);
        let gh = self.gru_h.forward(h.clone());
        let gate = |t: &Tensor<2>, k: usize| t.clone().narrow(1, k * d, d);
        let r = sigmoid(gate(&gx, 0) + gate(&gh, 0));
        let z = sigmoid(gate(&gx, 1) + gate(&gh, 1));
        let n = tanh(gate(&gx, 2) + r * gate(&gh, 2));
        let h_new = (z.ones_like() - z.clone()) * n + z * h;
        let q = self.q_head.forward(h_new.clone());
        (h_new, q)
    }
}

//! The standard QMIX mixer (Rashid et al.), as learning.md's `qmix` component: hypernetworks
//! on the flattened global state give the weights of a two-layer mixing network,
//! Q_tot = ELU(Q W1 + b1) W2 + b2, with W1 = |hyper_w1(s)| and W2 = |hyper_w2(s)| so that
//! Q_tot is monotone in every Q_i. Not recurrent.

use super::elu;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

#[derive(Module, Debug)]
pub struct QmixMixer {
    pub hyper_w1: Linear,
    pub hyper_w1_out: Linear,
    pub hyper_b1: Linear,
    pub hyper_w2: Linear,
    pub hyper_w2_out: Linear,
    pub hyper_b2: Linear,
    pub hyper_b2_out: Linear,
    /// Agents N and mixing width.
    pub n: usize,
    pub embed: usize,
}

impl QmixMixer {
    /// For N agents, a global state of `state_len` floats, mixing width `embed` and
    /// hypernetwork width `hypernet`.
    pub fn new(n: usize, state_len: usize, embed: usize, hypernet: usize, device: &Device) -> Self {
        let linear = |i, o| LinearConfig::new(i, o).init(device);
        QmixMixer {
            hyper_w1: linear(state_len, hypernet),
            hyper_w1_out: linear(hypernet, n * embed),
            hyper_b1: linear(state_len, embed),
            hyper_w2: linear(state_len, hypernet),
            hyper_w2_out: linear(hypernet, embed),
            hyper_b2: linear(state_len, embed),
            hyper_b2_out: linear(embed, 1),
            n,
            embed,
        }
    }

    /// Mixes B joint samples: `q` [B, N], `state` [B, I, s]. Returns Q_tot [B].
    pub fn forward(&self, q: Tensor<2>, state: Tensor<3>) -> Tensor<1> {
        let [b, rows, sf] = state.dims();
        let (n, e) = (self.n, self.embed);
        let s = state.reshape([b, rows * sf]);
        let w1 = self
            .hyper_w1_out
            .forward(relu(self.hyper_w1.forward(s.clone())))
            .abs()
            .reshape([b, n, e]);
        let b1 = self.hyper_b1.forward(s.clone()).reshape([b, 1, e]);
        let hidden = elu(q.reshape([b, 1, n]).matmul(w1) + b1, 1.0); // [B, 1, E]
        let w2 = self
            .hyper_w2_out
            .forward(relu(self.hyper_w2.forward(s.clone())))
            .abs()
            .reshape([b, e, 1]);
        let b2 = self
            .hyper_b2_out
            .forward(relu(self.hyper_b2.forward(s)))
            .reshape([b, 1, 1]);
        (hidden.matmul(w2) + b2).reshape([b])
    }
}

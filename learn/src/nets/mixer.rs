//! The Transformer mixer (paper eqs. 22-25).
//!
//! Tokens [h_1..h_N (the agents' hidden states), w_b1, w_W2, w_b2 (recurrent hyper
//! tokens, zero at the start, fed back at the next decision point), E_s s_1..E_s s_I].
//! W1 = |outputs at the agent tokens| (N x d), b1 = output at w_b1, W2 = |output at
//! w_W2|, b2 = ReLU(linear(output at w_b2)); Q_tot = ELU(Q W1 + b1) W2 + b2, monotone
//! in every Q_i because W1 and W2 are non-negative and ELU is increasing.

use super::{elu, tokenwise, Encoder};
use crate::config::NetworkConfig;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;

/// Number of recurrent hyper tokens.
pub const HYPER_TOKENS: usize = 3;

#[derive(Module, Debug)]
pub struct TransformerMixer {
    /// E_s: one global-state row to one token.
    pub state_embed: Linear,
    pub encoder: Encoder,
    /// The linear layer of b2.
    pub b2_head: Linear,
}

impl TransformerMixer {
    pub fn new(cfg: &NetworkConfig, state_features: usize, device: &Device) -> Self {
        TransformerMixer {
            state_embed: LinearConfig::new(state_features, cfg.d).init(device),
            encoder: Encoder::new(cfg, device),
            b2_head: LinearConfig::new(cfg.d, 1).init(device),
        }
    }

    /// Mixes a batch of B joint samples: `q` [B, N] (each agent's Q of its action),
    /// `h` [B, N, d], `hyper` [B, 3, d], `state` [B, I, s]. Returns Q_tot [B] and the
    /// hyper tokens for the next decision point [B, 3, d].
    pub fn forward(
        &self,
        q: Tensor<2>,
        h: Tensor<3>,
        hyper: Tensor<3>,
        state: Tensor<3>,
    ) -> (Tensor<1>, Tensor<3>) {
        let [b, n] = q.dims();
        let tokens = Tensor::cat(vec![h, hyper, tokenwise(&self.state_embed, state)], 1);
        // The state tokens' outputs are not read: the last block computes the agent
        // and hyper tokens only.
        let out = self.encoder.forward(tokens, None, n + HYPER_TOKENS);
        let w1 = out.clone().narrow(1, 0, n).abs(); // [B, N, d]
        let b1 = out.clone().narrow(1, n, 1); // [B, 1, d]
        let w2 = out.clone().narrow(1, n + 1, 1).abs(); // [B, 1, d]
        let b2 = relu(tokenwise(&self.b2_head, out.clone().narrow(1, n + 2, 1))); // [B, 1, 1]
        let hidden = elu(q.unsqueeze_dim::<3>(1).matmul(w1) + b1, 1.0); // [B, 1, d]
        let q_tot = (hidden * w2).sum_dim(2) + b2; // [B, 1, 1]
        let next_hyper = out.narrow(1, n, HYPER_TOKENS);
        (q_tot.reshape([b]), next_hyper)
    }
}

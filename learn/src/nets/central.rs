//! The central network of FC-HMARL (learning.md's `central` mixer): one network on the
//! global state that outputs every blue agent's Q and acts for all of them. The global
//! state's rows (blue first) go through the shared embedding E_s and n_l encoder blocks;
//! the output at blue robot i's token, through W_u, is agent i's Q. Not recurrent: the
//! global state is the whole game. The explained pass also gives each agent token's
//! attention over the state tokens in the last block.

use super::{tokenwise, Encoder};
use crate::config::NetworkConfig;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;

#[derive(Module, Debug)]
pub struct CentralNet {
    pub state_embed: Linear,
    pub encoder: Encoder,
    pub q_head: Linear,
    /// Blue agents N: the first N state rows.
    pub n: usize,
}

impl CentralNet {
    pub fn new(
        cfg: &NetworkConfig,
        n: usize,
        state_features: usize,
        n_actions: usize,
        device: &Device,
    ) -> Self {
        CentralNet {
            state_embed: LinearConfig::new(state_features, cfg.d).init(device),
            encoder: Encoder::new(cfg, device),
            q_head: LinearConfig::new(cfg.d, n_actions).init(device),
            n,
        }
    }

    /// Every agent's Q [B, N, actions] from B global states [B, I, s].
    pub fn forward(&self, state: Tensor<3>) -> Tensor<3> {
        let out = self
            .encoder
            .forward(tokenwise(&self.state_embed, state), None, self.n);
        tokenwise(&self.q_head, out)
    }

    /// [`CentralNet::forward`] (the same operations, so bit for bit the same Q), and each
    /// agent token's attention weights over the I state tokens (every robot, blue
    /// first) in the last block, averaged over heads: [B, N, I], each row summing to 1.
    pub fn forward_explained(&self, state: Tensor<3>) -> (Tensor<3>, Tensor<3>) {
        let (out, weights) =
            self.encoder
                .forward_with_attention(tokenwise(&self.state_embed, state), None, self.n);
        let [b, _heads, n, t] = weights.dims();
        let attention = weights.mean_dim(1).reshape([b, n, t]);
        (tokenwise(&self.q_head, out), attention)
    }
}

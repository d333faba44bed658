//! The Transformer actor, shared by all blue agents (paper eqs. 18-20).
//!
//! Tokens [h_{k-1}, E z_1, ..., E z_I]: the recurrent hidden token, then one token per
//! observation row through the shared embedding E (so the layer does not depend on N).
//! Rows the agent does not see are masked out of the attention; the output at token 0
//! is the new hidden state h_k, and Q(tau, .) = h_k W_u. The explained pass also gives
//! token 0's attention over all tokens in the last block (what the new h_k attended to).
//!
//! With targeted macro-actions (eq. 21), the Q of "chase or support the robot of row r"
//! is read from row r's output token through a second head W_t, so one weight vector
//! scores every entity whatever N is; the Q vector is the four macro-actions' followed
//! by one entry per row (masked to the rows the agent may target).

use super::{tokenwise, Encoder};
use crate::config::NetworkConfig;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;

/// Observation features that flag a seen row (is_self, is_ally, is_enemy).
pub const FLAG_FEATURES: std::ops::Range<usize> = 5..8;

#[derive(Module, Debug)]
pub struct TransformerActor {
    /// E: one observation row to one token.
    pub embed: Linear,
    pub encoder: Encoder,
    /// W_u: hidden state to one Q per action (macro-action or primitive command).
    pub q_head: Linear,
    /// W_t (targeted macro-actions only): a row's output token to the Q of targeting
    /// that row's robot.
    pub target_head: Option<Linear>,
}

impl TransformerActor {
    /// `n_actions` Q from token 0; with `targeted`, one more per observation row.
    pub fn new(
        cfg: &NetworkConfig,
        n_features: usize,
        n_actions: usize,
        targeted: bool,
        device: &Device,
    ) -> Self {
        TransformerActor {
            embed: LinearConfig::new(n_features, cfg.d).init(device),
            encoder: Encoder::new(cfg, device),
            q_head: LinearConfig::new(cfg.d, n_actions).init(device),
            target_head: targeted.then(|| LinearConfig::new(cfg.d, 1).init(device)),
        }
    }

    /// Tokens the last block computes: token 0, or every token when targeting.
    fn keep(&self, tokens: usize) -> usize {
        if self.target_head.is_some() {
            tokens
        } else {
            1
        }
    }

    /// The new hidden state (token 0 of `out` [B, keep, d]) and the Q-values: W_u h,
    /// then, when targeting, W_t of each row's token.
    fn heads(&self, out: Tensor<3>) -> (Tensor<2>, Tensor<2>) {
        let [b, keep, _] = out.dims();
        let h_new = out.clone().narrow(1, 0, 1).squeeze_dim::<2>(1);
        let q = self.q_head.forward(h_new.clone());
        let q = match &self.target_head {
            Some(head) => {
                let rows = tokenwise(head, out.narrow(1, 1, keep - 1)).reshape([b, keep - 1]);
                Tensor::cat(vec![q, rows], 1)
            }
            None => q,
        };
        (h_new, q)
    }

    /// One decision step for a batch of B agent-samples: `h` [B, d], `obs` [B, I, n_f].
    /// Returns the new hidden state [B, d] and the Q-values [B, actions].
    pub fn forward(&self, h: Tensor<2>, obs: Tensor<3>) -> (Tensor<2>, Tensor<2>) {
        let (tokens, pad) = self.tokens(h, obs);
        // Without targeting only token 0 is read, so the last block computes only it.
        let keep = self.keep(tokens.dims()[1]);
        self.heads(self.encoder.forward(tokens, Some(pad), keep))
    }

    /// [`TransformerActor::forward`] (the same operations, so bit for bit the same h and
    /// Q), and token 0's attention weights over the 1 + I tokens [B, 1 + I] in the last
    /// block, averaged over heads: column 0 is the hidden-state token itself, column
    /// 1 + r observation row r; unseen rows get exactly 0, and each row sums to 1.
    pub fn forward_explained(
        &self,
        h: Tensor<2>,
        obs: Tensor<3>,
    ) -> (Tensor<2>, Tensor<2>, Tensor<2>) {
        let (tokens, pad) = self.tokens(h, obs);
        let keep = self.keep(tokens.dims()[1]);
        let (out, weights) = self.encoder.forward_with_attention(tokens, Some(pad), keep);
        let (h_new, q) = self.heads(out);
        let [b, _heads, _, t] = weights.dims();
        let attention = weights.narrow(2, 0, 1).mean_dim(1).reshape([b, t]);
        (h_new, q, attention)
    }

    /// The tokens [h, E z_1, ..., E z_I] [B, 1 + I, d] and their padding mask [B, 1 + I].
    fn tokens(&self, h: Tensor<2>, obs: Tensor<3>) -> (Tensor<3>, Tensor<2, Bool>) {
        let [b, _rows, _] = obs.dims();
        // A row is seen when one of its flags is set; unseen rows are all zero.
        let flags = obs
            .clone()
            .narrow(2, FLAG_FEATURES.start, FLAG_FEATURES.len())
            .sum_dim(2);
        let unseen = flags.squeeze_dim::<2>(2).lower_equal_elem(0.0);
        let hidden_pad =
            Tensor::<2, Bool>::from_data(TensorData::new(vec![false; b], [b, 1]), &obs.device());
        let pad = Tensor::cat(vec![hidden_pad, unseen], 1);
        let tokens = Tensor::cat(
            vec![h.unsqueeze_dim::<3>(1), tokenwise(&self.embed, obs)],
            1,
        );
        (tokens, pad)
    }
}

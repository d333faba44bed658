//! The encoder blocks both networks use: n_l post-norm blocks of multi-head
//! self-attention and a ReLU feed-forward, no dropout (acting and training see the
//! same network).
//!
//! The block is burn 0.22.1's `TransformerEncoderLayer` (post-norm, `norm_first =
//! false`) with the same parameters, written here for one exact saving: the caller
//! says how many leading tokens it reads (`keep`), and the last block computes only
//! those. The actor reads token 0 of 2N + 1, so its last block projects keys and
//! values for every token but queries, the attention output, the feed-forward and the
//! norms for one; the mixer reads its N agent and 3 hyper tokens. Every earlier block
//! is computed in full, since each of its outputs feeds the next block's keys and
//! values. `learn/tests/nets.rs` checks the result against burn's own encoder.
//! [`Encoder::forward_with_attention`] also returns the last block's attention weights
//! (the softmax it computes anyway), from the same operations as [`Encoder::forward`],
//! so an explained forward pass gives bit for bit the same outputs.

use crate::config::NetworkConfig;
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{relu, softmax};

/// The score given to masked keys before the softmax: minus infinity, so their
/// weight is exactly 0. burn's encoder uses its `min_float`, -1e4, whose weight
/// underflows to exactly 0 in f32 as well; but while the softmax ran on glibc's
/// `expf`, every such score took its slow underflow path, which sets `errno` (5-7 %
/// of a V12 train step, docs/benchmarks.md, commit 2a4a075). The softmax now runs on
/// vendor/burn-flex's SIMD exp, which gives 0 for both. Token 0 (the hidden state)
/// is never masked, so the row maximum stays finite.
const MASKED_SCORE: f32 = f32::NEG_INFINITY;

/// `linear` applied to every token of `x` [B, T, i] as one [B T, i] x [i, o] matmul.
///
/// burn 0.22.1's `Linear` keeps a 3-D input batched (one small gemm of T rows per
/// sample) unless merging the batches makes the output "closer to square", which a
/// tall [B T, o] output never is; gemm's AVX-512 kernel computes 64-row tiles, so T =
/// 25 rows per call wastes most of each tile. Flattening gives one tall gemm, and
/// burn's backward of a 2-D linear is 2-D as well.
pub fn tokenwise(linear: &Linear, x: Tensor<3>) -> Tensor<3> {
    let [b, t, i] = x.dims();
    let y = linear.forward(x.reshape([b * t, i]));
    let o = y.dims()[1];
    y.reshape([b, t, o])
}

#[derive(Module, Debug)]
pub struct Encoder {
    pub blocks: Vec<Block>,
}

/// One post-norm block: x = norm_1(x + attention(x)); x = norm_2(x + ff(x)).
/// Fields are declared in burn's order (query, key, value, output, feed-forward,
/// norms), so they are initialised in the same order.
#[derive(Module, Debug)]
pub struct Block {
    pub query: Linear,
    pub key: Linear,
    pub value: Linear,
    pub output: Linear,
    pub ff_inner: Linear,
    pub ff_outer: Linear,
    pub norm_1: LayerNorm,
    pub norm_2: LayerNorm,
    pub heads: usize,
}

impl Encoder {
    pub fn new(cfg: &NetworkConfig, device: &Device) -> Self {
        let linear = |i, o| LinearConfig::new(i, o).init(device);
        let blocks = (0..cfg.blocks)
            .map(|_| Block {
                query: linear(cfg.d, cfg.d),
                key: linear(cfg.d, cfg.d),
                value: linear(cfg.d, cfg.d),
                output: linear(cfg.d, cfg.d),
                ff_inner: linear(cfg.d, cfg.ff),
                ff_outer: linear(cfg.ff, cfg.d),
                norm_1: LayerNormConfig::new(cfg.d).init(device),
                norm_2: LayerNormConfig::new(cfg.d).init(device),
                heads: cfg.heads,
            })
            .collect();
        Encoder { blocks }
    }

    /// `tokens` [B, T, d]; `pad` [B, T], true where a token may not be attended to.
    /// Returns the outputs of the first `keep` tokens, [B, keep, d].
    pub fn forward(
        &self,
        tokens: Tensor<3>,
        pad: Option<Tensor<2, Bool>>,
        keep: usize,
    ) -> Tensor<3> {
        self.run(tokens, pad, keep, false).0
    }

    /// [`Encoder::forward`], and the last block's attention weights [B, heads, keep, T]
    /// (after the softmax: each query's weights over all T tokens sum to 1, padded
    /// tokens get exactly 0). Panics for an encoder without blocks (`network.blocks`
    /// is at least 1).
    pub fn forward_with_attention(
        &self,
        tokens: Tensor<3>,
        pad: Option<Tensor<2, Bool>>,
        keep: usize,
    ) -> (Tensor<3>, Tensor<4>) {
        let (x, weights) = self.run(tokens, pad, keep, true);
        (x, weights.expect("an encoder with blocks has attention"))
    }

    /// Both passes: `explain` keeps the last block's attention weights.
    fn run(
        &self,
        tokens: Tensor<3>,
        pad: Option<Tensor<2, Bool>>,
        keep: usize,
        explain: bool,
    ) -> (Tensor<3>, Option<Tensor<4>>) {
        let [b, t, _] = tokens.dims();
        assert!(keep >= 1 && keep <= t, "keep {keep} of {t} tokens");
        let pad = pad.map(|p| p.reshape([b, 1, 1, t]));
        let last = self.blocks.len().saturating_sub(1);
        let mut x = tokens;
        let mut weights = None;
        for (i, block) in self.blocks.iter().enumerate() {
            let queries = if i == last { keep } else { t };
            let (y, w) = block.forward(x, pad.clone(), queries, explain && i == last);
            x = y;
            weights = w;
        }
        if self.blocks.is_empty() {
            x = x.narrow(1, 0, keep);
        }
        (x, weights)
    }
}

impl Block {
    /// Attends the first `queries` tokens of `x` [B, T, d] over all T; returns [B, queries, d],
    /// and with `keep_weights` the attention weights [B, heads, queries, T] as well.
    fn forward(
        &self,
        x: Tensor<3>,
        pad: Option<Tensor<4, Bool>>,
        queries: usize,
        keep_weights: bool,
    ) -> (Tensor<3>, Option<Tensor<4>>) {
        let [b, t, d] = x.dims();
        let (heads, d_k) = (self.heads, d / self.heads);
        let x_q = if queries < t {
            x.clone().narrow(1, 0, queries)
        } else {
            x.clone()
        };
        let split = |y: Tensor<3>, len| y.reshape([b, len, heads, d_k]).swap_dims(1, 2);
        // The 1/sqrt(d_k) scale goes on the queries, the smaller tensor.
        let q = split(
            tokenwise(&self.query, x_q.clone()).mul_scalar(1.0 / (d_k as f32).sqrt()),
            queries,
        );
        let k = split(tokenwise(&self.key, x.clone()), t);
        let v = split(tokenwise(&self.value, x), t);
        let mut scores = q.matmul(k.swap_dims(2, 3)); // [B, heads, queries, T]
        if let Some(pad) = pad {
            scores = scores.mask_fill(pad, MASKED_SCORE);
        }
        let weights = softmax(scores, 3);
        let kept = keep_weights.then(|| weights.clone());
        let context = weights.matmul(v).swap_dims(1, 2).reshape([b, queries, d]);
        let x = self.norm_1.forward(x_q + tokenwise(&self.output, context));
        let ff = tokenwise(&self.ff_outer, relu(tokenwise(&self.ff_inner, x.clone())));
        (self.norm_2.forward(x + ff), kept)
    }
}

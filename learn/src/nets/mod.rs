//! The networks of `ours`: the Transformer actor and the Transformer mixer, laid out so
//! that all agents and samples of a step go through each layer as one batched matmul.

pub mod actor;
pub mod mixer;

use crate::config::NetworkConfig;
use burn::nn::activation::ActivationConfig;
use burn::nn::transformer::{TransformerEncoder, TransformerEncoderConfig};
use burn::prelude::*;

/// The encoder blocks both networks use: n_l post-norm blocks of multi-head
/// self-attention and a ReLU feed-forward, no dropout (acting and training see the
/// same network).
pub fn encoder(cfg: &NetworkConfig, device: &Device) -> TransformerEncoder {
    TransformerEncoderConfig::new(cfg.d, cfg.ff, cfg.heads, cfg.blocks)
        .with_dropout(0.0)
        .with_activation(ActivationConfig::Relu)
        .init(device)
}

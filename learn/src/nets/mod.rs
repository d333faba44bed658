//! The networks of `ours`: the Transformer actor and the Transformer mixer, laid out so
//! that all agents and samples of a step go through each layer as one batched matmul.

pub mod actor;
pub mod encoder;
pub mod mixer;

pub use encoder::{tokenwise, Encoder};

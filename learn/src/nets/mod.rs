//! The networks of every method, laid out so that all agents and samples of a step go
//! through each layer as one batched matmul. A method's networks are an actor (the
//! Transformer actor, the MLP-GRU actor, or the central network that acts for all
//! agents) and an optional mixer (the Transformer mixer or QMIX's hypernetworks; none
//! for independent learners and for the central network, whose Q_tot is a sum).

pub mod actor;
pub mod central;
pub mod encoder;
pub mod mixer;
pub mod mlp_gru;
pub mod qmix;

pub use encoder::{tokenwise, Encoder};

use crate::config::{Actor, LearnConfig, Mixer};
use actor::TransformerActor;
use burn::prelude::*;
use central::CentralNet;
use mixer::TransformerMixer;
use mlp_gru::MlpGruActor;
use qmix::QmixMixer;
use serde::{Deserialize, Serialize};

/// The shapes a run's networks are built for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dims {
    /// Blue agents N.
    pub n: usize,
    /// Observation rows I and features n_f per row.
    pub obs_rows: usize,
    pub obs_features: usize,
    /// Global-state rows and features per row.
    pub state_rows: usize,
    pub state_features: usize,
    /// Actions per agent: the 4 macro-actions (then, when `targeted`, one per
    /// observation row: chase or support that row's robot), or the primitive commands.
    pub actions: usize,
    /// Targeted macro-actions (the game's `macro_actions.targeted`): the Transformer
    /// actor reads the Q of "target row r" from row r's output token (eq. 21).
    /// Absent in checkpoints written before it existed: false.
    #[serde(default)]
    pub targeted: bool,
}

/// The per-agent network of a method (or the central one). One exists per run, so
/// the variants' different sizes cost nothing.
#[derive(Module, Debug)]
#[allow(clippy::large_enum_variant)]
pub enum ActorNet {
    Transformer(TransformerActor),
    MlpGru(MlpGruActor),
    Central(CentralNet),
}

impl ActorNet {
    pub fn new(cfg: &LearnConfig, dims: &Dims, device: &Device) -> Self {
        let net = &cfg.network;
        match cfg.method.actor {
            Actor::Transformer => ActorNet::Transformer(TransformerActor::new(
                net,
                dims.obs_features,
                dims.actions - if dims.targeted { dims.obs_rows } else { 0 },
                dims.targeted,
                device,
            )),
            Actor::MlpGru => ActorNet::MlpGru(MlpGruActor::new(
                net.d,
                dims.obs_rows,
                dims.obs_features,
                dims.actions,
                device,
            )),
            Actor::None => ActorNet::Central(CentralNet::new(
                net,
                dims.n,
                dims.state_features,
                dims.actions,
                device,
            )),
        }
    }

    /// One decision step of a per-agent actor for B agent-samples: `h` [B, d], `obs`
    /// [B, I, n_f] to the new hidden state [B, d] and Q-values [B, actions]. None for
    /// the central network, which reads the global state instead ([`ActorNet::central`]).
    pub fn step(&self, h: Tensor<2>, obs: Tensor<3>) -> Option<(Tensor<2>, Tensor<2>)> {
        match self {
            ActorNet::Transformer(a) => Some(a.forward(h, obs)),
            ActorNet::MlpGru(a) => Some(a.forward(h, obs)),
            ActorNet::Central(_) => None,
        }
    }

    /// [`ActorNet::step`], and the Transformer actor's attention of token 0 over its
    /// 1 + I tokens [B, 1 + I] (None for the MLP-GRU actor, which has no attention),
    /// with bit for bit the same hidden state and Q-values.
    #[allow(clippy::type_complexity)]
    pub fn step_explained(
        &self,
        h: Tensor<2>,
        obs: Tensor<3>,
    ) -> Option<(Tensor<2>, Tensor<2>, Option<Tensor<2>>)> {
        match self {
            ActorNet::Transformer(a) => {
                let (h_new, q, attention) = a.forward_explained(h, obs);
                Some((h_new, q, Some(attention)))
            }
            ActorNet::MlpGru(a) => {
                let (h_new, q) = a.forward(h, obs);
                Some((h_new, q, None))
            }
            ActorNet::Central(_) => None,
        }
    }

    /// The central network, if this is one.
    pub fn central(&self) -> Option<&CentralNet> {
        match self {
            ActorNet::Central(c) => Some(c),
            _ => None,
        }
    }
}

/// A learned mixer.
#[derive(Module, Debug)]
#[allow(clippy::large_enum_variant)]
pub enum MixerNet {
    Transformer(TransformerMixer),
    Qmix(QmixMixer),
}

impl MixerNet {
    /// The learned mixer of a method; None for `none` and `central`.
    pub fn new(cfg: &LearnConfig, dims: &Dims, device: &Device) -> Option<Self> {
        let net = &cfg.network;
        match cfg.method.mixer {
            Mixer::Transformer => Some(MixerNet::Transformer(TransformerMixer::new(
                net,
                dims.state_features,
                device,
            ))),
            Mixer::Qmix => Some(MixerNet::Qmix(QmixMixer::new(
                dims.n,
                dims.state_rows * dims.state_features,
                net.qmix_embed,
                net.hypernet,
                device,
            ))),
            Mixer::None | Mixer::Central => None,
        }
    }
}

/// ELU, x for x > 0 and alpha (e^x - 1) otherwise, written so that its gradient stays
/// finite. burn's `elu` takes e^x of every element and masks the positive ones away:
/// above x = 88.7 e^x overflows to inf in f32, and the backward pass multiplies the
/// masked branch's zero gradient by it, 0 * inf = NaN, which one optimiser step spreads
/// to every weight. Here the exponential only sees min(x, 0).
pub fn elu<const D: usize>(x: Tensor<D>, alpha: f64) -> Tensor<D> {
    let negative = x
        .clone()
        .clamp_max(0.0)
        .exp()
        .sub_scalar(1.0)
        .mul_scalar(alpha);
    x.clamp_min(0.0) + negative
}

//! MADDPG's networks for the low level. The actor mu(o_i) is shared by every robot:
//! the primitive observation through two ReLU layers to a tanh unit action (v, omega)
//! in [-1, 1]^2, mapped to the command bounds by `lowlevel::command_from_unit`. The
//! critic Q_i(o, a) is centralised: it reads every robot's observation and action,
//! agent i's first, then the others in index order, so one critic serves all agents.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{relu, tanh};

#[derive(Module, Debug)]
pub struct PilotActor {
    pub l1: Linear,
    pub l2: Linear,
    pub out: Linear,
}

impl PilotActor {
    pub fn new(features: usize, hidden: usize, device: &Device) -> Self {
        let linear = |i, o| LinearConfig::new(i, o).init(device);
        PilotActor {
            l1: linear(features, hidden),
            l2: linear(hidden, hidden),
            out: linear(hidden, 2),
        }
    }

    /// Pre-tanh outputs [B, 2] of observations [B, features].
    pub fn pre_action(&self, obs: Tensor<2>) -> Tensor<2> {
        let x = relu(self.l1.forward(obs));
        let x = relu(self.l2.forward(x));
        self.out.forward(x)
    }

    /// Unit actions [B, 2] in [-1, 1].
    pub fn forward(&self, obs: Tensor<2>) -> Tensor<2> {
        tanh(self.pre_action(obs))
    }
}

#[derive(Module, Debug)]
pub struct Critic {
    pub l1: Linear,
    pub l2: Linear,
    pub out: Linear,
}

impl Critic {
    /// A critic of `robots` agents with `features` observation values each.
    pub fn new(robots: usize, features: usize, hidden: usize, device: &Device) -> Self {
        let linear = |i, o| LinearConfig::new(i, o).init(device);
        Critic {
            l1: linear(robots * (features + 2), hidden),
            l2: linear(hidden, hidden),
            out: linear(hidden, 1),
        }
    }

    /// Q [B, 1] of joint observations [B, robots x features] (agent i first) and joint
    /// actions [B, robots x 2] (agent i first).
    pub fn forward(&self, obs: Tensor<2>, actions: Tensor<2>) -> Tensor<2> {
        let x = Tensor::cat(vec![obs, actions], 1);
        let x = relu(self.l1.forward(x));
        let x = relu(self.l2.forward(x));
        self.out.forward(x)
    }
}

/// Both networks, as one module for the checkpoint.
#[derive(Module, Debug)]
pub struct Maddpg {
    pub actor: PilotActor,
    pub critic: Critic,
}

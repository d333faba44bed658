//! The generic learner: online and target networks, Adam with global-norm clipping,
//! and one QMIX train step over a batch of ESS sequences.
//!
//! The train step, in order:
//! 1. Unroll the actor over the T + 1 decision points of each sequence, all B x N
//!    agent-samples of a point in one batched pass. An agent's hidden input advances
//!    only at its own decisions, so agents that did not decide recompute exactly the
//!    Q of their last decision (they enter the mixer with their held action).
//! 2. Unroll the mixer over the points (recurrent hyper tokens, zero at the start of a
//!    sampled sequence) to get Q_tot of the taken joint macro-action.
//! 3. Double-Q targets: y = R + gamma^tau (1 - done) Q_tot'(next point), the next
//!    actions chosen by the online actor among the avail actions (held actions for
//!    agents that do not decide there), valued by the target networks.
//! 4. Loss = mean TD error^2 of Q_tot + w x mean per-agent TD error^2 (eqs. 14-17).

use crate::buffer::Batch;
use crate::config::{LearnConfig, TargetUpdate};
use crate::nets::actor::TransformerActor;
use crate::nets::mixer::{TransformerMixer, HYPER_TOKENS};
use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use std::collections::HashMap;
use swarm_sim::N_MACRO;

/// Both networks of a method, as one module (one optimiser, one checkpoint).
#[derive(Module, Debug)]
pub struct Nets {
    pub actor: TransformerActor,
    pub mixer: TransformerMixer,
}

impl Nets {
    pub fn new(
        cfg: &LearnConfig,
        obs_features: usize,
        state_features: usize,
        device: &Device,
    ) -> Self {
        Nets {
            actor: TransformerActor::new(&cfg.network, obs_features, device),
            mixer: TransformerMixer::new(&cfg.network, state_features, device),
        }
    }
}

/// What a train step reports.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrainStats {
    pub loss: f32,
    pub td_loss: f32,
    pub agent_loss: f32,
    pub grad_norm: f32,
}

pub struct Learner {
    pub cfg: LearnConfig,
    pub nets: Nets,
    pub target: Nets,
    pub optim: ModuleOptimizer,
    pub device: Device,
    /// Gradient updates so far.
    pub updates: u64,
}

fn floats<const D: usize>(data: &[f32], shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(data.to_vec(), shape), device)
}

fn bools<const D: usize>(data: &[bool], shape: [usize; D], device: &Device) -> Tensor<D, Bool> {
    Tensor::from_data(TensorData::new(data.to_vec(), shape), device)
}

fn ints<const D: usize>(data: &[i64], shape: [usize; D], device: &Device) -> Tensor<D, Int> {
    Tensor::from_data(TensorData::new(data.to_vec(), shape), device)
}

/// burn's seed is global to the backend: initialising two networks at once from two
/// threads would interleave their draws. Seeding and initialisation hold this lock.
static INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());

impl Learner {
    /// A learner on `device` (gradients are enabled on it here), its networks
    /// initialised from `seed`.
    pub fn new(
        cfg: LearnConfig,
        obs_features: usize,
        state_features: usize,
        device: &Device,
        seed: u64,
    ) -> Self {
        let device = device.clone().autodiff();
        let nets = {
            let _guard = INIT.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
            device.seed(seed);
            // Materialise the lazily initialised parameters before cloning: clones share
            // the lazy state, and `no_grad` on an uninitialised clone would initialise the
            // online network without gradients too.
            Nets::new(&cfg, obs_features, state_features, &device).train()
        };
        let target = nets.clone().no_grad();
        let optim = AdamConfig::new().init();
        Learner {
            cfg,
            nets,
            target,
            optim,
            device,
            updates: 0,
        }
    }

    /// Number of trainable parameters (actor and mixer).
    pub fn params(&self) -> usize {
        self.nets.num_params()
    }

    /// One gradient update on a batch.
    pub fn train_step(&mut self, batch: &Batch) -> TrainStats {
        let (loss, stats) = self.loss(batch);
        let mut grads = GradientsParams::from_grads(loss.backward(), &self.nets);
        let grad_norm = clip_global_norm(&self.nets, &mut grads, self.cfg.train.grad_clip);
        self.nets = self.optim.step(self.cfg.train.lr, self.nets.clone(), grads);
        self.updates += 1;
        self.update_target();
        TrainStats { grad_norm, ..stats }
    }

    fn update_target(&mut self) {
        let t = &self.cfg.train;
        match t.target_update {
            TargetUpdate::Soft => {
                let online = collect_params(&self.nets);
                let mut mapper = SoftUpdate {
                    online,
                    tau: t.target_tau,
                };
                self.target = self.target.clone().map(&mut mapper).no_grad();
            }
            TargetUpdate::Hard => {
                if self.updates.is_multiple_of(t.target_hard_every) {
                    self.target = self.nets.clone().no_grad();
                }
            }
        }
    }

    /// The loss of a batch and its parts.
    pub fn loss(&self, batch: &Batch) -> (Tensor<1>, TrainStats) {
        let dev = &self.device;
        let (b, t, n, d) = (batch.b, batch.t, batch.n, batch.d);
        let steps = t + 1;
        let rows = batch.obs_len / self.obs_features();
        let nf = self.obs_features();
        let srows = batch.state_len / self.state_features();
        let sf = self.state_features();
        let obs = floats(&batch.obs, [b, steps, n, rows, nf], dev);
        let state = floats(&batch.state, [b, steps, srows, sf], dev);
        let decided = bools(&batch.decided, [b, steps, n], dev);
        let alive = floats(
            &batch
                .alive
                .iter()
                .map(|a| f32::from(u8::from(*a)))
                .collect::<Vec<_>>(),
            [b, steps, n],
            dev,
        );
        let actions = ints(&batch.actions, [b, steps, n], dev);
        let avail = bools(&batch.avail, [b, steps, n, N_MACRO], dev);
        let h0 = floats(&batch.h_in, [b * n, d], dev);

        // 1. Actor unrolls (online and target) over all points.
        let unroll = |actor: &TransformerActor| {
            let mut h_in = h0.clone();
            let mut h_out: Option<Tensor<2>> = None;
            let mut qs = Vec::with_capacity(steps);
            let mut hs = Vec::with_capacity(steps);
            for k in 0..steps {
                if let Some(h_cur) = h_out.take() {
                    let dec = decided
                        .clone()
                        .narrow(1, k, 1)
                        .reshape([b * n, 1])
                        .expand([b * n, d]);
                    h_in = h_in.mask_where(dec, h_cur);
                }
                let o = obs.clone().narrow(1, k, 1).reshape([b * n, rows, nf]);
                let (h_new, q) = actor.forward(h_in.clone(), o);
                qs.push(q.reshape([b, 1, n, N_MACRO]));
                hs.push(h_new.clone().reshape([b, 1, n, d]));
                h_out = Some(h_new);
            }
            (Tensor::cat(qs, 1), Tensor::cat(hs, 1)) // [b, steps, n, 4], [b, steps, n, d]
        };
        let (q_all, h_all) = unroll(&self.nets.actor);
        let (tq_all, th_all) = unroll(&self.target.actor);
        let tq_all = tq_all.detach();
        let th_all = th_all.detach();

        // Q of the taken (or held) macro-actions, zero for dead agents.
        let q_taken = q_all
            .clone()
            .gather(3, actions.clone().unsqueeze_dim::<4>(3))
            .squeeze_dim::<3>(3)
            * alive.clone();

        // 3. Next actions: online argmax among avail for agents deciding there, held
        //    actions otherwise; valued by the target actor.
        let masked = q_all
            .clone()
            .detach()
            .mask_fill(avail.clone().bool_not(), -1e9);
        let greedy = masked.argmax(3).squeeze_dim::<3>(3);
        let next_actions = actions.clone().mask_where(decided.clone(), greedy);
        let tq_next = tq_all
            .clone()
            .gather(3, next_actions.unsqueeze_dim::<4>(3))
            .squeeze_dim::<3>(3)
            * alive.clone();

        // 2. Mixer unrolls.
        let mix = |mixer: &TransformerMixer, q: Tensor<3>, h: Tensor<4>| {
            let mut hyper = Tensor::<3>::zeros([b, HYPER_TOKENS, self.cfg.network.d], dev);
            let mut totals = Vec::with_capacity(steps);
            for k in 0..steps {
                let (q_tot, next) = mixer.forward(
                    q.clone().narrow(1, k, 1).reshape([b, n]),
                    h.clone().narrow(1, k, 1).reshape([b, n, d]),
                    hyper,
                    state.clone().narrow(1, k, 1).reshape([b, srows, sf]),
                );
                totals.push(q_tot.reshape([b, 1]));
                hyper = next;
            }
            Tensor::cat(totals, 1) // [b, steps]
        };
        let q_tot = mix(&self.nets.mixer, q_taken.clone(), h_all);
        let tq_tot = mix(&self.target.mixer, tq_next.clone(), th_all).detach();

        // Targets over the first T points.
        let tr = &self.cfg.train;
        let reward = floats(&batch.reward, [b, steps], dev).narrow(1, 0, t) * tr.reward_scale;
        let tau = floats(&batch.tau, [b, steps], dev).narrow(1, 0, t);
        let discount = if tr.gamma_tau {
            (tau * tr.gamma.ln()).exp()
        } else {
            Tensor::ones([b, t], dev) * tr.gamma
        };
        let not_done = bools(&batch.terminal, [b, steps], dev)
            .narrow(1, 0, t)
            .bool_not()
            .float();
        let valid = bools(&batch.valid, [b, steps], dev).narrow(1, 0, t).float();
        let cont = discount * not_done; // gamma^tau (1 - done), [b, t]
        let lambda = tr.td_lambda;
        let y = lambda_targets(reward.clone(), cont.clone(), tq_tot, lambda).detach();
        let td = (q_tot.narrow(1, 0, t) - y) * valid.clone();
        let count = valid.clone().sum().clamp_min(1.0);
        let td_loss = td.powi_scalar(2).sum() / count;

        // 4. Per-agent loss for the agents that decided.
        let dec_t = decided.narrow(1, 0, t).float() * valid.unsqueeze_dim::<3>(2);
        let per_agent = |x: Tensor<2>| x.unsqueeze_dim::<3>(2).expand([b, t, n]);
        let y_i = lambda_targets(per_agent(reward), per_agent(cont), tq_next, lambda).detach();
        let td_i = (q_taken.narrow(1, 0, t) - y_i) * dec_t.clone();
        let agent_loss = td_i.powi_scalar(2).sum() / dec_t.sum().clamp_min(1.0);
        let loss = td_loss.clone() + agent_loss.clone() * tr.agent_loss_weight;
        let scalar = |x: &Tensor<1>| {
            x.clone()
                .into_data()
                .try_to_vec::<f32>()
                .map(|v| v[0])
                .unwrap_or(f32::NAN)
        };
        let stats = TrainStats {
            loss: scalar(&loss),
            td_loss: scalar(&td_loss),
            agent_loss: scalar(&agent_loss),
            grad_norm: 0.0,
        };
        (loss, stats)
    }

    fn obs_features(&self) -> usize {
        self.nets.actor.embed.weight.dims()[0]
    }

    fn state_features(&self) -> usize {
        self.nets.mixer.state_embed.weight.dims()[0]
    }
}

/// Targets over a sequence of T points, from the rewards R_k and continuations
/// c_k = gamma^tau_k (1 - done_k) of points 0..T and the target values Q'_k of points
/// 0..=T (dim 1): G_k = R_k + c_k ((1 - lambda) Q'_{k+1} + lambda G_{k+1}), G_T = Q'_T.
/// lambda = 0 gives the one-step targets y_k = R_k + c_k Q'_{k+1}; a done point cuts
/// the sum there, so the padding after an episode's end never reaches a target.
fn lambda_targets<const D: usize>(
    reward: Tensor<D>,
    cont: Tensor<D>,
    next_q: Tensor<D>,
    lambda: f32,
) -> Tensor<D> {
    let t = reward.dims()[1];
    if lambda == 0.0 {
        return reward + cont * next_q.narrow(1, 1, t);
    }
    let mut g = next_q.clone().narrow(1, t, 1);
    let mut out = Vec::with_capacity(t);
    for k in (0..t).rev() {
        let q = next_q.clone().narrow(1, k + 1, 1);
        g = reward.clone().narrow(1, k, 1)
            + cont.clone().narrow(1, k, 1) * (q * (1.0 - lambda) + g * lambda);
        out.push(g.clone());
    }
    out.reverse();
    Tensor::cat(out, 1)
}

/// Collects every float parameter, flattened, by id.
fn collect_params<M: Module>(module: &M) -> HashMap<ParamId, Tensor<1>> {
    struct Collect(HashMap<ParamId, Tensor<1>>);
    impl ModuleVisitor for Collect {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let v = param.val().detach();
            let len = v.shape().num_elements();
            self.0.insert(param.id, v.reshape([len]));
        }
    }
    let mut c = Collect(HashMap::new());
    module.visit(&mut c);
    c.0
}

/// target <- (1 - tau) target + tau online, parameter by parameter (same ids).
struct SoftUpdate {
    online: HashMap<ParamId, Tensor<1>>,
    tau: f32,
}

impl ModuleMapper for SoftUpdate {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let Some(online) = self.online.get(&param.id).cloned() else {
            return param;
        };
        let tau = self.tau;
        param.map(|t| {
            let shape = t.shape();
            (t.detach() * (1.0 - tau) + online.reshape(shape) * tau).detach()
        })
    }
}

/// Scales all gradients so that their global L2 norm is at most `max_norm` (as
/// PyMARL's clip_grad_norm_); returns the norm before clipping.
pub fn clip_global_norm<M: Module>(module: &M, grads: &mut GradientsParams, max_norm: f32) -> f32 {
    struct SumSquares<'a> {
        grads: &'a GradientsParams,
        total: Option<Tensor<1>>,
    }
    impl ModuleVisitor for SumSquares<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if let Some(g) = self.grads.get::<D>(param.id) {
                let s = g.powi_scalar(2).sum();
                self.total = Some(match self.total.take() {
                    Some(t) => t + s,
                    None => s,
                });
            }
        }
    }
    struct Scale<'a> {
        grads: &'a mut GradientsParams,
        factor: f32,
    }
    impl ModuleVisitor for Scale<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if let Some(g) = self.grads.remove::<D>(param.id) {
                self.grads.register(param.id, g * self.factor);
            }
        }
    }
    let mut sum = SumSquares { grads, total: None };
    module.visit(&mut sum);
    let norm = sum
        .total
        .map(|t| {
            t.into_data()
                .try_to_vec::<f32>()
                .map(|v| v[0].sqrt())
                .unwrap_or(0.0)
        })
        .unwrap_or(0.0);
    if norm > max_norm && norm.is_finite() {
        let mut scale = Scale {
            grads,
            factor: max_norm / (norm + 1e-6),
        };
        module.visit(&mut scale);
    }
    norm
}

#[cfg(test)]
mod tests {
    use super::lambda_targets;
    use burn::prelude::*;

    fn row(v: &[f32]) -> Tensor<2> {
        Tensor::from_data(TensorData::new(v.to_vec(), [1, v.len()]), &Device::flex())
    }

    fn values(t: Tensor<2>) -> Vec<f32> {
        t.into_data().try_to_vec::<f32>().unwrap()
    }

    fn close(a: &[f32], b: &[f32]) {
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-5, "{a:?} != {b:?}");
        }
    }

    #[test]
    fn lambda_targets_are_one_step_at_zero_and_cut_at_done() {
        let (r, c, q) = ([1.0, 2.0, 3.0], [0.5, 0.5, 0.5], [9.0, 10.0, 20.0, 40.0]);
        // lambda 0: R_k + c_k Q'_{k+1}.
        let one = values(lambda_targets(row(&r), row(&c), row(&q), 0.0));
        close(&one, &[6.0, 12.0, 23.0]);
        // lambda 1: discounted rewards to the end, bootstrapped from Q'_T only.
        let all = values(lambda_targets(row(&r), row(&c), row(&q), 1.0));
        close(
            &all,
            &[1.0 + 0.5 * (2.0 + 0.5 * 23.0), 2.0 + 0.5 * 23.0, 23.0],
        );
        // lambda 0.5 mixes the two recursively.
        let g2 = 3.0 + 0.5 * 40.0;
        let g1 = 2.0 + 0.5 * (0.5 * 20.0 + 0.5 * g2);
        let g0 = 1.0 + 0.5 * (0.5 * 10.0 + 0.5 * g1);
        let half = values(lambda_targets(row(&r), row(&c), row(&q), 0.5));
        close(&half, &[g0, g1, g2]);
        // A done point (c = 0) cuts the sum: what follows it never reaches earlier targets.
        let cut = values(lambda_targets(row(&r), row(&[0.5, 0.0, 0.5]), row(&q), 1.0));
        close(&cut, &[1.0 + 0.5 * 2.0, 2.0, 23.0]);
    }
}

//! The generic learner: online and target networks, Adam with global-norm clipping,
//! and one QMIX train step over a batch of sampled sequences. Every method of the
//! component table runs through this one step; the components only choose the
//! networks and which loss terms exist.
//!
//! The train step, in order:
//! 1. Unroll the actor over the points of each sequence (K burn-in points, T trained,
//!    one more for the targets), all B x N agent-samples of a point in one batched
//!    pass. An agent's hidden input advances only where it `advanced` (its own
//!    decisions under ESS, every step under `per_step`), so agents that did not decide
//!    recompute exactly the Q of their last decision (they enter the mixer with their
//!    held action). The central network reads the global state instead.
//!    Burn-in points only carry the recurrent state: no gradient flows into them.
//! 2. Unroll the mixer over the points (recurrent hyper tokens, zero at the start of a
//!    sampled sequence) to get Q_tot of the taken joint action: the Transformer mixer,
//!    QMIX's hypernetworks, the sum of the agents' Q (central), or none.
//!    Only the trained points (after the burn-in, and with their next point in the
//!    sequence or terminal) enter the losses.
//! 3. Double-Q targets: y = R + gamma^tau (1 - done) Q_tot'(next point), the next
//!    actions chosen by the online actor among the avail actions (held actions for
//!    agents that do not decide there), valued by the target networks.
//! 4. The per-agent loss of eqs. 14-15: each agent's Q of its action against a target
//!    that bootstraps from the agent's OWN next point (where it advances again, inside
//!    the sequence), with the shared reward summed over its whole macro-action and the
//!    discount over its own elapsed steps ([`agent_targets`]). Samples whose next own
//!    point falls outside the sequence are masked out.
//!
//! 5. The lookahead loss (`train.lookahead_share` > 0): where a trained point holds an
//!    agent's playout values G_a of its valid actions ([`crate::lookahead`]), the
//!    agent's Q differences are regressed on theirs: (Q_a - mean Q) against
//!    (G_a - mean G) over those actions ([`lookahead_targets`]). Only differences: the
//!    playouts value always chase's continuation, not the learned policy's, so they
//!    tell which action is better, and the TD losses keep the level.
//!
//! 6. The rule margin loss (`train.rule_weight` > 0): DQfD's large-margin term
//!    (Hester et al. 2018) with the distilled early-escape rule as the demonstrator,
//!    on the one choice where the rule differs from always chase: at a trained point
//!    where an agent decided with escape and another action available, E is the
//!    rule's side ({escape}, or every other available action) and the loss is
//!    max(0, max_{a not in E} Q_a + margin - max_{a in E} Q_a) ([`rule_sides`]).
//!    The rule chases in at least 98 % of these decisions, so its escapes weigh
//!    `train.rule_escape_share` of each batch (default half) and its chases the rest:
//!    unweighted, the margin taught never to escape, and on the escapes alone, to
//!    escape three times as often as the rule. The rule is read
//!    from the agent's observation ([`RuleView`]); which enemy to chase or ally to
//!    support stays the TD losses' alone.
//!
//! Loss = mean TD error^2 of Q_tot + w x mean per-agent TD error^2 plus
//! w_la x mean lookahead error^2 plus w_rule x mean rule margin; with mixer `none`
//! (independent learners) the per-agent terms alone.

use crate::buffer::Batch;
use crate::config::{LearnConfig, Mixer, TargetUpdate};
use crate::nets::mixer::HYPER_TOKENS;
use crate::nets::{ActorNet, Dims, MixerNet};
use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use std::collections::HashMap;
use swarm_sim::yardstick::EarlyRule;
use swarm_sim::MacroAction;

/// The networks of a method, as one module (one optimiser, one checkpoint).
#[derive(Module, Debug)]
pub struct Nets {
    pub actor: ActorNet,
    pub mixer: Option<MixerNet>,
}

impl Nets {
    pub fn new(cfg: &LearnConfig, dims: &Dims, device: &Device) -> Self {
        Nets {
            actor: ActorNet::new(cfg, dims, device),
            mixer: MixerNet::new(cfg, dims, device),
        }
    }
}

/// What a train step reports.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrainStats {
    pub loss: f32,
    pub td_loss: f32,
    pub agent_loss: f32,
    /// The lookahead loss (0 when the batch holds no lookahead targets).
    pub lookahead_loss: f32,
    /// The rule margin loss (0 when off or no decision of the batch has escape and
    /// another action available).
    pub rule_loss: f32,
    pub grad_norm: f32,
}

/// How the learner reads the rule margin's demonstrator from an agent's observation:
/// the rule, and where the elapsed share is (`perception.obs_time`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RuleView {
    pub rule: EarlyRule,
    /// Features per observation row (n_f).
    pub obs_features: usize,
    /// Index of the elapsed-share feature in an observation row.
    pub time_feature: usize,
    /// `world.episode_steps`: the elapsed share times this is the step.
    pub episode_steps: u32,
    /// `train.rule_escape_share`: the batch weight on the rule's escapes.
    pub escape_share: f32,
}

pub struct Learner {
    pub cfg: LearnConfig,
    pub dims: Dims,
    pub nets: Nets,
    pub target: Nets,
    pub optim: ModuleOptimizer,
    pub device: Device,
    /// Gradient updates so far.
    pub updates: u64,
    /// Batches dropped because their gradient was not finite (not in `updates`).
    pub skipped_updates: u64,
    /// The learning rate of the next updates: `train.lr` until the trainer sets the
    /// episode's rate of its schedule (`train.lr_end_share`).
    pub lr: f64,
    /// The rule margin's view of the observation; set by the trainer when
    /// `train.rule_weight` > 0 (None: no rule loss).
    pub rule: Option<RuleView>,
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

/// Holds [`INIT`] while a network is seeded and initialised (and, in tests, while
/// seeded random tensors are drawn).
pub fn init_lock() -> std::sync::MutexGuard<'static, ()> {
    INIT.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// The per-agent targets of a batch, computed on the host from its rewards, steps
/// and flags: y[b, k, i] = C[b, k, i] + sum_j W[b, i, k, j] Q'_i(point j), over the
/// trained points k < T and every point j <= T; `mask` is 1 where the sample trains.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentTargets {
    /// [b, t, n]
    pub c: Vec<f32>,
    /// [b, n, t, t + 1]
    pub w: Vec<f32>,
    /// [b, t, n]
    pub mask: Vec<f32>,
}

/// The per-agent targets of eqs. 14-15, bootstrapping from each agent's own next point.
///
/// For agent i advancing at point k (valid), walk the points j = k, k + 1, ...: add the
/// span reward R_j discounted by the continuation so far, and multiply the continuation
/// by c_j = gamma^tau_j (plain gamma without `gamma_tau`). The walk ends at
/// - a terminal span: the target is the summed reward (no bootstrap);
/// - a point where the agent is dead: the same (a dead agent's value is 0);
/// - the agent's own next point k': the target bootstraps from Q'_i at k' (TD(lambda):
///   G_k = R + D ((1 - lambda) Q'_k' + lambda G_k'), G_k' = Q'_k' when k' has no target
///   of its own);
/// - the end of the sequence before any of these: the sample is masked out.
pub fn agent_targets(
    batch: &Batch,
    gamma: f32,
    gamma_tau: bool,
    lambda: f32,
    reward_scale: f32,
) -> AgentTargets {
    let (b, t, n) = (batch.b, batch.t, batch.n);
    let steps = t + 1;
    let mut out = AgentTargets {
        c: vec![0.0; b * t * n],
        w: vec![0.0; b * n * t * steps],
        mask: vec![0.0; b * t * n],
    };
    for s in 0..b {
        let at = |k: usize| s * steps + k;
        let cont = |k: usize| {
            if gamma_tau {
                gamma.powf(batch.tau[at(k)])
            } else {
                gamma
            }
        };
        for i in 0..n {
            let agent = |k: usize| at(k) * n + i;
            // Per own point k (trained), its (C, W row) once resolved; walk backwards so
            // that G_k' is known when k needs it.
            let mut rows: Vec<Option<(f32, Vec<f32>)>> = vec![None; t];
            for k in (0..t).rev() {
                if !(batch.valid[at(k)] && batch.advanced[agent(k)] && batch.alive[agent(k)]) {
                    continue;
                }
                let (mut r, mut disc) = (0.0f32, 1.0f32);
                let mut resolved = None;
                for j in k..steps {
                    if !batch.valid[at(j)] {
                        break;
                    }
                    if j > k {
                        if !batch.alive[agent(j)] {
                            resolved = Some((r, vec![0.0; steps]));
                            break;
                        }
                        if batch.advanced[agent(j)] {
                            let mut w = vec![0.0; steps];
                            let mut c = r;
                            match rows
                                .get(j)
                                .and_then(Option::as_ref)
                                .filter(|_| lambda > 0.0)
                            {
                                Some((c_next, w_next)) => {
                                    w[j] += disc * (1.0 - lambda);
                                    c += disc * lambda * c_next;
                                    for (x, y) in w.iter_mut().zip(w_next) {
                                        *x += disc * lambda * y;
                                    }
                                }
                                None => w[j] += disc,
                            }
                            resolved = Some((c, w));
                            break;
                        }
                    }
                    if j == t {
                        break; // the sequence ends before the agent's next point
                    }
                    r += disc * batch.reward[at(j)] * reward_scale;
                    if batch.terminal[at(j)] {
                        resolved = Some((r, vec![0.0; steps]));
                        break;
                    }
                    disc *= cont(j);
                }
                rows[k] = resolved;
            }
            for (k, row) in rows.into_iter().enumerate() {
                if !batch.trains(s, k) {
                    continue; // a burn-in point (its target still feeds earlier ones)
                }
                if let Some((c, w)) = row {
                    let ti = (s * t + k) * n + i;
                    out.c[ti] = c;
                    out.mask[ti] = 1.0;
                    let base = ((s * n + i) * t + k) * steps;
                    out.w[base..base + steps].copy_from_slice(&w);
                }
            }
        }
    }
    out
}

/// The lookahead targets of a batch, centred: for agent i at trained point k of
/// sequence s with playout values G_a of at least two actions, target[b, k, i, a] =
/// G_a - mean G over those actions and mask 1 there; 0 elsewhere. None when the
/// batch holds no lookahead value at a trained point.
pub fn lookahead_targets(batch: &Batch) -> Option<(Vec<f32>, Vec<f32>)> {
    if batch.lookahead.is_empty() {
        return None;
    }
    let (b, steps, n, na) = (batch.b, batch.t + 1, batch.n, batch.actions_n);
    let mut target = vec![0.0f32; b * steps * n * na];
    let mut mask = vec![0.0f32; b * steps * n * na];
    let mut any = false;
    for s in 0..b {
        for k in (0..batch.t).filter(|&k| batch.trains(s, k) && batch.valid[s * steps + k]) {
            for i in 0..n {
                let at = ((s * steps + k) * n + i) * na;
                let g = &batch.lookahead[at..at + na];
                let count = g.iter().filter(|x| !x.is_nan()).count();
                if count < 2 {
                    continue;
                }
                let mean = g.iter().filter(|x| !x.is_nan()).sum::<f32>() / count as f32;
                for (a, &v) in g.iter().enumerate().filter(|(_, v)| !v.is_nan()) {
                    target[at + a] = v - mean;
                    mask[at + a] = 1.0;
                }
                any = true;
            }
        }
    }
    any.then_some((target, mask))
}

/// The rule margin's samples of a batch: the trained, valid points where an agent is
/// alive, decided, and has escape and another action available.
#[derive(Clone, Debug, PartialEq)]
pub struct RuleSides {
    /// [b, t+1, n, A]: the rule's side of each sample (escape where the rule escapes,
    /// every other available action where it chases).
    pub rule: Vec<bool>,
    /// [b, t+1, n, A]: the other available actions.
    pub other: Vec<bool>,
    /// [b, t+1, n]: each sample's weight, 0 where none. The rule's escapes weigh
    /// `escape_share` and its chases the rest, spread evenly within each (when one
    /// answer is absent from the batch, the other gets the whole weight unless its own
    /// share is 0): the rule chases in at least 98 % of these decisions, and
    /// unweighted the margin teaches never to escape.
    pub weight: Vec<f32>,
    /// Samples where the rule escapes and where it chases.
    pub escapes: usize,
    pub chases: usize,
}

/// The rule margin's sides of a batch; None when it has no sample.
pub fn rule_sides(batch: &Batch, view: &RuleView) -> Option<RuleSides> {
    let (b, steps, n, na) = (batch.b, batch.t + 1, batch.n, batch.actions_n);
    let escape = MacroAction::Escape.index();
    let mut out = RuleSides {
        rule: vec![false; b * steps * n * na],
        other: vec![false; b * steps * n * na],
        weight: vec![0.0; b * steps * n],
        escapes: 0,
        chases: 0,
    };
    let mut label = vec![None; b * steps * n];
    for s in 0..b {
        for k in (0..batch.t).filter(|&k| batch.trains(s, k) && batch.valid[s * steps + k]) {
            for i in 0..n {
                let ai = (s * steps + k) * n + i;
                let avail = &batch.avail[ai * na..(ai + 1) * na];
                let others = avail.iter().enumerate().any(|(a, &ok)| ok && a != escape);
                if !(batch.decided[ai] && batch.alive[ai] && avail[escape] && others) {
                    continue;
                }
                let obs = &batch.obs[ai * batch.obs_len..(ai + 1) * batch.obs_len];
                let escapes = view.rule.escapes_observed(
                    obs,
                    view.obs_features,
                    view.time_feature,
                    view.episode_steps,
                );
                for (a, _) in avail.iter().enumerate().filter(|(_, ok)| **ok) {
                    out.rule[ai * na + a] = (a == escape) == escapes;
                    out.other[ai * na + a] = (a == escape) != escapes;
                }
                *if escapes {
                    &mut out.escapes
                } else {
                    &mut out.chases
                } += 1;
                label[ai] = Some(escapes);
            }
        }
    }
    // A sample's weight on one answer: its share over its count, or the whole weight
    // when the other answer is absent (none at share 0).
    let per_sample = |count: usize, other: usize, share: f32| match (count, other) {
        (0, _) => 0.0,
        _ if share == 0.0 => 0.0,
        (c, 0) => 1.0 / c as f32,
        (c, _) => share / c as f32,
    };
    let s = view.escape_share;
    let (w_escape, w_chase) = (
        per_sample(out.escapes, out.chases, s),
        per_sample(out.chases, out.escapes, 1.0 - s),
    );
    for (w, l) in out.weight.iter_mut().zip(&label) {
        *w = match l {
            Some(true) => w_escape,
            Some(false) => w_chase,
            None => 0.0,
        };
    }
    (out.escapes + out.chases > 0).then_some(out)
}

impl Learner {
    /// A learner on `device` (gradients are enabled on it here), its networks
    /// initialised from `seed`.
    pub fn new(cfg: LearnConfig, dims: Dims, device: &Device, seed: u64) -> Self {
        let device = device.clone().autodiff();
        let nets = {
            let _guard = INIT.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
            device.seed(seed);
            // Materialise the lazily initialised parameters before cloning: clones share
            // the lazy state, and `no_grad` on an uninitialised clone would initialise the
            // online network without gradients too.
            Nets::new(&cfg, &dims, &device).train()
        };
        let target = nets.clone().no_grad();
        let optim = AdamConfig::new().init();
        let lr = cfg.train.lr;
        Learner {
            cfg,
            dims,
            nets,
            target,
            optim,
            device,
            updates: 0,
            skipped_updates: 0,
            lr,
            rule: None,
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
        if !grad_norm.is_finite() {
            // One NaN or inf gradient would poison every weight through Adam's moments;
            // the batch is dropped instead and counted.
            self.skipped_updates += 1;
            return TrainStats { grad_norm, ..stats };
        }
        self.nets = self.optim.step(self.lr, self.nets.clone(), grads);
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
        let (b, t, n, d, na) = (batch.b, batch.t, batch.n, batch.d, batch.actions_n);
        let steps = t + 1;
        let nf = self.dims.obs_features;
        let rows = batch.obs_len / nf;
        let sf = self.dims.state_features;
        let srows = batch.state_len / sf;
        let obs = floats(&batch.obs, [b, steps, n, rows, nf], dev);
        let state = floats(&batch.state, [b, steps, srows, sf], dev);
        let decided = bools(&batch.decided, [b, steps, n], dev);
        let advanced = bools(&batch.advanced, [b, steps, n], dev);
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
        let avail = bools(&batch.avail, [b, steps, n, na], dev);
        let h0 = floats(&batch.h_in, [b * n, d], dev);
        // [steps] of [b] masks: point k is a burn-in point, or the first trained one
        // (whose input state comes from the burn-in): its recurrent input is detached.
        let burn_rows: Vec<Option<Tensor<1, Bool>>> = (0..steps)
            .map(|k| {
                let rows: Vec<bool> = batch.burn.iter().map(|&burn| k <= burn).collect();
                (batch.burn_in > 0 && k > 0 && rows.contains(&true)).then(|| bools(&rows, [b], dev))
            })
            .collect();
        let detach_rows = |x: Tensor<2>, k: usize, per_row: usize| -> Tensor<2> {
            match &burn_rows[k] {
                Some(rows) => {
                    let [r, w] = x.dims();
                    let mask = rows
                        .clone()
                        .reshape([b, 1])
                        .expand([b, per_row])
                        .reshape([r, 1])
                        .expand([r, w]);
                    x.clone().mask_where(mask, x.detach())
                }
                None => x,
            }
        };

        // 1. Actor unrolls (online and target) over all points: Q [b, steps, n, A] and,
        //    for per-agent actors, hidden states [b, steps, n, d].
        let unroll = |actor: &ActorNet| -> (Tensor<4>, Option<Tensor<4>>) {
            if let Some(central) = actor.central() {
                let q = central.forward(state.clone().reshape([b * steps, srows, sf]));
                return (q.reshape([b, steps, n, na]), None);
            }
            let mut h_in = h0.clone();
            let mut h_out: Option<Tensor<2>> = None;
            let mut qs = Vec::with_capacity(steps);
            let mut hs = Vec::with_capacity(steps);
            for k in 0..steps {
                if let Some(h_cur) = h_out.take() {
                    let adv = advanced
                        .clone()
                        .narrow(1, k, 1)
                        .reshape([b * n, 1])
                        .expand([b * n, d]);
                    h_in = detach_rows(h_in.mask_where(adv, h_cur), k, n);
                }
                let o = obs.clone().narrow(1, k, 1).reshape([b * n, rows, nf]);
                let (h_new, q) = actor.step(h_in.clone(), o).expect("a per-agent actor");
                qs.push(q.reshape([b, 1, n, na]));
                hs.push(h_new.clone().reshape([b, 1, n, d]));
                h_out = Some(h_new);
            }
            (Tensor::cat(qs, 1), Some(Tensor::cat(hs, 1)))
        };
        let (q_all, h_all) = unroll(&self.nets.actor);
        let (tq_all, th_all) = unroll(&self.target.actor);
        let tq_all = tq_all.detach();
        let th_all = th_all.map(|h| h.detach());

        // Q of the taken (or held) actions, zero for dead agents.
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

        // 2. Mixer unrolls: Q_tot [b, steps] of the online and target networks.
        let mix =
            |mixer: &Option<MixerNet>, q: Tensor<3>, h: Option<Tensor<4>>| -> Option<Tensor<2>> {
                match (self.cfg.method.mixer, mixer) {
                    (Mixer::Central, _) => Some(q.sum_dim(2).reshape([b, steps])),
                    (_, Some(MixerNet::Qmix(m))) => {
                        let q_tot = m.forward(
                            q.reshape([b * steps, n]),
                            state.clone().reshape([b * steps, srows, sf]),
                        );
                        Some(q_tot.reshape([b, steps]))
                    }
                    (_, Some(MixerNet::Transformer(m))) => {
                        let h = h.expect("the Transformer mixer reads per-agent hidden states");
                        let mut hyper =
                            Tensor::<3>::zeros([b, HYPER_TOKENS, self.cfg.network.d], dev);
                        let mut totals = Vec::with_capacity(steps);
                        for k in 0..steps {
                            let hyper_rows = hyper.dims()[1];
                            let flat = hyper.reshape([b * hyper_rows, self.cfg.network.d]);
                            hyper = detach_rows(flat, k, hyper_rows).reshape([
                                b,
                                hyper_rows,
                                self.cfg.network.d,
                            ]);
                            let (q_tot, next) = m.forward(
                                q.clone().narrow(1, k, 1).reshape([b, n]),
                                h.clone().narrow(1, k, 1).reshape([b, n, d]),
                                hyper,
                                state.clone().narrow(1, k, 1).reshape([b, srows, sf]),
                            );
                            totals.push(q_tot.reshape([b, 1]));
                            hyper = next;
                        }
                        Some(Tensor::cat(totals, 1))
                    }
                    (_, None) => None,
                }
            };
        let tr = &self.cfg.train;
        let lambda = tr.td_lambda;
        // The trained points: in the sequence's trained range, with their next point in
        // the sequence (a window cut short ends on a point that only serves as the
        // target's next point) or terminal.
        let trained: Vec<f32> = (0..b)
            .flat_map(|s| (0..t).map(move |k| (s, k)))
            .map(|(s, k)| {
                let at = s * steps + k;
                let next = batch.terminal[at] || batch.valid[at + 1];
                f32::from(u8::from(batch.valid[at] && next && batch.trains(s, k)))
            })
            .collect();
        let valid = floats(&trained, [b, t], dev);
        let td_loss = match (
            mix(&self.nets.mixer, q_taken.clone(), h_all),
            mix(&self.target.mixer, tq_next.clone(), th_all),
        ) {
            (Some(q_tot), Some(tq_tot)) => {
                // Targets over the first T points.
                let reward =
                    floats(&batch.reward, [b, steps], dev).narrow(1, 0, t) * tr.reward_scale;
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
                let cont = discount * not_done; // gamma^tau (1 - done), [b, t]
                let y = lambda_targets(reward, cont, tq_tot.detach(), lambda).detach();
                let td = (q_tot.narrow(1, 0, t) - y) * valid.clone();
                let count = valid.clone().sum().clamp_min(1.0);
                Some(td.powi_scalar(2).sum() / count)
            }
            _ => None,
        };

        // 4. Per-agent loss: targets from each agent's own next point.
        let at = agent_targets(batch, tr.gamma, tr.gamma_tau, lambda, tr.reward_scale);
        let w = floats(&at.w, [b * n, t, steps], dev);
        let q_next = tq_next.swap_dims(1, 2).reshape([b * n, steps, 1]);
        let y_i = (w.matmul(q_next).reshape([b, n, t]).swap_dims(1, 2)
            + floats(&at.c, [b, t, n], dev))
        .detach();
        let mask = floats(&at.mask, [b, t, n], dev);
        let td_i = (q_taken.narrow(1, 0, t) - y_i) * mask.clone();
        let agent_loss = td_i.powi_scalar(2).sum() / mask.sum().clamp_min(1.0);
        let mut loss = match td_loss.clone() {
            Some(td) => td + agent_loss.clone() * tr.agent_loss_weight,
            None => agent_loss.clone(),
        };

        // 5. Lookahead loss: the agents' Q differences against the playouts'.
        let lookahead_loss = (tr.lookahead_weight > 0.0)
            .then(|| lookahead_targets(batch))
            .flatten()
            .map(|(target, mask)| {
                let mask = floats(&mask, [b, steps, n, na], dev);
                let target = floats(&target, [b, steps, n, na], dev);
                let count = mask.clone().sum_dim(3).clamp_min(1.0);
                let mean = (q_all.clone() * mask.clone()).sum_dim(3) / count;
                let err = (q_all.clone() - mean) * mask.clone() - target;
                err.powi_scalar(2).sum() / mask.sum().clamp_min(1.0)
            });
        if let Some(la) = &lookahead_loss {
            loss = loss + la.clone() * tr.lookahead_weight;
        }

        // 6. Rule margin loss: the rule's side of each escape decision above the other
        //    by the margin, weighted by `rule_sides` (escape share and the rest).
        let rule_loss = (tr.rule_weight > 0.0)
            .then(|| self.rule.as_ref().and_then(|v| rule_sides(batch, v)))
            .flatten()
            .map(|sides| {
                let shape = [b, steps, n, na];
                let best = |side: &[bool]| -> Tensor<3> {
                    q_all
                        .clone()
                        .mask_fill(bools(side, shape, dev).bool_not(), -1e9)
                        .max_dim(3)
                        .squeeze_dim::<3>(3)
                };
                let weight = floats(&sides.weight, [b, steps, n], dev);
                let margin =
                    (best(&sides.other) + tr.rule_margin - best(&sides.rule)).clamp_min(0.0);
                (margin * weight).sum()
            });
        if let Some(rl) = &rule_loss {
            loss = loss + rl.clone() * tr.rule_weight;
        }
        let scalar = |x: &Tensor<1>| {
            x.clone()
                .into_data()
                .try_to_vec::<f32>()
                .map(|v| v[0])
                .unwrap_or(f32::NAN)
        };
        let stats = TrainStats {
            loss: scalar(&loss),
            td_loss: td_loss.as_ref().map_or(0.0, scalar),
            agent_loss: scalar(&agent_loss),
            lookahead_loss: lookahead_loss.as_ref().map_or(0.0, scalar),
            rule_loss: rule_loss.as_ref().map_or(0.0, scalar),
            grad_norm: 0.0,
        };
        (loss, stats)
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
/// The target network moved towards the online one: theta' <- (1 - tau) theta' + tau
/// theta, for every parameter (detached: targets never take gradients).
pub fn soft_update<M: Module>(target: M, online: &M, tau: f32) -> M {
    let mut mapper = SoftUpdate {
        online: collect_params(online),
        tau,
    };
    target.map(&mut mapper).no_grad()
}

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
    use super::{agent_targets, lambda_targets, lookahead_targets};
    use crate::buffer::Batch;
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

    /// A batch of two sequences of 4 trained points (5 in all) for 2 agents, with only
    /// the fields the per-agent targets read.
    fn two_sequences() -> Batch {
        let (b, t, n) = (2, 4, 2);
        let steps = t + 1;
        // Sequence 0: agent 0 decides at points 0 and 3 only (it holds its macro-action
        // across the joint points 1 and 2); agent 1 decides at every point but 4 is its
        // last. Sequence 1: agent 0 decides at 0 and is dead from point 2; agent 1
        // decides at 0 and 1; the episode ends in span 2 (points 3-4 are padding).
        let advanced = [
            [1, 1],
            [0, 1],
            [0, 1],
            [1, 1],
            [0, 1], // sequence 0, points 0..=4
            [1, 1],
            [0, 1],
            [0, 0],
            [0, 0],
            [0, 0], // sequence 1
        ];
        let alive = [
            [1, 1],
            [1, 1],
            [1, 1],
            [1, 1],
            [1, 1],
            [1, 1],
            [1, 1],
            [0, 1],
            [0, 0],
            [0, 0],
        ];
        let flat = |v: &[[u8; 2]]| v.iter().flatten().map(|x| *x == 1).collect::<Vec<_>>();
        Batch {
            b,
            t,
            burn_in: 0,
            burn: vec![0; b],
            n,
            actions_n: 4,
            obs_len: 0,
            state_len: 0,
            d: 0,
            obs: vec![],
            actions: vec![0; b * steps * n],
            decided: flat(&advanced),
            advanced: flat(&advanced),
            alive: flat(&alive),
            avail: vec![],
            state: vec![],
            h_in: vec![],
            reward: vec![1.0, 2.0, 3.0, 4.0, 5.0, 1.0, 1.0, 1.0, 0.0, 0.0],
            tau: vec![1.0, 2.0, 1.0, 3.0, 1.0, 2.0, 2.0, 2.0, 1.0, 1.0],
            terminal: vec![
                false, false, false, false, false, false, false, true, true, true,
            ],
            valid: vec![true, true, true, true, true, true, true, true, false, false],
            lookahead: vec![],
        }
    }

    /// C, the W row and the mask of agent i at point k of sequence s.
    fn target(at: &super::AgentTargets, s: usize, k: usize, i: usize) -> (f32, Vec<f32>, f32) {
        let (t, n, steps) = (4, 2, 5);
        let ti = (s * t + k) * n + i;
        let base = ((s * n + i) * t + k) * steps;
        (at.c[ti], at.w[base..base + steps].to_vec(), at.mask[ti])
    }

    #[test]
    fn agent_targets_bootstrap_from_the_agents_own_next_decision() {
        let batch = two_sequences();
        // gamma 0.5 with gamma^tau: continuations 0.5, 0.25, 0.5, 0.125 in sequence 0.
        let at = agent_targets(&batch, 0.5, true, 0.0, 1.0);
        // Agent 0 holds across points 1 and 2: its target at 0 sums the rewards of the
        // three spans and bootstraps from its own next decision at point 3, discounted
        // over all 4 steps: 1 + 0.5 x 2 + 0.125 x 3 + 0.0625 Q'(3).
        let (c, w, m) = target(&at, 0, 0, 0);
        assert_eq!(m, 1.0);
        assert!((c - 2.375).abs() < 1e-6, "{c}");
        close(&w, &[0.0, 0.0, 0.0, 0.0625, 0.0]);
        // Points 1 and 2 are not agent 0's: no sample there.
        assert_eq!(target(&at, 0, 1, 0).2, 0.0);
        assert_eq!(target(&at, 0, 2, 0).2, 0.0);
        // Its decision at 3 has no own next point inside the sequence: masked.
        assert_eq!(target(&at, 0, 3, 0).2, 0.0);
        // Agent 1 decides at every point: one-step targets.
        for (k, (r, c_k)) in [(1.0, 0.5), (2.0, 0.25), (3.0, 0.5), (4.0, 0.125)]
            .into_iter()
            .enumerate()
        {
            let (c, w, m) = target(&at, 0, k, 1);
            assert_eq!((c, m), (r, 1.0), "point {k}");
            let mut expect = vec![0.0; 5];
            expect[k + 1] = c_k;
            close(&w, &expect);
        }
        // Sequence 1: agent 0 dies before deciding again: the rewards until then, no
        // bootstrap (a dead agent is worth 0): 1 + 0.25 x 1.
        let (c, w, m) = target(&at, 1, 0, 0);
        assert_eq!(m, 1.0);
        assert!((c - 1.25).abs() < 1e-6, "{c}");
        close(&w, &[0.0; 5]);
        // Agent 1's last decision: the episode ends in span 2, the sum is cut there.
        let (c, w, m) = target(&at, 1, 1, 1);
        assert_eq!(m, 1.0);
        assert!((c - 1.25).abs() < 1e-6, "{c}");
        close(&w, &[0.0; 5]);
        // Padding past the end trains nothing.
        assert_eq!(target(&at, 1, 3, 1).2, 0.0);
    }

    #[test]
    fn agent_targets_with_lambda_mix_the_agents_own_returns() {
        let batch = two_sequences();
        let at = agent_targets(&batch, 0.5, true, 0.5, 1.0);
        // Agent 1, point 3: its next point 4 has no target of its own, G_4 = Q'(4).
        let (c3, w3, _) = target(&at, 0, 3, 1);
        assert_eq!(c3, 4.0);
        close(&w3, &[0.0, 0.0, 0.0, 0.0, 0.125]);
        // Point 2: G_2 = 3 + 0.5 (0.5 Q'(3) + 0.5 G_3) = 4 + 0.25 Q'(3) + 0.03125 Q'(4).
        let (c2, w2, _) = target(&at, 0, 2, 1);
        assert!((c2 - 4.0).abs() < 1e-6, "{c2}");
        close(&w2, &[0.0, 0.0, 0.0, 0.25, 0.03125]);
        // Plain gamma (eq. 17): the continuation is 0.5 per point whatever the steps.
        let plain = agent_targets(&batch, 0.5, false, 0.0, 1.0);
        let (c, w, _) = target(&plain, 0, 0, 0);
        assert!((c - (1.0 + 0.5 * 2.0 + 0.25 * 3.0)).abs() < 1e-6, "{c}");
        close(&w, &[0.0, 0.0, 0.0, 0.125, 0.0]);
        // The reward scale multiplies the rewards only.
        let scaled = agent_targets(&batch, 0.5, true, 0.0, 0.1);
        let (c, w, _) = target(&scaled, 0, 0, 0);
        assert!((c - 0.2375).abs() < 1e-6, "{c}");
        close(&w, &[0.0, 0.0, 0.0, 0.0625, 0.0]);
    }

    #[test]
    fn lookahead_targets_are_centred_over_the_played_actions_at_trained_points() {
        let mut batch = two_sequences();
        assert_eq!(lookahead_targets(&batch), None, "no lookahead, no term");
        let (n, na, steps) = (2, 4, 5);
        let nan = f32::NAN;
        batch.lookahead = vec![nan; 2 * steps * n * na];
        let mut put = |s: usize, k: usize, i: usize, g: [f32; 4]| {
            let at = ((s * steps + k) * n + i) * na;
            batch.lookahead[at..at + na].copy_from_slice(&g);
        };
        // Sequence 0, point 0, agent 0: three actions played out, mean 3.
        put(0, 0, 0, [1.0, nan, 3.0, 5.0]);
        // Point 1, agent 1: one action only, nothing to compare: no sample.
        put(0, 1, 1, [nan, nan, nan, 7.0]);
        // Point 4 is the target's next point, not a trained one: no sample.
        put(0, 4, 1, [1.0, 2.0, nan, nan]);
        // Sequence 1, point 2, agent 1: two actions.
        put(1, 2, 1, [nan, -4.0, nan, 2.0]);
        // Point 3 of sequence 1 is padding: no sample.
        put(1, 3, 0, [1.0, 2.0, 3.0, 4.0]);
        let (target, mask) = lookahead_targets(&batch).unwrap();
        let mut want_t = vec![0.0; 2 * steps * n * na];
        let mut want_m = vec![0.0; 2 * steps * n * na];
        for (s, k, i, a, v) in [
            (0, 0, 0, 0, -2.0),
            (0, 0, 0, 2, 0.0),
            (0, 0, 0, 3, 2.0),
            (1, 2, 1, 1, -3.0),
            (1, 2, 1, 3, 3.0),
        ] {
            let at = ((s * steps + k) * n + i) * na + a;
            want_t[at] = v;
            want_m[at] = 1.0;
        }
        assert_eq!(target, want_t);
        assert_eq!(mask, want_m);
    }
}

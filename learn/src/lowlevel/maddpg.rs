//! MADDPG for the low level, readable in one sitting: the navigation stage's robots
//! (both teams, 2N agents) act with one shared deterministic actor plus Gaussian
//! noise, joint transitions go to a replay buffer, and every `update_every` env steps
//! one update samples (transition, agent) pairs:
//!
//! 1. Critic: y = R_i + D_i Q'_i(o', mu'(o'_1), ..., mu'(o'_M)), the loss
//!    (Q_i(o, a) - y)^2, with the target actor and critic. R_i is agent i's n-step
//!    return (`nstep` steps, up to its arrival) and D_i its discount: gamma^n, or 0
//!    when its goal was reached inside the window (n = 1 is MADDPG's one-step target).
//! 2. Actor: maximise Q_i(o, a_1, ..., mu(o_i), ..., a_M), agent i's action from the
//!    actor and the others' from the buffer, plus MADDPG's small penalty on the
//!    pre-tanh action.
//! 3. Soft target updates of both networks.
//!
//! The replay starts with `warmup_steps` of experience from a behaviour policy, with
//! the same exploration noise: the reactive planner's commands (`warmup = "planner"`:
//! under the planning reward, standing still costs barely more per step than driving,
//! and random commands hit walls a third of the time, so a critic that only saw those
//! learns to stand still) or uniform random commands (`"random"`, DDPG's usual start).
//! Updates are off-policy either way; after the warm-up the actor alone acts.
//!
//! Reaching a goal ends that goal's task (no bootstrap); a goal's timeout and the
//! episode's end are truncations (bootstrap). A share `macro_share` of the episodes
//! takes its subgoals from the expert's macro-actions instead of random goals.

use super::nets::{Critic, PilotActor};
use super::pilot::LearnedPilot;
use super::{LowLevelConfig, Warmup};
use crate::error::LearnError;
use crate::learner::{clip_global_norm, soft_update};
use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Instant;
use swarm_sim::dynamics::Command;
use swarm_sim::lowlevel::{command_from_unit, unit_from_command, Pilot};
use swarm_sim::nav::{run_tasks, NavEnv, NavGoals, NavStats};
use swarm_sim::Scenario;

/// One navigation low level measured on held-out tasks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NavReport {
    /// Random goals counted (reached or failed) and reached.
    pub goals: u64,
    pub reached: u64,
    pub success_rate: f64,
    /// Mean time to a reached goal (s); None when none was reached.
    pub time_to_goal_s: Option<f64>,
    /// Collision steps per robot-minute.
    pub collisions_per_robot_minute: f64,
    /// Mean planning reward per robot-step.
    pub mean_reward: f64,
}

impl NavReport {
    pub fn from_stats(s: &NavStats, dt: f32) -> Self {
        NavReport {
            goals: s.goals,
            reached: s.reached,
            success_rate: s.success_rate(),
            time_to_goal_s: (s.reached > 0).then(|| s.mean_steps_to_goal() * dt as f64),
            collisions_per_robot_minute: s.collisions_per_robot_minute(dt),
            mean_reward: if s.robot_steps == 0 {
                0.0
            } else {
                s.reward / s.robot_steps as f64
            },
        }
    }
}

/// The learned pilot against the reactive planner on the same held-out tasks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LowLevelReport {
    pub scenario: String,
    /// Held-out navigation episodes (random goals) and their first seed.
    pub episodes: u64,
    pub seed: u64,
    pub planner: NavReport,
    pub learned: NavReport,
    /// The same network before training (the run's initialisation).
    pub untrained: NavReport,
    /// learned / planner time to goal, and learned / planner collisions (None where the
    /// planner's figure is 0 or missing).
    pub time_ratio: Option<f64>,
    pub collision_ratio: Option<f64>,
}

/// What the loop reports after each episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainProgress {
    pub episode: u64,
    pub episodes: u64,
    pub goals: String,
    pub env_steps: u64,
    pub updates: u64,
    pub noise: f32,
    /// This episode's counts (success only for random goals).
    pub success_rate: f64,
    pub collisions_per_robot_minute: f64,
    pub mean_reward: f64,
    pub critic_loss: f32,
    pub mean_q: f32,
    pub seconds: f64,
}

/// A finished training run.
pub struct Trained {
    pub actor: PilotActor,
    pub untrained: PilotActor,
    pub env_steps: u64,
    pub updates: u64,
    pub seconds: f64,
}

/// One step of the joint experience: observations, actions taken, rewards, arrivals.
type JointStep = (Vec<f32>, Vec<[f32; 2]>, Vec<f32>, Vec<bool>);

/// The last `n` steps of an episode, waiting to become n-step transitions.
struct Window {
    steps: std::collections::VecDeque<JointStep>,
}

impl Window {
    /// The oldest step as a transition towards `next` (the observation after the
    /// window's last step): per agent, the discounted rewards up to and including its
    /// arrival, and the bootstrap's discount (0 after an arrival, else gamma^len).
    fn emit(&mut self, gamma: f32, next: &[f32], replay: &mut Replay) {
        let Some((obs, act, _, _)) = self.steps.front() else {
            return;
        };
        let m = act.len();
        let mut ret = vec![0.0f32; m];
        let mut disc = vec![1.0f32; m];
        for (_, _, rew, arrived) in &self.steps {
            for i in 0..m {
                if disc[i] == 0.0 {
                    continue;
                }
                ret[i] += disc[i] * rew[i];
                disc[i] = if arrived[i] { 0.0 } else { disc[i] * gamma };
            }
        }
        replay.push(obs, act, &ret, &disc, next);
        self.steps.pop_front();
    }
}

/// Joint transitions in a ring.
struct Replay {
    cap: usize,
    m: usize,
    f: usize,
    len: usize,
    next: usize,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    act: Vec<f32>,
    rew: Vec<f32>,
    disc: Vec<f32>,
}

impl Replay {
    fn new(cap: usize, m: usize, f: usize) -> Self {
        Replay {
            cap,
            m,
            f,
            len: 0,
            next: 0,
            obs: vec![0.0; cap * m * f],
            next_obs: vec![0.0; cap * m * f],
            act: vec![0.0; cap * m * 2],
            rew: vec![0.0; cap * m],
            disc: vec![0.0; cap * m],
        }
    }

    fn push(&mut self, obs: &[f32], act: &[[f32; 2]], rew: &[f32], disc: &[f32], next: &[f32]) {
        let (m, f, k) = (self.m, self.f, self.next);
        self.obs[k * m * f..(k + 1) * m * f].copy_from_slice(obs);
        self.next_obs[k * m * f..(k + 1) * m * f].copy_from_slice(next);
        for i in 0..m {
            self.act[(k * m + i) * 2] = act[i][0];
            self.act[(k * m + i) * 2 + 1] = act[i][1];
            self.rew[k * m + i] = rew[i];
            self.disc[k * m + i] = disc[i];
        }
        self.next = (k + 1) % self.cap;
        self.len = (self.len + 1).min(self.cap);
    }
}

/// A sampled batch laid out for the critic: rows are (transition, agent i), with agent
/// i's observation and action first and the others' in index order.
pub struct Batch {
    pub b: usize,
    pub m: usize,
    pub f: usize,
    /// [b, m f]
    pub obs: Vec<f32>,
    pub next_obs: Vec<f32>,
    /// [b, 2 m]: agent i's action first.
    pub act: Vec<f32>,
    /// [b]: agent i's n-step return, and the discount of its bootstrap (gamma^k after
    /// k steps, 0 when its goal was reached inside the window).
    pub rew: Vec<f32>,
    pub disc: Vec<f32>,
}

/// The agent order of agent i's critic input: i, then the others ascending.
pub fn critic_order(i: usize, m: usize) -> impl Iterator<Item = usize> {
    std::iter::once(i).chain((0..m).filter(move |&j| j != i))
}

impl Replay {
    fn sample(&self, b: usize, rng: &mut impl Rng) -> Batch {
        let (m, f) = (self.m, self.f);
        let mut out = Batch {
            b,
            m,
            f,
            obs: Vec::with_capacity(b * m * f),
            next_obs: Vec::with_capacity(b * m * f),
            act: Vec::with_capacity(b * m * 2),
            rew: Vec::with_capacity(b),
            disc: Vec::with_capacity(b),
        };
        for _ in 0..b {
            let t = rng.random_range(0..self.len);
            let i = rng.random_range(0..m);
            for j in critic_order(i, m) {
                let o = (t * m + j) * f;
                out.obs.extend_from_slice(&self.obs[o..o + f]);
                out.next_obs.extend_from_slice(&self.next_obs[o..o + f]);
                out.act
                    .extend_from_slice(&self.act[(t * m + j) * 2..(t * m + j) * 2 + 2]);
            }
            out.rew.push(self.rew[t * m + i]);
            out.disc.push(self.disc[t * m + i]);
        }
        out
    }
}

fn floats<const D: usize>(data: &[f32], shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(data.to_vec(), shape), device)
}

fn scalar(t: Tensor<1>) -> f32 {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .map_or(f32::NAN, |v| v[0])
}

/// A standard normal draw (Box-Muller).
fn gauss(rng: &mut impl Rng) -> f32 {
    let u1: f32 = rng.random_range(f32::EPSILON..1.0);
    let u2: f32 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

/// The learner: networks, targets and their optimisers.
pub struct Maddpg {
    pub cfg: LowLevelConfig,
    pub actor: PilotActor,
    pub critic: Critic,
    pub target_actor: PilotActor,
    pub target_critic: Critic,
    actor_optim: ModuleOptimizer,
    critic_optim: ModuleOptimizer,
    device: Device,
    pub updates: u64,
}

/// One update's numbers.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    pub critic_loss: f32,
    pub mean_q: f32,
}

impl Maddpg {
    /// Networks for `robots` agents, initialised from `seed`.
    pub fn new(cfg: LowLevelConfig, robots: usize, device: &Device, seed: u64) -> Self {
        let device = device.clone().autodiff();
        let f = cfg.observation.features();
        let (actor, critic) = {
            let _guard = crate::learner::init_lock();
            device.seed(seed);
            (
                PilotActor::new(f, cfg.maddpg.hidden, &device).train(),
                Critic::new(robots, f, cfg.maddpg.critic_hidden, &device).train(),
            )
        };
        Maddpg {
            target_actor: actor.clone().no_grad(),
            target_critic: critic.clone().no_grad(),
            actor,
            critic,
            actor_optim: AdamConfig::new().init(),
            critic_optim: AdamConfig::new().init(),
            device,
            cfg,
            updates: 0,
        }
    }

    /// The critic's target values y of a batch.
    pub fn targets(&self, batch: &Batch) -> Tensor<2> {
        let (b, m, f) = (batch.b, batch.m, batch.f);
        let dev = &self.device;
        let next = floats(&batch.next_obs, [b, m * f], dev);
        let a_next = self
            .target_actor
            .forward(next.clone().reshape([b * m, f]))
            .reshape([b, m * 2]);
        let q_next = self.target_critic.forward(next, a_next).detach();
        let rew = floats(&batch.rew, [b, 1], dev);
        let disc = floats(&batch.disc, [b, 1], dev);
        (rew + disc * q_next).detach()
    }

    /// One update of the critic, then the actor, then the targets.
    pub fn update(&mut self, batch: &Batch) -> UpdateStats {
        let (b, m, f) = (batch.b, batch.m, batch.f);
        let dev = self.device.clone();
        let mc = self.cfg.maddpg.clone();
        let obs = floats(&batch.obs, [b, m * f], &dev);
        let act = floats(&batch.act, [b, m * 2], &dev);

        // 1. Critic.
        let y = self.targets(batch);
        let q = self.critic.forward(obs.clone(), act.clone());
        let mean_q = scalar(q.clone().mean().detach());
        let critic_loss = (q - y).powi_scalar(2).mean();
        let loss_value = scalar(critic_loss.clone().detach());
        let mut grads = GradientsParams::from_grads(critic_loss.backward(), &self.critic);
        clip_global_norm(&self.critic, &mut grads, mc.grad_clip);
        self.critic = self
            .critic_optim
            .step(mc.critic_lr, self.critic.clone(), grads);

        // 2. Actor: agent i's action from the actor, the others' from the buffer.
        let pre = self.actor.pre_action(obs.clone().narrow(1, 0, f));
        let own = burn::tensor::activation::tanh(pre.clone());
        let joint = if m > 1 {
            Tensor::cat(vec![own, act.narrow(1, 2, (m - 1) * 2)], 1)
        } else {
            own
        };
        let q_pi = self.critic.forward(obs, joint);
        let actor_loss = q_pi.mean().neg() + pre.powi_scalar(2).mean() * mc.action_reg;
        let mut grads = GradientsParams::from_grads(actor_loss.backward(), &self.actor);
        clip_global_norm(&self.actor, &mut grads, mc.grad_clip);
        self.actor = self
            .actor_optim
            .step(mc.actor_lr, self.actor.clone(), grads);

        // 3. Targets.
        self.target_actor = soft_update(self.target_actor.clone(), &self.actor, mc.tau);
        self.target_critic = soft_update(self.target_critic.clone(), &self.critic, mc.tau);
        self.updates += 1;
        UpdateStats {
            critic_loss: loss_value,
            mean_q,
        }
    }

    /// The actor without gradients.
    pub fn actor_valid(&self) -> PilotActor {
        self.actor.valid()
    }
}

/// Trains a pilot for `episodes` navigation episodes (seeds `seed`, `seed + 1`, ...)
/// on `scenario`'s map with its 2N robots. `on_episode` sees each episode's progress
/// and returns false to stop early.
pub fn train(
    scenario: &Arc<Scenario>,
    cfg: &LowLevelConfig,
    episodes: u64,
    seed: u64,
    device: &Device,
    mut on_episode: impl FnMut(&TrainProgress) -> bool,
) -> Result<Trained, LearnError> {
    let start = Instant::now();
    let robot = scenario.cfg.robot.clone();
    let dt = scenario.cfg.world.dt;
    let spec = cfg.observation.clone();
    let f = spec.features();
    let m = scenario.rows();
    let mc = &cfg.maddpg;
    let mut learner = Maddpg::new(cfg.clone(), m, device, seed);
    let untrained = learner.actor_valid();
    let mut replay = Replay::new(mc.buffer, m, f);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(7);
    let mut env = NavEnv::new(scenario.clone(), cfg.task.clone(), NavGoals::Random);
    let mut pilot = LearnedPilot::from_actor(&untrained, spec.clone(), robot.clone());
    let total_steps = (episodes * cfg.task.steps as u64).max(1);
    // The exploration noise's std, decayed linearly over the run's env steps.
    let noise_at = |steps: u64| {
        let frac = (steps as f32 / total_steps as f32).min(1.0);
        mc.noise_start + (mc.noise_end - mc.noise_start) * frac
    };
    let (mut obs, mut next) = (Vec::new(), Vec::new());
    let mut env_steps = 0u64;
    let mut window = Window {
        steps: Default::default(),
    };
    for e in 0..episodes {
        let goals = if rng.random::<f32>() < mc.macro_share {
            NavGoals::Macro
        } else {
            NavGoals::Random
        };
        env.set_mode(goals);
        env.reset(seed.wrapping_add(e))?;
        env.observe(&spec, &mut obs);
        let mut last = UpdateStats::default();
        loop {
            let noise = noise_at(env_steps);
            let base: Vec<[f32; 2]> = match (env_steps < mc.warmup_steps, mc.warmup) {
                (true, Warmup::Random) => (0..m)
                    .map(|_| [rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)])
                    .collect(),
                (true, Warmup::Planner) => env
                    .planner_commands()
                    .into_iter()
                    .map(|c| unit_from_command(c, &robot))
                    .collect(),
                (false, _) => pilot.unit_actions(&obs),
            };
            let units: Vec<[f32; 2]> = base
                .into_iter()
                .map(|a| {
                    [
                        (a[0] + noise * gauss(&mut rng)).clamp(-1.0, 1.0),
                        (a[1] + noise * gauss(&mut rng)).clamp(-1.0, 1.0),
                    ]
                })
                .collect();
            let commands: Vec<Command> = units
                .iter()
                .map(|a| command_from_unit(a[0], a[1], &robot))
                .collect();
            // The action stored is the command as the robot took it.
            let taken: Vec<[f32; 2]> = commands
                .iter()
                .map(|c| unit_from_command(*c, &robot))
                .collect();
            let step = env.step(&commands)?;
            env.observe(&spec, &mut next);
            window.steps.push_back((
                obs.clone(),
                taken,
                step.rewards.clone(),
                step.arrived.clone(),
            ));
            if window.steps.len() >= mc.nstep {
                window.emit(mc.gamma, &next, &mut replay);
            }
            if step.done {
                // The episode's end is a truncation: the last steps bootstrap from the
                // final observation over shorter windows.
                while !window.steps.is_empty() {
                    window.emit(mc.gamma, &next, &mut replay);
                }
            }
            std::mem::swap(&mut obs, &mut next);
            env_steps += 1;
            if env_steps >= mc.warmup_steps
                && replay.len >= mc.batch.min(replay.cap)
                && env_steps.is_multiple_of(mc.update_every)
            {
                let batch = replay.sample(mc.batch, &mut rng);
                last = learner.update(&batch);
                pilot =
                    LearnedPilot::from_actor(&learner.actor_valid(), spec.clone(), robot.clone());
            }
            if step.done {
                break;
            }
        }
        let stats = NavReport::from_stats(&env.take_stats(), dt);
        let progress = TrainProgress {
            episode: e + 1,
            episodes,
            goals: match goals {
                NavGoals::Random => "random".into(),
                NavGoals::Macro => "macro".into(),
            },
            env_steps,
            updates: learner.updates,
            noise: noise_at(env_steps),
            success_rate: stats.success_rate,
            collisions_per_robot_minute: stats.collisions_per_robot_minute,
            mean_reward: stats.mean_reward,
            critic_loss: last.critic_loss,
            mean_q: last.mean_q,
            seconds: start.elapsed().as_secs_f64(),
        };
        if !on_episode(&progress) {
            break;
        }
    }
    Ok(Trained {
        actor: learner.actor_valid(),
        untrained,
        env_steps,
        updates: learner.updates,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// A low level measured on `cfg.eval`'s held-out navigation episodes (random goals):
/// the planner when `pilot` is None.
pub fn evaluate(
    scenario: &Arc<Scenario>,
    cfg: &LowLevelConfig,
    pilot: Option<&dyn Pilot>,
) -> Result<NavReport, LearnError> {
    evaluate_on(scenario, cfg, pilot, NavGoals::Random)
}

/// [`evaluate`] with the subgoals of `goals` (the macro-actions' have no success rate).
pub fn evaluate_on(
    scenario: &Arc<Scenario>,
    cfg: &LowLevelConfig,
    pilot: Option<&dyn Pilot>,
    goals: NavGoals,
) -> Result<NavReport, LearnError> {
    let mut obs = Vec::new();
    let stats = run_tasks(
        scenario,
        &cfg.task,
        goals,
        cfg.eval.seed,
        cfg.eval.episodes,
        |env| match pilot {
            None => env.planner_commands(),
            Some(p) => {
                env.observe(p.spec(), &mut obs);
                let mut out = vec![Command::default(); env.robots()];
                p.commands(&obs, &mut out);
                out
            }
        },
    )?;
    Ok(NavReport::from_stats(&stats, scenario.cfg.world.dt))
}

/// The held-out comparison of a trained pilot with the planner and its untrained start.
pub fn compare(
    scenario: &Arc<Scenario>,
    cfg: &LowLevelConfig,
    trained: &Trained,
) -> Result<LowLevelReport, LearnError> {
    let robot = scenario.cfg.robot.clone();
    let spec = cfg.observation.clone();
    let learned = LearnedPilot::from_actor(&trained.actor, spec.clone(), robot.clone());
    let untrained = LearnedPilot::from_actor(&trained.untrained, spec, robot);
    let planner = evaluate(scenario, cfg, None)?;
    let learned = evaluate(scenario, cfg, Some(&learned))?;
    let untrained = evaluate(scenario, cfg, Some(&untrained))?;
    let ratio = |a: f64, b: f64| (b > 0.0).then(|| a / b);
    Ok(LowLevelReport {
        scenario: scenario.name.clone(),
        episodes: cfg.eval.episodes,
        seed: cfg.eval.seed,
        time_ratio: learned
            .time_to_goal_s
            .zip(planner.time_to_goal_s)
            .and_then(|(a, b)| ratio(a, b)),
        collision_ratio: ratio(
            learned.collisions_per_robot_minute,
            planner.collisions_per_robot_minute,
        ),
        planner,
        learned,
        untrained,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn n_step_windows_stop_at_an_arrival_and_shorten_at_the_end() {
        // Two agents, one feature; three steps, agent 1 reaches its goal at the second.
        let mut replay = Replay::new(8, 2, 1);
        let mut w = Window {
            steps: Default::default(),
        };
        let g = 0.5;
        let step = |k: f32, arrived1: bool| {
            (
                vec![k, 10.0 + k],
                vec![[k, 0.0], [0.0, k]],
                vec![-(k + 1.0), -2.0 * (k + 1.0)],
                vec![false, arrived1],
            )
        };
        w.steps.push_back(step(0.0, false));
        w.steps.push_back(step(1.0, true));
        w.steps.push_back(step(2.0, false));
        // A full window of 3 from step 0, towards the observation after step 2.
        w.emit(g, &[3.0, 13.0], &mut replay);
        // Agent 0: -1 + 0.5 x -2 + 0.25 x -3, bootstrap 0.125. Agent 1: -2 + 0.5 x -4,
        // then its arrival ends the sum: no bootstrap.
        assert_eq!(&replay.rew[0..2], &[-2.75, -4.0]);
        assert_eq!(&replay.disc[0..2], &[0.125, 0.0]);
        assert_eq!(&replay.obs[0..2], &[0.0, 10.0]);
        assert_eq!(&replay.next_obs[0..2], &[3.0, 13.0]);
        assert_eq!(&replay.act[0..4], &[0.0, 0.0, 0.0, 0.0]);
        // The episode ends: the remaining steps emit over shorter windows.
        w.emit(g, &[3.0, 13.0], &mut replay);
        w.emit(g, &[3.0, 13.0], &mut replay);
        assert!(w.steps.is_empty());
        // From step 1: agent 0 -2 + 0.5 x -3, discount 0.25; agent 1 arrives at once.
        assert_eq!(&replay.rew[2..4], &[-3.5, -4.0]);
        assert_eq!(&replay.disc[2..4], &[0.25, 0.0]);
        // From step 2: one step, discount 0.5 for both.
        assert_eq!(&replay.rew[4..6], &[-3.0, -6.0]);
        assert_eq!(&replay.disc[4..6], &[0.5, 0.5]);
        assert_eq!(replay.len, 3);
        // A sample's rows put agent i first.
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let b = replay.sample(64, &mut rng);
        for k in 0..64 {
            let (o, r) = (b.obs[k * 2], b.rew[k]);
            let t = o as usize % 10;
            let i = usize::from(o >= 10.0);
            assert_eq!(r, replay.rew[t * 2 + i]);
            assert_eq!(
                b.obs[k * 2 + 1],
                replay.obs[t * 2 + (1 - i)],
                "the other agent second"
            );
        }
    }
}

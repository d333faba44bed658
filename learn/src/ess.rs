//! The experience selection scheme (ESS): from an event-driven episode, one joint
//! transition per decision point (a step at which at least one agent starts a new
//! macro-action).
//!
//! At each decision point the collector stores the joint macro observation, in which
//! agents that did not decide keep the observation of their own last decision, the
//! joint macro-action (held actions for them), the mask of agents that decided, the
//! avail masks, the global state and each agent's actor input hidden state; the
//! shared reward summed until the next decision point, the steps elapsed (tau) and
//! whether the episode ended there are filled in when that span closes.

use swarm_sim::{Observation, N_MACRO};

/// One joint transition.
#[derive(Clone, Debug, PartialEq)]
pub struct DecisionPoint {
    /// N x I x n_f, with held rows for agents that did not decide.
    pub obs: Vec<f32>,
    /// Macro-action index per agent (held for agents that did not decide).
    pub actions: Vec<u8>,
    pub decided: Vec<bool>,
    pub alive: Vec<bool>,
    /// Per agent (held for agents that did not decide).
    pub avail: Vec<[bool; N_MACRO]>,
    /// Global state, I x 5.
    pub state: Vec<f32>,
    /// Actor input hidden state of each agent at its last decision (N x d).
    pub h_in: Vec<f32>,
    /// Shared reward summed from this decision point to the next.
    pub reward: f32,
    /// Steps from this decision point to the next (or to the end).
    pub tau: u32,
    /// The episode ended before another decision point.
    pub terminal: bool,
}

/// A whole episode of decision points.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Episode {
    pub points: Vec<DecisionPoint>,
}

/// Builds the decision points of one episode as it is played.
#[derive(Clone, Debug)]
pub struct Collector {
    n: usize,
    obs_len: usize,
    d: usize,
    held_obs: Vec<f32>,
    held_actions: Vec<u8>,
    held_avail: Vec<[bool; N_MACRO]>,
    episode: Episode,
}

impl Collector {
    /// For N agents with observations of `obs_len` floats each and hidden width `d`.
    pub fn new(n: usize, obs_len: usize, d: usize) -> Self {
        Collector {
            n,
            obs_len,
            d,
            held_obs: vec![0.0; n * obs_len],
            held_actions: vec![0; n],
            held_avail: vec![[false; N_MACRO]; n],
            episode: Episode::default(),
        }
    }

    /// A decision point: `actions[i]` is `Some` for the agents that decided now;
    /// `h_in` is every agent's actor input hidden state at its last decision.
    pub fn decision_point(
        &mut self,
        obs: &Observation,
        actions: &[Option<u8>],
        alive: &[bool],
        h_in: &[f32],
    ) {
        debug_assert_eq!(h_in.len(), self.n * self.d);
        for (i, a) in actions.iter().enumerate() {
            if let Some(a) = a {
                let rows = i * self.obs_len..(i + 1) * self.obs_len;
                self.held_obs[rows.clone()].copy_from_slice(&obs.obs[rows]);
                self.held_actions[i] = *a;
                self.held_avail[i] = obs.avail[i];
            }
        }
        self.episode.points.push(DecisionPoint {
            obs: self.held_obs.clone(),
            actions: self.held_actions.clone(),
            decided: actions.iter().map(Option::is_some).collect(),
            alive: alive.to_vec(),
            avail: self.held_avail.clone(),
            state: obs.state.clone(),
            h_in: h_in.to_vec(),
            reward: 0.0,
            tau: 0,
            terminal: false,
        });
    }

    /// One env step's shared reward, credited to the span of the last decision point.
    pub fn step(&mut self, reward: f32) {
        if let Some(p) = self.episode.points.last_mut() {
            p.reward += reward;
            p.tau += 1;
        }
    }

    /// Ends the episode: its last decision point is terminal.
    pub fn finish(mut self) -> Episode {
        if let Some(p) = self.episode.points.last_mut() {
            p.terminal = true;
        }
        self.episode
    }
}

//! The experience selection scheme (ESS), and the two kinds of experience it is
//! compared with, as one collector.
//!
//! - `ess`: one joint transition per decision point (a step at which at least one agent
//!   starts a new macro-action). Agents that did not decide keep the observation, avail
//!   mask and macro-action of their own last decision; the shared reward is summed until
//!   the next decision point and `tau` counts the steps in between.
//! - `per_step`: one joint transition every step, with every live agent's current
//!   observation and current macro-action (held or new) and the step's reward; every
//!   live agent's hidden state advances each step.
//! - `per_agent`: independent transitions, one sequence per agent: from each of its
//!   decisions to its own next one (or its death, or the end of the episode), with the
//!   shared reward summed over its own macro-action and `tau` its own steps.
//!
//! Each point also stores every agent's actor input hidden state (the hidden state that
//! went into its last forward pass at acting time), so sampled sequences start their
//! recurrent unroll where acting was.

use crate::config::Experience;

/// One transition (joint, or one agent's under `per_agent`).
#[derive(Clone, Debug, PartialEq)]
pub struct DecisionPoint {
    /// N x I x n_f: each agent's observation at its last advance (its last decision
    /// under `ess`, the current step under `per_step`).
    pub obs: Vec<f32>,
    /// Action index per agent (held for agents that did not decide).
    pub actions: Vec<u16>,
    /// The agent chose a new action here (the targets' argmax applies to it).
    pub decided: Vec<bool>,
    /// The agent's observation and hidden state advance here (its own transition
    /// starts here): the deciders under `ess`, every live agent under `per_step`.
    pub advanced: Vec<bool>,
    pub alive: Vec<bool>,
    /// N x A avail masks (held with the observation).
    pub avail: Vec<bool>,
    /// Global state, I x 5.
    pub state: Vec<f32>,
    /// Actor input hidden state of each agent (N x d).
    pub h_in: Vec<f32>,
    /// Shared reward summed from this point to the next.
    pub reward: f32,
    /// Steps from this point to the next (or to the end).
    pub tau: u32,
    /// The episode (or, under `per_agent`, the agent's life) ended before another point.
    pub terminal: bool,
    /// The lookahead targets (`train.lookahead_share`), N x A: Q^chase of each action
    /// of an agent that decided here and was played out (`lookahead`), NaN for every
    /// other entry. Empty when no agent of the point was played out.
    pub lookahead: Vec<f32>,
}

/// A whole episode of points.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Episode {
    pub points: Vec<DecisionPoint>,
}

/// Builds the points of one episode as it is played.
#[derive(Clone, Debug)]
pub struct Collector {
    n: usize,
    obs_len: usize,
    d: usize,
    actions: usize,
    experience: Experience,
    held_obs: Vec<f32>,
    held_actions: Vec<u16>,
    held_avail: Vec<bool>,
    episode: Episode,
    /// `per_agent`: each agent's finished transitions and its open one.
    own: Vec<Episode>,
    open: Vec<Option<DecisionPoint>>,
}

/// What the acting loop saw at one point.
pub struct PointInput<'a> {
    /// Every agent's current observation (N x I x n_f).
    pub obs: &'a [f32],
    /// Every agent's current avail mask (N x A).
    pub avail: &'a [bool],
    pub state: &'a [f32],
    /// `Some(action)` for the agents that decided now.
    pub chosen: &'a [Option<u16>],
    /// The agents whose observation and hidden state advanced now.
    pub advanced: &'a [bool],
    pub alive: &'a [bool],
    /// Every agent's actor input hidden state (N x d).
    pub h_in: &'a [f32],
}

impl Collector {
    /// For N agents with observations of `obs_len` floats each, hidden width `d` and
    /// `actions` actions per agent.
    pub fn new(n: usize, obs_len: usize, d: usize, actions: usize, experience: Experience) -> Self {
        Collector {
            n,
            obs_len,
            d,
            actions,
            experience,
            held_obs: vec![0.0; n * obs_len],
            held_actions: vec![0; n],
            held_avail: vec![false; n * actions],
            episode: Episode::default(),
            own: vec![Episode::default(); n],
            open: vec![None; n],
        }
    }

    /// Whether the acting loop must report a point at every step (not only at
    /// decision points).
    pub fn every_step(&self) -> bool {
        self.experience == Experience::PerStep
    }

    /// A point of the episode.
    pub fn point(&mut self, p: PointInput) {
        let (n, len, a, d) = (self.n, self.obs_len, self.actions, self.d);
        debug_assert_eq!(p.h_in.len(), n * d);
        for i in 0..n {
            if p.advanced[i] || p.chosen[i].is_some() {
                self.held_obs[i * len..(i + 1) * len]
                    .copy_from_slice(&p.obs[i * len..(i + 1) * len]);
                self.held_avail[i * a..(i + 1) * a].copy_from_slice(&p.avail[i * a..(i + 1) * a]);
            }
            if let Some(action) = p.chosen[i] {
                self.held_actions[i] = action;
            }
        }
        if self.experience == Experience::PerAgent {
            for i in 0..n {
                let Some(action) = p.chosen[i] else { continue };
                if let Some(prev) = self.open[i].take() {
                    self.own[i].points.push(prev);
                }
                self.open[i] = Some(DecisionPoint {
                    obs: p.obs[i * len..(i + 1) * len].to_vec(),
                    actions: vec![action],
                    decided: vec![true],
                    advanced: vec![true],
                    alive: vec![true],
                    avail: p.avail[i * a..(i + 1) * a].to_vec(),
                    state: p.state.to_vec(),
                    h_in: p.h_in[i * d..(i + 1) * d].to_vec(),
                    reward: 0.0,
                    tau: 0,
                    terminal: false,
                    lookahead: Vec::new(),
                });
            }
            return;
        }
        let advanced: Vec<bool> = (0..n)
            .map(|i| p.advanced[i] || p.chosen[i].is_some())
            .collect();
        self.episode.points.push(DecisionPoint {
            obs: self.held_obs.clone(),
            actions: self.held_actions.clone(),
            decided: p.chosen.iter().map(Option::is_some).collect(),
            advanced,
            alive: p.alive.to_vec(),
            avail: self.held_avail.clone(),
            state: p.state.to_vec(),
            h_in: p.h_in.to_vec(),
            reward: 0.0,
            tau: 0,
            terminal: false,
            lookahead: Vec::new(),
        });
    }

    /// Attaches agent `i`'s lookahead targets (its A action values, NaN where none) to
    /// the point it just decided at: the last point, or its own open transition under
    /// `per_agent`.
    pub fn lookahead(&mut self, i: usize, values: &[f32]) {
        let a = self.actions;
        debug_assert_eq!(values.len(), a);
        let (point, row) = if self.experience == Experience::PerAgent {
            (self.open[i].as_mut(), 0)
        } else {
            (self.episode.points.last_mut(), i)
        };
        let Some(p) = point else { return };
        if p.lookahead.is_empty() {
            p.lookahead = vec![f32::NAN; p.actions.len() * a];
        }
        p.lookahead[row * a..(row + 1) * a].copy_from_slice(values);
    }

    /// One env step's shared reward, credited to the span of the last point (and,
    /// under `per_agent`, to each agent's open transition); `alive_after` closes the
    /// transitions of agents that died in the step.
    pub fn step(&mut self, reward: f32, alive_after: &[bool]) {
        if let Some(p) = self.episode.points.last_mut() {
            p.reward += reward;
            p.tau += 1;
        }
        for ((open, own), &alive) in self.open.iter_mut().zip(&mut self.own).zip(alive_after) {
            if let Some(p) = open.as_mut() {
                p.reward += reward;
                p.tau += 1;
                if !alive {
                    p.terminal = true;
                    own.points.extend(open.take());
                }
            }
        }
    }

    /// Ends the episode: its last point (each agent's last transition under
    /// `per_agent`) is terminal. Returns the episodes for the replay buffer: one joint
    /// episode, or one per agent under `per_agent`.
    pub fn finish(mut self) -> Vec<Episode> {
        if self.experience == Experience::PerAgent {
            for i in 0..self.n {
                if let Some(mut p) = self.open[i].take() {
                    p.terminal = true;
                    self.own[i].points.push(p);
                }
            }
            return self
                .own
                .into_iter()
                .filter(|e| !e.points.is_empty())
                .collect();
        }
        if let Some(p) = self.episode.points.last_mut() {
            p.terminal = true;
        }
        vec![self.episode]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A point where agent 1 of 2 decides action 3 (agent 0 holds), 4 actions each.
    fn point(c: &mut Collector) {
        c.point(PointInput {
            obs: &[0.0, 1.0],
            avail: &[true; 8],
            state: &[0.5],
            chosen: &[None, Some(3)],
            advanced: &[false, true],
            alive: &[true, true],
            h_in: &[0.0, 0.0],
        });
        c.step(1.0, &[true, true]);
    }

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn lookahead_values_attach_to_the_deciding_agents_row_of_its_point() {
        let nan = f32::NAN;
        let g = [1.0, nan, 2.5, -3.0];
        // Joint points: the last point, row of agent 1, NaN in agent 0's row.
        let mut c = Collector::new(2, 1, 1, 4, Experience::Ess);
        point(&mut c);
        point(&mut c);
        c.lookahead(1, &g);
        let ep = c.finish().remove(0);
        assert!(ep.points[0].lookahead.is_empty(), "no playout at point 0");
        assert_eq!(
            bits(&ep.points[1].lookahead),
            bits(&[nan, nan, nan, nan, 1.0, nan, 2.5, -3.0])
        );
        // Per agent: the agent's own open transition, its only row.
        let mut c = Collector::new(2, 1, 1, 4, Experience::PerAgent);
        point(&mut c);
        c.lookahead(1, &g);
        point(&mut c);
        let own = c.finish();
        assert_eq!(own.len(), 1, "only agent 1 decided");
        assert_eq!(bits(&own[0].points[0].lookahead), bits(&g));
        assert!(own[0].points[1].lookahead.is_empty());
    }
}

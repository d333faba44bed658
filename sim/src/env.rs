//! The env contract for learning: `reset` and `step` return everything learning needs
//! (per-agent macro observations, global state, avail masks, who must decide, the
//! shared reward, per-agent ended flags and durations, done, outcome and per-step
//! info), so that learning never re-derives a rule. Pure and seeded: one seed fixes
//! the layout, the search points and the noise.

use crate::combat::{self, Launch};
use crate::config::Timing;
use crate::dynamics::{self, Command};
use crate::expert;
use crate::lowlevel::{self, LowLevel};
use crate::macro_action::{self, avail, ends, MacroAction, Sight, N_MACRO};
use crate::perception::{self, obs_features, Perception, STATE_FEATURES};
use crate::planner;
use crate::record::{Frame, Recording, RECORDING_VERSION};
use crate::spawn;
use crate::state::{Layout, Scenario, Team, World};
use crate::SimError;
use nalgebra::Point2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Who controls a team.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Control {
    /// Macro-actions chosen from outside through `step` (blue only).
    Agents,
    /// The expert system.
    Expert,
    /// Robots hold still (they still fire by the combat rules): for scripted tests.
    Idle,
}

/// The end of an episode, for blue.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Win,
    Draw,
    Loss,
}

impl Outcome {
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Win => "win",
            Outcome::Draw => "draw",
            Outcome::Loss => "loss",
        }
    }

    /// Win 2, draw 1, loss 0: outcomes ordered by what blue prefers.
    pub fn rank(self) -> i32 {
        match self {
            Outcome::Win => 2,
            Outcome::Draw => 1,
            Outcome::Loss => 0,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EnvOptions {
    pub blue: Control,
    pub red: Control,
    /// Keep a [`Recording`] of every episode.
    pub record: bool,
}

impl Default for EnvOptions {
    fn default() -> Self {
        EnvOptions {
            blue: Control::Agents,
            red: Control::Expert,
            record: false,
        }
    }
}

/// What blue agents observe at a step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Observation {
    /// Macro observations Z_i of the blue agents: N x I x n_f, row-major.
    pub obs: Vec<f32>,
    /// Global state S: I x 5, blue rows first.
    pub state: Vec<f32>,
    /// Avail masks (search, escape, support, chase) per blue agent; all false when dead.
    pub avail: Vec<[bool; N_MACRO]>,
    /// Agents that must choose a macro-action at the next `step`.
    pub must_decide: Vec<bool>,
    /// Targeted avail masks (`macro_actions.targeted`), N x I row-major: agent i may
    /// chase (an enemy row) or support (an ally row) the robot of row r. Empty when
    /// targeting is off.
    pub targets: Vec<bool>,
}

/// Per-step events.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepInfo {
    /// `(shooter, target)` global indices (blue `0..n`, red `n..2n`).
    pub launches: Vec<(usize, usize)>,
    pub hits: Vec<(usize, usize)>,
    /// Robots that died this step.
    pub killed: Vec<usize>,
    /// Per robot (all 2N): a contact was resolved this step.
    pub collisions: Vec<bool>,
    pub blue_alive: usize,
    pub red_alive: usize,
}

/// Everything a step returns.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepOutput {
    pub observation: Observation,
    /// The shared allocation reward r_a.
    pub reward: f32,
    /// Per blue agent: its macro-action ended this step (by its event, a sync
    /// boundary, or death).
    pub ended: Vec<bool>,
    /// Per blue agent: steps its macro-action lasted (meaningful where `ended`).
    pub durations: Vec<u32>,
    /// Per blue agent: the macro-action that ran this step and its subgoal.
    pub macro_actions: Vec<MacroAction>,
    pub subgoals: Vec<Point2<f32>>,
    /// Per blue agent: the planning reward r_p of the low level.
    pub planning_rewards: Vec<f32>,
    pub done: bool,
    pub outcome: Option<Outcome>,
    pub info: StepInfo,
}

/// One battle.
#[derive(Clone, Debug)]
pub struct Env {
    world: World,
    opts: EnvOptions,
    rng: ChaCha8Rng,
    seed: u64,
    step: u32,
    done: bool,
    outcome: Option<Outcome>,
    last_obs: Observation,
    prev_diff: i64,
    recording: Option<Recording>,
    // Reused buffers of the hot path.
    launches: Vec<Launch>,
    prev_p: Vec<Point2<f32>>,
    sights: Vec<Sight>,
    /// `primitive` timing: each blue agent's command for the step being taken.
    primitive: Vec<Command>,
    /// The learned low level's observations of this step.
    pilot_obs: Vec<f32>,
}

/// Seeds of the layout and episode random streams derived from one seed.
fn rng_for(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// Command `k` of the discrete set of `primitive` timing: speed level `k / turns` and
/// turn level `k % turns` of `macro_actions.primitive_speeds` x `primitive_turns`,
/// scaled by `robot.v_max` and `robot.omega_max` (so always within the command bounds).
/// None past the end of the set.
pub fn primitive_command(cfg: &crate::GameConfig, k: usize) -> Option<Command> {
    let m = &cfg.macro_actions;
    let turns = m.primitive_turns.len();
    if turns == 0 || k >= m.primitive_count() {
        return None;
    }
    let cmd = Command {
        v_bar: m.primitive_speeds[k / turns] * cfg.robot.v_max,
        omega_bar: m.primitive_turns[k % turns] * cfg.robot.omega_max,
    };
    Some(cmd.clamped(&cfg.robot))
}

/// Draws the layout that `Env::reset(seed)` uses.
pub fn draw_layout(scenario: &Scenario, seed: u64) -> Result<Layout, SimError> {
    spawn::draw_layout(scenario, &mut rng_for(seed, 1))
}

impl Env {
    pub fn new(scenario: Arc<Scenario>, opts: EnvOptions) -> Result<Env, SimError> {
        if opts.red == Control::Agents {
            return Err(SimError::Scenario(
                "red is the expert team; it cannot take decisions".into(),
            ));
        }
        if let (LowLevel::Learned(dir), None) = (scenario.low_level(), &scenario.pilot) {
            return Err(SimError::Scenario(format!(
                "lowlevel = \"learned:{dir}\" needs its pilot loaded into the scenario (swarm-learn's `lowlevel::attach`)"
            )));
        }
        let world = World {
            scenario,
            robots: Vec::new(),
            perception: Perception::default(),
        };
        Ok(Env {
            world,
            opts,
            rng: rng_for(0, 2),
            seed: 0,
            step: 0,
            done: true,
            outcome: None,
            last_obs: Observation::default(),
            prev_diff: 0,
            recording: None,
            launches: Vec::new(),
            prev_p: Vec::new(),
            sights: Vec::new(),
            primitive: Vec::new(),
            pilot_obs: Vec::new(),
        })
    }

    pub fn scenario(&self) -> &Arc<Scenario> {
        &self.world.scenario
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn options(&self) -> EnvOptions {
        self.opts
    }

    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Steps taken in this episode.
    pub fn steps(&self) -> u32 {
        self.step
    }

    pub fn is_done(&self) -> bool {
        self.done
    }

    pub fn outcome(&self) -> Option<Outcome> {
        self.outcome
    }

    /// The observation after the last `reset` or `step`.
    pub fn observation(&self) -> &Observation {
        &self.last_obs
    }

    /// Observation features per row (n_f).
    pub fn obs_features(&self) -> usize {
        obs_features(&self.world)
    }

    /// Starts an episode with a fresh layout drawn from `seed`.
    pub fn reset(&mut self, seed: u64) -> Result<Observation, SimError> {
        let layout = draw_layout(&self.world.scenario, seed)?;
        self.reset_with_layout(&layout, seed)
    }

    /// Starts an episode from a given layout (a training instance keeps one layout);
    /// `seed` fixes everything else (search points, noise).
    pub fn reset_with_layout(
        &mut self,
        layout: &Layout,
        seed: u64,
    ) -> Result<Observation, SimError> {
        let sc = self.world.scenario.clone();
        if layout.blue.len() != sc.n || layout.red.len() != sc.n {
            return Err(SimError::Scenario(format!(
                "layout has {} blue and {} red robots; the scenario needs {} each",
                layout.blue.len(),
                layout.red.len(),
                sc.n
            )));
        }
        self.world.robots = layout.robots(sc.cfg.robot.vitality);
        self.rng = rng_for(seed, 2);
        self.seed = seed;
        self.step = 0;
        self.done = false;
        self.outcome = None;
        self.prev_diff = 0;
        self.refresh_perception();
        let n = sc.n;
        self.sights = (0..2 * n).map(|i| Sight::of(&self.world, i)).collect();
        let mut obs = Observation::default();
        let decide_now = self.opts.blue == Control::Agents;
        obs.must_decide = vec![decide_now; n];
        self.fill_observation(&mut obs);
        self.recording = self.opts.record.then(|| Recording {
            version: RECORDING_VERSION,
            scenario: sc.name.clone(),
            n,
            seed,
            config: sc.cfg.clone(),
            map: sc.map.clone(),
            frames: vec![Frame::capture(&self.world, 0, vec![], vec![])],
            outcome: None,
        });
        self.last_obs = obs.clone();
        Ok(obs)
    }

    /// The recording of the current (or just finished) episode, if recording is on.
    pub fn recording(&self) -> Option<&Recording> {
        self.recording.as_ref()
    }

    pub fn take_recording(&mut self) -> Option<Recording> {
        self.recording.take()
    }

    /// The recording of the current episode, to attach what the env cannot know (a
    /// learned policy's [`crate::record::Decision`]s) to its frames; its last frame is
    /// the current state.
    pub fn recording_mut(&mut self) -> Option<&mut Recording> {
        self.recording.as_mut()
    }

    /// Turns recording on or off from the next reset on (the current episode keeps
    /// what it has), so one env can record some episodes and not others.
    pub fn set_recording(&mut self, on: bool) {
        self.opts.record = on;
    }

    /// One step under `primitive` timing: `commands[i]` is `Some(k)` (command `k` of
    /// [`primitive_command`]) exactly for the blue agents that must decide (every live
    /// agent, every step).
    pub fn step_primitive(&mut self, commands: &[Option<usize>]) -> Result<StepOutput, SimError> {
        let mut out = StepOutput::default();
        self.step_primitive_into(commands, &mut out)?;
        Ok(out)
    }

    /// [`Env::step_primitive`] into a reused output.
    pub fn step_primitive_into(
        &mut self,
        commands: &[Option<usize>],
        out: &mut StepOutput,
    ) -> Result<(), SimError> {
        if self.done {
            return Err(SimError::Decision("the episode is over; call reset".into()));
        }
        let sc = self.world.scenario.clone();
        if sc.cfg.macro_actions.timing != Timing::Primitive || self.opts.blue != Control::Agents {
            return Err(SimError::Decision(
                "primitive commands need `macro_actions.timing = \"primitive\"` and blue agents"
                    .into(),
            ));
        }
        let n = sc.n;
        if commands.len() != n {
            return Err(SimError::Decision(format!(
                "expected {n} commands (one per blue agent), got {}",
                commands.len()
            )));
        }
        self.primitive.clear();
        for (i, c) in commands.iter().enumerate() {
            let cmd = match (self.last_obs.must_decide[i], c) {
                (true, Some(k)) => primitive_command(&sc.cfg, *k).ok_or_else(|| {
                    SimError::Decision(format!(
                        "agent {i}: command {k} is outside the {} primitive commands",
                        sc.cfg.macro_actions.primitive_count()
                    ))
                })?,
                (true, None) => {
                    return Err(SimError::Decision(format!(
                        "agent {i} must choose a command at this step"
                    )))
                }
                (false, Some(_)) => {
                    return Err(SimError::Decision(format!("agent {i} is dead")));
                }
                (false, None) => Command::default(),
            };
            self.primitive.push(cmd);
        }
        self.advance(out)
    }

    /// One step. `decisions[i]` must be `Some` exactly for the blue agents that must
    /// decide, with an available macro-action; with an expert or idle blue team pass
    /// an empty slice.
    pub fn step(&mut self, decisions: &[Option<MacroAction>]) -> Result<StepOutput, SimError> {
        let mut out = StepOutput::default();
        self.step_into(decisions, &mut out)?;
        Ok(out)
    }

    /// [`Env::step`] into a reused output.
    pub fn step_into(
        &mut self,
        decisions: &[Option<MacroAction>],
        out: &mut StepOutput,
    ) -> Result<(), SimError> {
        self.step_targeted_into(decisions, &[], out)
    }

    /// [`Env::step`] with targeted macro-actions (`macro_actions.targeted`):
    /// `targets[i]`, when `Some(r)`, makes agent i's chase or support follow the robot
    /// of its observation row r, which must be available in
    /// [`Observation::targets`] and of the kind the action needs (an enemy to chase,
    /// an ally to support). An empty `targets` means no agent targets.
    pub fn step_targeted(
        &mut self,
        decisions: &[Option<MacroAction>],
        targets: &[Option<usize>],
    ) -> Result<StepOutput, SimError> {
        let mut out = StepOutput::default();
        self.step_targeted_into(decisions, targets, &mut out)?;
        Ok(out)
    }

    /// [`Env::step_targeted`] into a reused output.
    pub fn step_targeted_into(
        &mut self,
        decisions: &[Option<MacroAction>],
        targets: &[Option<usize>],
        out: &mut StepOutput,
    ) -> Result<(), SimError> {
        if self.done {
            return Err(SimError::Decision("the episode is over; call reset".into()));
        }
        if self.world.cfg().macro_actions.timing == Timing::Primitive
            && self.opts.blue == Control::Agents
        {
            return Err(SimError::Decision(
                "under primitive timing blue takes commands: use step_primitive".into(),
            ));
        }
        self.apply_decisions(decisions, targets)?;
        self.advance(out)
    }

    /// The step itself, once this step's decisions or commands are applied.
    fn advance(&mut self, out: &mut StepOutput) -> Result<(), SimError> {
        let sc = self.world.scenario.clone();
        let n = sc.n;
        let m = 2 * n;
        let cfg = &sc.cfg;

        // 1. Subgoals: macro-actions for blue agents, the expert (or idle) otherwise.
        let blue_groups = (self.opts.red == Control::Expert)
            .then(|| expert::group_centres(&self.world, Team::Blue));
        let red_groups = (self.opts.blue == Control::Expert)
            .then(|| expert::group_centres(&self.world, Team::Red));
        for i in 0..m {
            if !self.world.robots[i].alive {
                continue;
            }
            let team = self.world.robots[i].team;
            let control = if team == Team::Blue {
                self.opts.blue
            } else {
                self.opts.red
            };
            match control {
                Control::Agents if cfg.macro_actions.timing == Timing::Primitive => {
                    let r = &mut self.world.robots[i];
                    r.subgoal = r.p;
                }
                Control::Agents => {
                    let (q, sp) = macro_action::macro_subgoal(&self.world, i, &mut self.rng);
                    let r = &mut self.world.robots[i];
                    r.subgoal = q;
                    r.search_point = sp;
                }
                Control::Expert => {
                    let groups = if team == Team::Red {
                        &blue_groups
                    } else {
                        &red_groups
                    };
                    let (mode, q) =
                        expert::decide(&self.world, i, groups.as_deref().unwrap_or(&[]));
                    let r = &mut self.world.robots[i];
                    if mode != r.macro_action {
                        r.macro_steps = 0;
                    }
                    r.macro_action = mode;
                    r.subgoal = q;
                }
                Control::Idle => {
                    let r = &mut self.world.robots[i];
                    r.subgoal = r.p;
                }
            }
        }

        // 2. Primitive actions from the low level (all from the same snapshot), or
        //    blue's own commands under primitive timing.
        let primitive =
            cfg.macro_actions.timing == Timing::Primitive && self.opts.blue == Control::Agents;
        let mut piloted = Vec::new();
        let mut commands: Vec<Command> = (0..m)
            .map(|i| {
                let r = &self.world.robots[i];
                let idle = (r.team == Team::Blue && self.opts.blue == Control::Idle)
                    || (r.team == Team::Red && self.opts.red == Control::Idle);
                if !r.alive || idle {
                    Command::default()
                } else if r.team == Team::Blue && primitive {
                    self.primitive[i]
                } else if sc.pilot.is_some() {
                    piloted.push(i);
                    Command::default()
                } else {
                    planner::plan(&self.world, i, r.subgoal)
                }
            })
            .collect();
        if let Some(pilot) = &sc.pilot {
            // The learned low level: one batched call for every robot it drives.
            let spec = pilot.spec();
            let f = spec.features();
            self.pilot_obs.resize(piloted.len() * f, 0.0);
            for (k, &i) in piloted.iter().enumerate() {
                let (t, is_goal) =
                    lowlevel::steer_target(&self.world, i, self.world.robots[i].subgoal);
                let out = &mut self.pilot_obs[k * f..(k + 1) * f];
                lowlevel::observe(&self.world, i, t, is_goal, spec, out);
            }
            let mut out = vec![Command::default(); piloted.len()];
            pilot.commands(&self.pilot_obs, &mut out);
            for (&i, c) in piloted.iter().zip(out) {
                commands[i] = c.clamped(&cfg.robot);
            }
        }

        // 3. Launches from the snapshot at step k.
        let mut launches = std::mem::take(&mut self.launches);
        combat::fire_into(&mut self.world, &mut launches);

        // 4. Dynamics and contacts.
        self.prev_p.clear();
        self.prev_p.extend(self.world.robots.iter().map(|r| r.p));
        for (r, cmd) in self.world.robots.iter_mut().zip(&commands) {
            if r.alive {
                dynamics::integrate(r, *cmd, &cfg.robot, cfg.world.dt);
            }
        }
        let mut collisions = vec![false; m];
        dynamics::resolve_contacts(&mut self.world, &mut collisions);

        // 5. Hits (eq. 26) against the positions at k+1, applied simultaneously.
        let mut damage = vec![0u32; m];
        let mut hit_list = Vec::new();
        for l in &launches {
            if combat::hits(l, self.world.robots[l.target].p, cfg.robot.radius) {
                damage[l.target] += 1;
                hit_list.push((l.shooter, l.target));
            }
        }
        let was_alive: Vec<bool> = self.world.robots.iter().map(|r| r.alive).collect();
        let mut killed = Vec::new();
        let (mut red_killed, mut blue_killed) = (0u32, 0u32);
        for (i, r) in self.world.robots.iter_mut().enumerate() {
            if damage[i] == 0 || !r.alive {
                continue;
            }
            r.vitality = r.vitality.saturating_sub(damage[i]);
            if r.vitality == 0 {
                r.alive = false;
                r.v = nalgebra::Vector2::zeros();
                r.omega = 0.0;
                r.engaged = false;
                killed.push(i);
                match r.team {
                    Team::Red => red_killed += 1,
                    Team::Blue => blue_killed += 1,
                }
            }
        }
        self.step += 1;

        // 6. Perception at k+1, then the end events of every agent.
        self.refresh_perception();
        let timing = cfg.macro_actions.timing;
        let sync_now = self.step.is_multiple_of(cfg.macro_actions.n_sync);
        let mut ended = vec![false; n];
        let mut durations = vec![0u32; n];
        for r in self.world.robots.iter_mut() {
            if r.alive {
                r.macro_steps += 1;
            }
        }
        // Chase and escape end on enemies alone; their result decides who is engaged,
        // which the search and support events of allies then read.
        for i in 0..m {
            let enemy_seen = self.world.seen_enemies(i).next().is_some();
            let r = &self.world.robots[i];
            let agent = r.team == Team::Blue && self.opts.blue == Control::Agents;
            // Engaged: chasing or escaping, and its end condition does not hold. A sync
            // decision point ends every macro-action by the clock, not by its condition,
            // so a chaser that still sees its enemy stays engaged there and its allies
            // may choose support (the ablation changes when agents decide, not what
            // they may choose).
            let mut disengaged = false;
            if agent && was_alive[i] {
                let condition = r.macro_action.is_engaging()
                    && if r.target.is_some() {
                        macro_action::target_lost(&self.world, i)
                    } else {
                        ends(
                            r.macro_action,
                            Sight {
                                enemy_seen,
                                engaged_ally_seen: false,
                            },
                        )
                    };
                let by_event = timing == Timing::Event && condition;
                let by_sync = timing == Timing::Sync && sync_now;
                let by_step = timing == Timing::Primitive;
                ended[i] = !r.alive || by_event || by_sync || by_step;
                disengaged = condition || by_step; // (a dead robot is never engaged)
            }
            let engaged = r.alive && r.macro_action.is_engaging() && !disengaged;
            self.world.robots[i].engaged = engaged;
        }
        for i in 0..m {
            self.sights[i] = Sight::of(&self.world, i);
            let r = &self.world.robots[i];
            let agent = r.team == Team::Blue && self.opts.blue == Control::Agents;
            if agent && was_alive[i] && timing == Timing::Event && !r.macro_action.is_engaging() {
                ended[i] = !r.alive
                    || if r.target.is_some() {
                        macro_action::target_lost(&self.world, i)
                    } else {
                        ends(r.macro_action, self.sights[i])
                    };
            }
            if i < n && ended[i] {
                durations[i] = r.macro_steps;
            }
        }

        // 7. Reward, end of episode.
        let diff = i64::from(self.world.vitality_sum(Team::Blue))
            - i64::from(self.world.vitality_sum(Team::Red));
        let mut reward = cfg.reward.scale * (diff - self.prev_diff) as f32
            + cfg.reward.kill_bonus * red_killed as f32
            - cfg.reward.death_penalty * blue_killed as f32;
        self.prev_diff = diff;
        let blue_alive = self.world.alive_count(Team::Blue);
        let red_alive = self.world.alive_count(Team::Red);
        let done = blue_alive == 0 || red_alive == 0 || self.step >= cfg.world.episode_steps;
        let outcome = done.then(|| match blue_alive.cmp(&red_alive) {
            std::cmp::Ordering::Greater => Outcome::Win,
            std::cmp::Ordering::Equal => Outcome::Draw,
            std::cmp::Ordering::Less => Outcome::Loss,
        });
        if outcome == Some(Outcome::Win) {
            reward += cfg.reward.win_bonus;
        }
        self.done = done;
        self.outcome = outcome;

        // 8. Planning reward of the low level, per blue agent.
        let planning_rewards: Vec<f32> = (0..n)
            .map(|i| {
                let r = &self.world.robots[i];
                if !was_alive[i] {
                    return 0.0;
                }
                lowlevel::planning_reward(
                    &cfg.reward,
                    r.subgoal,
                    self.prev_p[i],
                    r.p,
                    collisions[i],
                )
            })
            .collect();

        // 9. Who decides next, and what they observe.
        let obs = &mut out.observation;
        obs.must_decide.clear();
        obs.must_decide.extend((0..n).map(|i| {
            !done
                && self.opts.blue == Control::Agents
                && self.world.robots[i].alive
                && match timing {
                    Timing::Event => ended[i],
                    Timing::Sync => sync_now,
                    Timing::Primitive => true,
                }
        }));
        self.fill_observation(obs);

        let launch_pairs: Vec<(usize, usize)> =
            launches.iter().map(|l| (l.shooter, l.target)).collect();
        if let Some(rec) = self.recording.as_mut() {
            let as_u32 = |&(a, b): &(usize, usize)| [a as u32, b as u32];
            rec.frames.push(Frame::capture(
                &self.world,
                self.step,
                launch_pairs.iter().map(as_u32).collect(),
                hit_list.iter().map(as_u32).collect(),
            ));
            rec.outcome = outcome;
        }

        out.reward = reward;
        out.ended = ended;
        out.durations = durations;
        out.macro_actions = (0..n).map(|i| self.world.robots[i].macro_action).collect();
        out.subgoals = (0..n).map(|i| self.world.robots[i].subgoal).collect();
        out.planning_rewards = planning_rewards;
        out.done = done;
        out.outcome = outcome;
        out.info = StepInfo {
            launches: launch_pairs,
            hits: hit_list,
            killed,
            collisions,
            blue_alive,
            red_alive,
        };
        self.launches = launches;
        self.last_obs.clone_from(&out.observation);
        Ok(())
    }

    fn apply_decisions(
        &mut self,
        decisions: &[Option<MacroAction>],
        targets: &[Option<usize>],
    ) -> Result<(), SimError> {
        let n = self.world.n();
        if self.opts.blue != Control::Agents {
            if decisions.iter().any(Option::is_some) || targets.iter().any(Option::is_some) {
                return Err(SimError::Decision(
                    "blue is not controlled by agents; pass no decisions".into(),
                ));
            }
            return Ok(());
        }
        if decisions.len() != n {
            return Err(SimError::Decision(format!(
                "expected {n} decisions (one per blue agent), got {}",
                decisions.len()
            )));
        }
        for (i, d) in decisions.iter().enumerate() {
            match (self.last_obs.must_decide[i], d) {
                (true, Some(a)) if !self.last_obs.avail[i][a.index()] => {
                    return Err(SimError::Decision(format!(
                        "agent {i}: `{}` is masked (avail {:?})",
                        a.name(),
                        self.last_obs.avail[i]
                    )));
                }
                (true, None) => {
                    return Err(SimError::Decision(format!(
                        "agent {i} must decide at this step"
                    )))
                }
                (false, Some(a)) => {
                    return Err(SimError::Decision(format!(
                        "agent {i} is not at a decision point (got `{}`)",
                        a.name()
                    )))
                }
                _ => {}
            }
        }
        let targets = self.check_targets(decisions, targets)?;
        for (i, d) in decisions.iter().enumerate() {
            if let Some(a) = d {
                let r = &mut self.world.robots[i];
                r.macro_action = *a;
                r.macro_steps = 0;
                r.search_point = None;
                r.engaged = a.is_engaging();
                r.target = targets[i];
            }
        }
        Ok(())
    }

    /// Checks targeted decisions against the last observation and maps each target
    /// row to its robot (global index); all None when `targets` is empty.
    fn check_targets(
        &self,
        decisions: &[Option<MacroAction>],
        targets: &[Option<usize>],
    ) -> Result<Vec<Option<usize>>, SimError> {
        let n = self.world.n();
        if targets.is_empty() {
            return Ok(vec![None; n]);
        }
        if !self.world.cfg().macro_actions.targeted {
            if targets.iter().any(Option::is_some) {
                return Err(SimError::Decision(
                    "targeted macro-actions are off (macro_actions.targeted = false)".into(),
                ));
            }
            return Ok(vec![None; n]);
        }
        if targets.len() != n {
            return Err(SimError::Decision(format!(
                "expected {n} targets (one per blue agent), got {}",
                targets.len()
            )));
        }
        let rows = 2 * n;
        let mut robots = vec![None; n];
        for (i, (t, d)) in targets.iter().zip(decisions).enumerate() {
            let Some(r) = *t else { continue };
            let avail = r < rows && self.last_obs.targets[i * rows + r];
            let j = perception::row_order(&self.world, i).nth(r);
            let kind = j.and_then(|j| macro_action::targeted_action(&self.world, i, j));
            match (d, kind) {
                (Some(a), Some(k)) if avail && *a == k => robots[i] = j,
                _ => {
                    return Err(SimError::Decision(format!(
                        "agent {i}: target row {r} is not available for `{}`",
                        d.map_or("no decision", |a| a.name())
                    )))
                }
            }
        }
        Ok(robots)
    }

    fn refresh_perception(&mut self) {
        let mut p = std::mem::take(&mut self.world.perception);
        p.update(&self.world);
        self.world.perception = p;
    }

    fn fill_observation(&mut self, obs: &mut Observation) {
        let n = self.world.n();
        let rows = 2 * n;
        let nf = obs_features(&self.world);
        let elapsed = self.step as f32 / self.world.cfg().world.episode_steps.max(1) as f32;
        obs.obs.resize(n * rows * nf, 0.0);
        for i in 0..n {
            let slice = &mut obs.obs[i * rows * nf..(i + 1) * rows * nf];
            perception::observe(&self.world, i, elapsed, &mut self.rng, slice);
        }
        obs.state.resize(rows * STATE_FEATURES, 0.0);
        perception::global_state(&self.world, &mut obs.state);
        obs.avail.clear();
        obs.avail.extend((0..n).map(|i| {
            if self.world.robots[i].alive {
                avail(self.sights[i])
            } else {
                [false; N_MACRO]
            }
        }));
        obs.targets.clear();
        if self.world.cfg().macro_actions.targeted {
            obs.targets.resize(n * rows, false);
            for i in (0..n).filter(|&i| self.world.robots[i].alive) {
                macro_action::target_avail(&self.world, i, &mut obs.targets[i * rows..][..rows]);
            }
        }
    }
}

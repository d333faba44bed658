//! The navigation stage of the low level: every robot of both teams drives to a
//! subgoal among the walls and the other moving robots, with no combat. It is where
//! a learned pilot is trained (on the planning reward of eqs. 12-13) and where it is
//! compared with the reactive planner on the same tasks.
//!
//! Subgoals come from one of two sources:
//! - `random`: a chain of free points per robot, each a random distance in
//!   [`goal_min`, `goal_max`] from the previous one (the first from the spawn). The
//!   chain depends on the seed only, never on how the robots drive, so two low levels
//!   face exactly the same goals. A goal is reached within `arrive_radius`; one not
//!   reached in `goal_steps` steps is failed, and the robot moves on to the next.
//! - `macro`: the subgoals the expert's macro-actions produce for both teams, re-planned
//!   every step (chase a robot, escape, support, search): moving goals, never "reached".
//!
//! [`NavTask::steps`] bounds an episode. Steering goes through
//! [`lowlevel::steer_target`], so both low levels head for the same waypoints.
//!
//! [`lowlevel::steer_target`]: crate::lowlevel::steer_target

use crate::dynamics::{self, Command};
use crate::expert;
use crate::lowlevel::{self, ObsSpec};
use crate::macro_action::random_free_point;
use crate::planner;
use crate::state::{Scenario, Team, World};
use crate::SimError;
use nalgebra::{Point2, Vector2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Where the subgoals of a navigation episode come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NavGoals {
    Random,
    Macro,
}

/// The numbers of a navigation task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NavTask {
    /// Steps of one episode.
    pub steps: u32,
    /// Distance range of a random goal from the previous one (m).
    pub goal_min: f32,
    pub goal_max: f32,
    /// A goal nearer than this (centre to goal) is reached (m).
    pub arrive_radius: f32,
    /// A random goal not reached in this many steps is failed.
    pub goal_steps: u32,
}

/// What one navigation step returns, per robot (all 2N, blue first).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NavStep {
    /// The planning reward r_p towards the target the step's command was chosen for.
    pub rewards: Vec<f32>,
    pub collisions: Vec<bool>,
    /// Reached its random goal this step (the end of that goal's task).
    pub arrived: Vec<bool>,
    /// Failed its random goal this step (out of time): a truncation, not an end.
    pub timed_out: Vec<bool>,
    pub done: bool,
}

/// Counts over the episodes a [`NavEnv`] has run since its stats were last taken.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NavStats {
    /// Random goals that were reached or failed (goals still open at an episode's end
    /// are not counted).
    pub goals: u64,
    pub reached: u64,
    /// Steps taken to the reached goals, summed.
    pub steps_to_goal: u64,
    /// Robot-steps with a contact.
    pub collisions: u64,
    pub robot_steps: u64,
    /// Summed planning reward over all robot-steps.
    pub reward: f64,
}

impl NavStats {
    pub fn add(&mut self, o: &NavStats) {
        self.goals += o.goals;
        self.reached += o.reached;
        self.steps_to_goal += o.steps_to_goal;
        self.collisions += o.collisions;
        self.robot_steps += o.robot_steps;
        self.reward += o.reward;
    }

    /// Share of the counted goals reached in time.
    pub fn success_rate(&self) -> f64 {
        if self.goals == 0 {
            0.0
        } else {
            self.reached as f64 / self.goals as f64
        }
    }

    /// Mean steps to a reached goal.
    pub fn mean_steps_to_goal(&self) -> f64 {
        if self.reached == 0 {
            f64::NAN
        } else {
            self.steps_to_goal as f64 / self.reached as f64
        }
    }

    /// Collision steps per robot-minute at step length `dt`.
    pub fn collisions_per_robot_minute(&self, dt: f32) -> f64 {
        let minutes = self.robot_steps as f64 * dt as f64 / 60.0;
        if minutes == 0.0 {
            0.0
        } else {
            self.collisions as f64 / minutes
        }
    }
}

/// One navigation episode at a time; pure and seeded like [`crate::Env`].
#[derive(Clone, Debug)]
pub struct NavEnv {
    world: World,
    task: NavTask,
    mode: NavGoals,
    step: u32,
    /// Per robot: its current goal, its goal chain's random stream, steps on this goal.
    goals: Vec<Point2<f32>>,
    chains: Vec<ChaCha8Rng>,
    on_goal: Vec<u32>,
    /// Per robot: the steering target of this step and whether it is the goal itself.
    targets: Vec<(Point2<f32>, bool)>,
    stats: NavStats,
    prev_p: Vec<Point2<f32>>,
}

impl NavEnv {
    pub fn new(scenario: Arc<Scenario>, task: NavTask, mode: NavGoals) -> NavEnv {
        NavEnv {
            world: World {
                scenario,
                robots: Vec::new(),
                perception: Default::default(),
            },
            task,
            mode,
            step: 0,
            goals: Vec::new(),
            chains: Vec::new(),
            on_goal: Vec::new(),
            targets: Vec::new(),
            stats: NavStats::default(),
            prev_p: Vec::new(),
        }
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn task(&self) -> &NavTask {
        &self.task
    }

    pub fn mode(&self) -> NavGoals {
        self.mode
    }

    pub fn set_mode(&mut self, mode: NavGoals) {
        self.mode = mode;
    }

    /// Robots in the episode (2N).
    pub fn robots(&self) -> usize {
        self.world.robots.len()
    }

    /// Current goals, per robot.
    pub fn goals(&self) -> &[Point2<f32>] {
        &self.goals
    }

    pub fn steps(&self) -> u32 {
        self.step
    }

    /// Starts an episode on the layout `Env::reset(seed)` would draw.
    pub fn reset(&mut self, seed: u64) -> Result<(), SimError> {
        let sc = self.world.scenario.clone();
        let layout = crate::env::draw_layout(&sc, seed)?;
        self.world.robots = layout.robots(sc.cfg.robot.vitality);
        let m = self.world.robots.len();
        self.step = 0;
        self.on_goal = vec![0; m];
        self.chains = (0..m)
            .map(|i| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(100 + i as u64);
                rng
            })
            .collect();
        self.goals = (0..m).map(|i| self.world.robots[i].p).collect();
        for i in 0..m {
            self.goals[i] = self.next_goal(i);
        }
        self.refresh();
        Ok(())
    }

    /// The next goal of robot i's chain: a free point `goal_min..goal_max` from its
    /// previous goal.
    fn next_goal(&mut self, i: usize) -> Point2<f32> {
        let from = self.goals[i];
        let walls = self.world.walls();
        let clearance = 2.0 * self.world.cfg().robot.radius;
        let rng = &mut self.chains[i];
        for _ in 0..1000 {
            let d = rng.random_range(self.task.goal_min..=self.task.goal_max);
            let a = rng.random_range(0.0..std::f32::consts::TAU);
            let q = from + Vector2::new(a.cos(), a.sin()) * d;
            if walls.is_free(q, clearance) {
                return q;
            }
        }
        random_free_point(&self.world, rng, from)
    }

    /// Subgoals (in `macro` mode), then the perception and the steering targets of the
    /// current state.
    fn refresh(&mut self) {
        let mut p = std::mem::take(&mut self.world.perception);
        p.update(&self.world);
        self.world.perception = p;
        if self.mode == NavGoals::Macro {
            let blue = expert::group_centres(&self.world, Team::Blue);
            let red = expert::group_centres(&self.world, Team::Red);
            for i in 0..self.world.robots.len() {
                let groups = match self.world.robots[i].team {
                    Team::Blue => &red,
                    Team::Red => &blue,
                };
                let (mode, q) = expert::decide(&self.world, i, groups);
                let r = &mut self.world.robots[i];
                r.macro_action = mode;
                r.subgoal = q;
                self.goals[i] = q;
            }
        } else {
            for i in 0..self.world.robots.len() {
                self.world.robots[i].subgoal = self.goals[i];
            }
        }
        self.targets = (0..self.world.robots.len())
            .map(|i| lowlevel::steer_target(&self.world, i, self.goals[i]))
            .collect();
    }

    /// Primitive observations of every robot (2N x `spec.features()`) into `out`.
    pub fn observe(&self, spec: &ObsSpec, out: &mut Vec<f32>) {
        let f = spec.features();
        let m = self.world.robots.len();
        out.resize(m * f, 0.0);
        for i in 0..m {
            let (t, is_goal) = self.targets[i];
            lowlevel::observe(
                &self.world,
                i,
                t,
                is_goal,
                spec,
                &mut out[i * f..(i + 1) * f],
            );
        }
    }

    /// The reactive planner's commands for every robot.
    pub fn planner_commands(&self) -> Vec<Command> {
        (0..self.world.robots.len())
            .map(|i| planner::plan(&self.world, i, self.goals[i]))
            .collect()
    }

    /// One step with a command per robot (clamped to the bounds).
    pub fn step(&mut self, commands: &[Command]) -> Result<NavStep, SimError> {
        let m = self.world.robots.len();
        if commands.len() != m {
            return Err(SimError::Scenario(format!(
                "navigation step needs {m} commands (one per robot), got {}",
                commands.len()
            )));
        }
        if self.step >= self.task.steps {
            return Err(SimError::Scenario(
                "the navigation episode is over; call reset".into(),
            ));
        }
        let sc = self.world.scenario.clone();
        let cfg = &sc.cfg;
        self.prev_p.clear();
        self.prev_p.extend(self.world.robots.iter().map(|r| r.p));
        for (r, cmd) in self.world.robots.iter_mut().zip(commands) {
            dynamics::integrate(r, *cmd, &cfg.robot, cfg.world.dt);
        }
        let mut out = NavStep {
            collisions: vec![false; m],
            arrived: vec![false; m],
            timed_out: vec![false; m],
            ..NavStep::default()
        };
        dynamics::resolve_contacts(&mut self.world, &mut out.collisions);
        self.step += 1;
        out.rewards = (0..m)
            .map(|i| {
                lowlevel::planning_reward(
                    &cfg.reward,
                    self.targets[i].0,
                    self.prev_p[i],
                    self.world.robots[i].p,
                    out.collisions[i],
                )
            })
            .collect();
        for i in 0..m {
            self.stats.robot_steps += 1;
            self.stats.collisions += out.collisions[i] as u64;
            self.stats.reward += out.rewards[i] as f64;
        }
        if self.mode == NavGoals::Random {
            for i in 0..m {
                self.on_goal[i] += 1;
                let reached =
                    (self.goals[i] - self.world.robots[i].p).norm() <= self.task.arrive_radius;
                if reached || self.on_goal[i] >= self.task.goal_steps {
                    self.stats.goals += 1;
                    if reached {
                        self.stats.reached += 1;
                        self.stats.steps_to_goal += self.on_goal[i] as u64;
                        out.arrived[i] = true;
                    } else {
                        out.timed_out[i] = true;
                    }
                    self.on_goal[i] = 0;
                    self.goals[i] = self.next_goal(i);
                }
            }
        }
        out.done = self.step >= self.task.steps;
        self.refresh();
        Ok(out)
    }

    /// The counts since the last call, reset to zero.
    pub fn take_stats(&mut self) -> NavStats {
        std::mem::take(&mut self.stats)
    }
}

/// Runs `episodes` navigation episodes (seeds `seed`, `seed + 1`, ...) with commands
/// from `drive` (given the env, it returns one command per robot) and returns the
/// counts.
pub fn run_tasks(
    scenario: &Arc<Scenario>,
    task: &NavTask,
    mode: NavGoals,
    seed: u64,
    episodes: u64,
    mut drive: impl FnMut(&NavEnv) -> Vec<Command>,
) -> Result<NavStats, SimError> {
    let mut env = NavEnv::new(scenario.clone(), task.clone(), mode);
    let mut stats = NavStats::default();
    for e in 0..episodes {
        env.reset(seed.wrapping_add(e))?;
        loop {
            let cmds = drive(&env);
            if env.step(&cmds)?.done {
                break;
            }
        }
        stats.add(&env.take_stats());
    }
    Ok(stats)
}

/// A random command within the bounds (for tests and exploration baselines).
pub fn random_command(rng: &mut impl Rng, robot: &crate::config::RobotConfig) -> Command {
    lowlevel::command_from_unit(
        rng.random_range(-1.0..=1.0),
        rng.random_range(-1.0..=1.0),
        robot,
    )
}

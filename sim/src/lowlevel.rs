//! The low level's interface (game.md, Low level): the primitive observation o_i, the
//! planning reward of eqs. 12-13, and the [`Pilot`] trait through which a learned
//! policy replaces the reactive planner. The game knows no learning: a pilot is
//! anything that maps primitive observations to commands; `swarm-learn` provides the
//! MADDPG one and attaches it to a scenario (`lowlevel = "learned:DIR"`).
//!
//! Both low levels steer to the same point: the subgoal when it is in sight, else the
//! next waypoint of the route around the walls ([`steer_target`]). The route is
//! geometry shared by both; what a pilot replaces is the reactive part (the potential
//! field and the heading controller).

use crate::config::{RewardConfig, RobotConfig};
use crate::dynamics::Command;
use crate::state::World;
use nalgebra::{Point2, Rotation2, Vector2};
use serde::{Deserialize, Serialize};
use std::fmt::Debug;

/// Features of the target in o_i: bearing (cos, sin) in the body frame, distance over
/// `goal_range` (at most 1), and 1 when the target is the subgoal itself (not a waypoint).
pub const GOAL_FEATURES: usize = 4;
/// Own motion in o_i: body-frame forward and lateral velocity over v_max, omega over
/// omega_max.
pub const SELF_FEATURES: usize = 3;
/// Per neighbour in o_i: position and velocity relative to i in i's body frame (over
/// `neighbour_range` and v_max), and 1 for a present row.
pub const NEIGHBOUR_FEATURES: usize = 5;

/// The layout of the primitive observation. A learned pilot is trained with one and
/// carries it, so the game builds exactly the input the pilot was trained on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObsSpec {
    /// Wall range rays, evenly spaced around the body, the first along the heading.
    pub rays: usize,
    /// Range of a wall ray from the robot's centre (m).
    pub ray_range: f32,
    /// The nearest live robots (of both teams) in the observation.
    pub neighbours: usize,
    /// Robots farther than this (centre to centre) are not observed (m).
    pub neighbour_range: f32,
    /// Distance scale of the target features (m).
    pub goal_range: f32,
}

impl ObsSpec {
    /// Length of one primitive observation.
    pub fn features(&self) -> usize {
        GOAL_FEATURES + SELF_FEATURES + self.rays + self.neighbours * NEIGHBOUR_FEATURES
    }
}

/// A low-level policy: primitive observations in, commands out. Deterministic (the same
/// observations give the same commands), so battles stay seeded.
pub trait Pilot: Send + Sync + Debug {
    /// The observation layout the pilot reads.
    fn spec(&self) -> &ObsSpec;
    /// Commands of k robots from their observations (k x `spec().features()`, row-major).
    /// Every command is within the robot's command bounds.
    fn commands(&self, obs: &[f32], out: &mut [Command]);
}

/// Which low level drives the robots: `lowlevel = "planner" | "learned:DIR"`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LowLevel {
    Planner,
    /// A pilot saved by `swarm train-lowlevel` in this folder.
    Learned(String),
}

impl LowLevel {
    /// Parses the config value; the error says what is allowed.
    pub fn parse(value: &str) -> Result<LowLevel, String> {
        if value == "planner" {
            return Ok(LowLevel::Planner);
        }
        match value.strip_prefix("learned:") {
            Some(dir) if !dir.trim().is_empty() => Ok(LowLevel::Learned(dir.to_string())),
            _ => Err(format!(
                "must be \"planner\" or \"learned:DIR\" (a folder written by `swarm train-lowlevel`), got \"{value}\""
            )),
        }
    }
}

/// Where robot i steers to reach `goal`: the goal itself when in sight (or without a
/// route), otherwise the route's next waypoint. The second value is true when the
/// target is the goal itself.
pub fn steer_target(world: &World, i: usize, goal: Point2<f32>) -> (Point2<f32>, bool) {
    let me = &world.robots[i];
    match &world.scenario.roadmap {
        Some(roadmap) => {
            let reach = world.cfg().planner.waypoint_reach;
            let t = roadmap.next_target(world.walls(), me.p, goal, reach);
            (t, t == goal)
        }
        None => (goal, true),
    }
}

/// Writes robot i's primitive observation for `target` (see [`steer_target`]) into
/// `out` (`spec.features()` values). Walls and the arena border are seen by the rays;
/// other live robots of both teams by distance (no line of sight needed at this range).
pub fn observe(
    world: &World,
    i: usize,
    target: Point2<f32>,
    is_goal: bool,
    spec: &ObsSpec,
    out: &mut [f32],
) {
    debug_assert_eq!(out.len(), spec.features());
    let cfg = world.cfg();
    let me = &world.robots[i];
    let to_body = Rotation2::new(-me.phi);
    let mut k = 0;
    let mut put = |v: f32, k: &mut usize| {
        out[*k] = v;
        *k += 1;
    };

    // Target.
    let rel = to_body * (target - me.p);
    let dist = rel.norm();
    let (c, s) = if dist > 1e-6 {
        (rel.x / dist, rel.y / dist)
    } else {
        (1.0, 0.0)
    };
    put(c, &mut k);
    put(s, &mut k);
    put((dist / spec.goal_range).min(1.0), &mut k);
    put(if is_goal { 1.0 } else { 0.0 }, &mut k);

    // Own motion.
    let v = to_body * me.v;
    put(v.x / cfg.robot.v_max, &mut k);
    put(v.y / cfg.robot.v_max, &mut k);
    put(me.omega / cfg.robot.omega_max, &mut k);

    // Wall rays: 1 at the centre, 0 at or past the range.
    for r in 0..spec.rays {
        let a = me.phi + std::f32::consts::TAU * r as f32 / spec.rays as f32;
        let dir = Vector2::new(a.cos(), a.sin());
        let d = world.walls().cast(me.p, dir, spec.ray_range);
        put(d.map_or(0.0, |d| 1.0 - d / spec.ray_range), &mut k);
    }

    // Nearest robots.
    let range2 = spec.neighbour_range * spec.neighbour_range;
    let mut near: Vec<(f32, usize)> = world
        .robots
        .iter()
        .enumerate()
        .filter(|&(j, r)| j != i && r.alive)
        .map(|(j, r)| ((r.p - me.p).norm_squared(), j))
        .filter(|&(d2, _)| d2 < range2)
        .collect();
    near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    for slot in 0..spec.neighbours {
        match near.get(slot) {
            Some(&(_, j)) => {
                let o = &world.robots[j];
                let p = to_body * (o.p - me.p) / spec.neighbour_range;
                let dv = to_body * (o.v - me.v) / cfg.robot.v_max;
                put(p.x, &mut k);
                put(p.y, &mut k);
                put(dv.x, &mut k);
                put(dv.y, &mut k);
                put(1.0, &mut k);
            }
            None => {
                for _ in 0..NEIGHBOUR_FEATURES {
                    put(0.0, &mut k);
                }
            }
        }
    }
    debug_assert_eq!(k, spec.features());
}

/// The planning reward of eqs. 12-13 for one robot and one step:
/// r_p = eps_p r_pt + (1 - eps_p) r_pa, with r_pt = -|q - p[k+1]| / |q - p[k]| (0 when
/// the robot already stood on q) and r_pa = the collision penalty on a collision step.
pub fn planning_reward(
    cfg: &RewardConfig,
    q: Point2<f32>,
    before: Point2<f32>,
    after: Point2<f32>,
    collided: bool,
) -> f32 {
    let d0 = (q - before).norm();
    let r_pt = if d0 > 1e-3 {
        -(q - after).norm() / d0
    } else {
        0.0
    };
    let r_pa = if collided { cfg.collision_penalty } else { 0.0 };
    cfg.eps_p * r_pt + (1.0 - cfg.eps_p) * r_pa
}

/// Maps a unit action in [-1, 1]^2 (a tanh output) to a command within the bounds:
/// v_bar = (a_0 + 1) / 2 v_max, omega_bar = a_1 omega_max.
pub fn command_from_unit(a0: f32, a1: f32, robot: &RobotConfig) -> Command {
    let a0 = if a0.is_finite() {
        a0.clamp(-1.0, 1.0)
    } else {
        -1.0
    };
    let a1 = if a1.is_finite() {
        a1.clamp(-1.0, 1.0)
    } else {
        0.0
    };
    Command {
        v_bar: (a0 + 1.0) * 0.5 * robot.v_max,
        omega_bar: a1 * robot.omega_max,
    }
    .clamped(robot)
}

/// The inverse of [`command_from_unit`] (for storing the planner's commands as actions).
pub fn unit_from_command(cmd: Command, robot: &RobotConfig) -> [f32; 2] {
    [
        (2.0 * cmd.v_bar / robot.v_max - 1.0).clamp(-1.0, 1.0),
        (cmd.omega_bar / robot.omega_max).clamp(-1.0, 1.0),
    ]
}

//! The physical state of a battle: robots of both teams on a map, and what each
//! robot sees. `World` is the one struct every rule reads from.

use crate::config::GameConfig;
use crate::geometry::Walls;
use crate::macro_action::MacroAction;
use crate::map::Map;
use crate::perception::Perception;
use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::sync::Arc;

/// The two teams. Blue learns; red is the expert system.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Team {
    Blue,
    Red,
}

impl Team {
    pub fn other(self) -> Team {
        match self {
            Team::Blue => Team::Red,
            Team::Red => Team::Blue,
        }
    }
}

/// One robot: its dynamic state (eqs. 1-4), combat state and current macro-action.
#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    pub team: Team,
    /// Position p (m).
    pub p: Point2<f32>,
    /// World-frame velocity v_f (m/s).
    pub v: Vector2<f32>,
    /// Heading phi (rad), kept in (-pi, pi].
    pub phi: f32,
    /// Angular velocity omega (rad/s).
    pub omega: f32,
    pub vitality: u32,
    pub alive: bool,
    /// Steps left until the missile is loaded again (0: loaded).
    pub reload: u32,
    /// Current macro-action (blue), or the expert's current mode (red).
    pub macro_action: MacroAction,
    /// Steps the current macro-action has run.
    pub macro_steps: u32,
    /// Current subgoal q.
    pub subgoal: Point2<f32>,
    /// The search point of a running search.
    pub search_point: Option<Point2<f32>>,
    /// True while chasing or escaping (what allies' support and search events look at).
    pub engaged: bool,
    /// The robot a targeted chase or support follows (`macro_actions.targeted`); None
    /// for the plain macro-actions, whose target is the rule's (weakest, then nearest).
    pub target: Option<usize>,
}

impl Robot {
    pub fn new(team: Team, pose: Pose, vitality: u32) -> Self {
        let p = Point2::new(pose.x, pose.y);
        Robot {
            team,
            p,
            v: Vector2::zeros(),
            phi: pose.phi,
            omega: 0.0,
            vitality,
            alive: true,
            reload: 0,
            macro_action: MacroAction::Search,
            macro_steps: 0,
            subgoal: p,
            search_point: None,
            engaged: false,
            target: None,
        }
    }

    /// Unit vector of the heading.
    pub fn forward(&self) -> Vector2<f32> {
        Vector2::new(self.phi.cos(), self.phi.sin())
    }
}

/// A robot's initial position and heading.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub x: f32,
    pub y: f32,
    pub phi: f32,
}

/// An initial layout: blue poses, then red poses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Layout {
    pub blue: Vec<Pose>,
    pub red: Vec<Pose>,
}

impl Layout {
    /// The robots at the start of an episode: blue `0..n`, then red, at full vitality.
    pub fn robots(&self, vitality: u32) -> Vec<Robot> {
        self.blue
            .iter()
            .map(|&p| Robot::new(Team::Blue, p, vitality))
            .chain(self.red.iter().map(|&p| Robot::new(Team::Red, p, vitality)))
            .collect()
    }
}

/// The static part of a scenario: profile + map + N, shared by all envs built from it.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub name: String,
    pub cfg: GameConfig,
    pub map: Map,
    pub walls: Walls,
    /// Waypoint routes around the walls for the planner (None when `planner.route` is off).
    pub roadmap: Option<crate::route::Roadmap>,
    /// Robots per team.
    pub n: usize,
    /// The learned low level when the config says `lowlevel = "learned:DIR"` (attached
    /// by whoever loads it, see [`Scenario::with_pilot`]); None for the planner.
    pub pilot: Option<Arc<dyn crate::lowlevel::Pilot>>,
}

impl Scenario {
    /// Builds a scenario; the map is the one the config names unless `map` is given.
    pub fn new(
        name: &str,
        cfg: GameConfig,
        map: Option<Map>,
        n: usize,
    ) -> Result<Arc<Self>, crate::SimError> {
        if n == 0 || n > 1000 {
            return Err(crate::SimError::Scenario(format!(
                "`{name}`: robots per team must be in [1, 1000], got {n}"
            )));
        }
        let map = match map {
            Some(m) => m,
            None => Map::load(&cfg.world.map)?,
        };
        let walls = Walls::new(&map);
        crate::spawn::check_free_space(&map, &walls, cfg.robot.radius)?;
        let roadmap = cfg.planner.route.then(|| {
            crate::route::Roadmap::new(&walls, cfg.robot.radius, cfg.planner.waypoint_offset)
        });
        Ok(Arc::new(Scenario {
            name: name.to_string(),
            cfg,
            map,
            walls,
            roadmap,
            n,
            pilot: None,
        }))
    }

    /// This scenario driven by `pilot` instead of the planner. Refused when the pilot
    /// reads another observation layout than it can be given.
    pub fn with_pilot(
        &self,
        pilot: Arc<dyn crate::lowlevel::Pilot>,
    ) -> Result<Arc<Self>, crate::SimError> {
        let spec = pilot.spec();
        if spec.rays == 0
            || spec.ray_range <= 0.0
            || spec.neighbour_range <= 0.0
            || spec.goal_range <= 0.0
        {
            return Err(crate::SimError::Scenario(format!(
                "the learned low level has an unusable observation layout: {spec:?}"
            )));
        }
        let mut sc = self.clone();
        sc.pilot = Some(pilot);
        Ok(Arc::new(sc))
    }

    /// The low level the config names.
    pub fn low_level(&self) -> crate::lowlevel::LowLevel {
        crate::lowlevel::LowLevel::parse(&self.cfg.lowlevel)
            .unwrap_or(crate::lowlevel::LowLevel::Planner)
    }

    /// Parses `v4`, `v8`, `v12` or any `vN`.
    pub fn parse_size(name: &str) -> Option<usize> {
        let digits = name.strip_prefix('v').or_else(|| name.strip_prefix('V'))?;
        digits.parse::<usize>().ok().filter(|n| *n > 0)
    }

    /// Rows of an observation matrix and of the global state: I = 2N.
    pub fn rows(&self) -> usize {
        2 * self.n
    }
}

/// The dynamic state of a battle.
#[derive(Clone, Debug)]
pub struct World {
    pub scenario: Arc<Scenario>,
    /// Blue robots `0..n`, then red robots `n..2n`.
    pub robots: Vec<Robot>,
    pub perception: Perception,
}

impl World {
    pub fn cfg(&self) -> &GameConfig {
        &self.scenario.cfg
    }

    pub fn walls(&self) -> &Walls {
        &self.scenario.walls
    }

    pub fn n(&self) -> usize {
        self.scenario.n
    }

    /// Global indices of a team's robots.
    pub fn team_range(&self, team: Team) -> Range<usize> {
        let n = self.n();
        match team {
            Team::Blue => 0..n,
            Team::Red => n..2 * n,
        }
    }

    /// True when robot `i` sees robot `j`.
    pub fn sees(&self, i: usize, j: usize) -> bool {
        self.perception.sees(i, j)
    }

    /// Distance between robots `i` and `j`.
    pub fn dist(&self, i: usize, j: usize) -> f32 {
        (self.robots[j].p - self.robots[i].p).norm()
    }

    /// Seen robots of the other team.
    pub fn seen_enemies(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        self.team_range(self.robots[i].team.other())
            .filter(move |&j| self.sees(i, j))
    }

    /// Seen robots of the own team.
    pub fn seen_allies(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        self.team_range(self.robots[i].team)
            .filter(move |&j| j != i && self.sees(i, j))
    }

    pub fn alive_count(&self, team: Team) -> usize {
        self.team_range(team)
            .filter(|&i| self.robots[i].alive)
            .count()
    }

    pub fn vitality_sum(&self, team: Team) -> u32 {
        self.team_range(team).map(|i| self.robots[i].vitality).sum()
    }
}

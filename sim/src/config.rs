//! The game configuration: every number of `game.md` is a field here. The shipped
//! profiles (`profiles/paper.toml`, `profiles/seed.toml`) are complete documents of
//! this type; no code path looks at a profile's name, only at its values.

use crate::error::ConfigError;
use crate::layers::{check_range, Layers, Validate};
use serde::{Deserialize, Serialize};

/// The built-in profiles, by name.
pub const BUILTIN_PROFILES: &[(&str, &str)] = &[
    ("paper", include_str!("../profiles/paper.toml")),
    ("seed", include_str!("../profiles/seed.toml")),
];

/// Every tunable number of the game.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GameConfig {
    /// The low level that drives every robot: `"planner"` (the reactive planner) or
    /// `"learned:DIR"` (a pilot saved by `swarm train-lowlevel`; `swarm-learn` loads it
    /// into the scenario). Configs written before the switch existed read as `planner`.
    #[serde(default = "default_lowlevel")]
    pub lowlevel: String,
    pub world: WorldConfig,
    pub robot: RobotConfig,
    pub perception: PerceptionConfig,
    pub combat: CombatConfig,
    pub spawn: SpawnConfig,
    pub macro_actions: MacroConfig,
    pub expert: ExpertConfig,
    pub planner: PlannerConfig,
    pub reward: RewardConfig,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldConfig {
    /// Time step `dt` in seconds.
    pub dt: f32,
    /// Episode length `K` in steps.
    pub episode_steps: u32,
    /// A built-in map name (`five-rooms`, `five-rooms-seed`) or a path to a map TOML file.
    pub map: String,
    /// Passes of contact resolution per step (robots, then walls).
    pub collision_iterations: u32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Collision radius `rho_c` (m).
    pub radius: f32,
    /// Maximum commanded body speed `v_max` (m/s).
    pub v_max: f32,
    /// Maximum commanded angular velocity `omega_max` (rad/s).
    pub omega_max: f32,
    /// Translational gain `eps_v` of eq. 9.
    pub eps_v: f32,
    /// Rotational gain `eps_omega` of eq. 10.
    pub eps_omega: f32,
    /// Initial vitality.
    pub vitality: u32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceptionConfig {
    /// Observation radius `rho_o` (m).
    pub rho_o: f32,
    /// Standard deviation of the Gaussian noise on seen positions (m); 0 turns it off.
    pub noise_sigma: f32,
    /// Adds the robot's own reload state as an extra observation feature.
    pub obs_reload: bool,
    /// Adds the episode's elapsed share (step / `world.episode_steps`, on the robot's
    /// own row) as an extra observation feature, after the reload feature: the time
    /// limit makes a decision's value depend on the time left, which the paper's
    /// observation does not show. Absent in configs written before it existed: false.
    #[serde(default)]
    pub obs_time: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CombatConfig {
    /// Attack radius `rho_a` (m).
    pub rho_a: f32,
    /// Half-angle `psi_a` of the attack sector (rad).
    pub psi_a: f32,
    /// Reload time `k_r` in steps.
    pub k_r: u32,
}

/// How the initial layout is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpawnMode {
    /// Blue in the left zone, red in the right zone (paper).
    Zones,
    /// Both teams mixed over the arena on an integer grid (authors' code).
    Grid,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpawnConfig {
    pub mode: SpawnMode,
    /// Width of each team's zone as a fraction of the arena width (`zones`).
    pub zone_fraction: f32,
    /// Minimum blue-red distance `d_min` (m) (`zones`).
    pub d_min: f32,
    /// Minimum same-team distance, in collision radii (`zones`).
    pub team_spacing_radii: f32,
    /// Minimum distance of any two robots (m) (`grid`).
    pub grid_min_distance: f32,
    /// Free margin between a robot's disc and any wall at spawn (m).
    pub wall_margin: f32,
    /// Tries per robot before the spawn is refused with an error.
    pub max_tries: u32,
    /// Swaps the two teams' zones (for the symmetry calibration).
    pub swap_sides: bool,
}

/// When blue agents choose a new macro-action.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Timing {
    /// The event-driven mechanism (EDM): when the agent's own macro-action ends.
    Event,
    /// Every `n_sync` steps, all live agents together, and at no other time.
    Sync,
    /// Every step, every live agent picks a primitive command from the discrete set
    /// `primitive_speeds` x `primitive_turns`: no macro level (the SMARL baseline).
    Primitive,
}

fn default_primitive_speeds() -> Vec<f32> {
    vec![0.0, 0.5, 1.0]
}

fn default_primitive_turns() -> Vec<f32> {
    vec![-1.0, -0.5, 0.0, 0.5, 1.0]
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MacroConfig {
    pub timing: Timing,
    /// Period of `sync` timing, in steps.
    pub n_sync: u32,
    /// Distance at which a search point counts as reached (m).
    pub search_reach: f32,
    /// Look-ahead of the escape subgoal (m).
    pub escape_lookahead: f32,
    /// Walls nearer than this push the escape direction back (m).
    pub escape_wall_range: f32,
    /// `primitive` timing: the commanded speeds, as fractions of `robot.v_max`.
    /// Absent in configs written before it existed: 0, 0.5, 1.
    #[serde(default = "default_primitive_speeds")]
    pub primitive_speeds: Vec<f32>,
    /// `primitive` timing: the commanded turn rates, as fractions of `robot.omega_max`.
    /// Absent in configs written before it existed: -1, -0.5, 0, 0.5, 1.
    #[serde(default = "default_primitive_turns")]
    pub primitive_turns: Vec<f32>,
    /// Targeted macro-actions (paper eq. 21): besides the four macro-actions, blue may
    /// choose "chase enemy j" or "support ally j" for any robot j it sees, which end
    /// when j is no longer seen (or, for support, no longer engaged). The expert is
    /// unchanged. Absent in configs written before it existed: false.
    #[serde(default)]
    pub targeted: bool,
}

impl MacroConfig {
    /// Size of the discrete primitive command set of `primitive` timing.
    pub fn primitive_count(&self) -> usize {
        self.primitive_speeds.len() * self.primitive_turns.len()
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExpertConfig {
    /// Single-linkage distance for grouping the opponents' positions (m).
    pub group_distance: f32,
    /// Extrapolation of the opponents' positions at constant velocity (s).
    pub extrapolate_s: f32,
    /// Chase when cos(own angle-off) >= cos(target's angle-off) - margin.
    pub cos_margin: f32,
    /// While reloading, escape only from opponents within this range (m); farther
    /// ones are handled by the loaded rules. `rho_o` or more: escape from any seen one.
    pub reload_escape_range: f32,
    /// While reloading, escape only when at least this many opponents are within the
    /// escape range (1: from any one).
    pub reload_escape_min_seen: u32,
    /// The chased opponent c minimises distance + weight x vitality (m per vitality
    /// point): 0 picks the nearest; larger values focus fire on weakened robots.
    pub target_vitality_weight: f32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerConfig {
    /// Gain from heading error to commanded angular velocity (1/s).
    pub heading_gain: f32,
    /// Heading prediction horizon that damps the turn (s).
    pub heading_lookahead: f32,
    /// Walls nearer than this (from the disc's edge) repel (m).
    pub wall_influence: f32,
    pub wall_gain: f32,
    /// Share of the wall repulsion turned into sliding along the wall.
    pub tangential_gain: f32,
    /// Robots nearer than this (edge to edge) repel (m).
    pub robot_influence: f32,
    pub robot_gain: f32,
    /// Within this distance of the subgoal the robot slows down (m).
    pub slow_radius: f32,
    /// Route around walls through waypoints when the subgoal is out of sight.
    pub route: bool,
    /// Distance of the waypoints from the wall corners, along both axes (m).
    pub waypoint_offset: f32,
    /// A waypoint nearer than this counts as reached (m).
    pub waypoint_reach: f32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardConfig {
    /// Scale of the vitality-difference allocation reward.
    pub scale: f32,
    /// Bonus per enemy killed.
    pub kill_bonus: f32,
    /// Penalty per blue robot killed (subtracted). With `kill_bonus` equal to it, the
    /// pair pays the change of the alive margin that decides the outcome. Absent in
    /// configs written before it existed: 0.
    #[serde(default)]
    pub death_penalty: f32,
    /// Bonus at the end of a won episode.
    pub win_bonus: f32,
    /// Weight `eps_p` of the subgoal term of the planning reward.
    pub eps_p: f32,
    /// Planning reward `r_pa` on a collision step.
    pub collision_penalty: f32,
}

impl GameConfig {
    /// The `paper` profile.
    pub fn paper() -> Self {
        Self::load("paper", &[]).expect("the shipped paper profile is valid")
    }

    /// Layers of a built-in profile name or a profile file path, ready for overlays.
    pub fn layers(profile: &str) -> Result<Layers, ConfigError> {
        if let Some((_, text)) = BUILTIN_PROFILES.iter().find(|(n, _)| *n == profile) {
            return Layers::from_str(text, &format!("profile {profile}"));
        }
        let path = std::path::Path::new(profile);
        if path.extension().is_some_and(|e| e == "toml") || path.exists() {
            let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Io {
                source_name: profile.to_string(),
                message: e.to_string(),
            })?;
            // A profile file must be complete: check it against the paper profile's keys.
            let mut layers = Layers::from_str(BUILTIN_PROFILES[0].1, "profile paper")?;
            layers.overlay_str(&text, profile)?;
            return Ok(layers);
        }
        let names: Vec<&str> = BUILTIN_PROFILES.iter().map(|(n, _)| *n).collect();
        Err(ConfigError::UnknownProfile(
            profile.to_string(),
            names.join(", "),
        ))
    }

    /// A profile with `key=value` overrides applied.
    pub fn load(profile: &str, overrides: &[String]) -> Result<Self, ConfigError> {
        let mut layers = Self::layers(profile)?;
        for a in overrides {
            layers.set(a)?;
        }
        layers.build()
    }

    /// The config as a TOML document (for run folders and recordings).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a config always serialises")
    }
}

fn default_lowlevel() -> String {
    "planner".to_string()
}

impl Validate for GameConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        crate::lowlevel::LowLevel::parse(&self.lowlevel).map_err(|message| {
            ConfigError::Invalid {
                key: "lowlevel".into(),
                message,
            }
        })?;
        let w = &self.world;
        check_range("world.dt", w.dt, 0.0, 1.0, true)?;
        check_range("world.episode_steps", w.episode_steps, 1, 1_000_000, false)?;
        check_range(
            "world.collision_iterations",
            w.collision_iterations,
            1,
            100,
            false,
        )?;
        if w.map.trim().is_empty() {
            return Err(ConfigError::Invalid {
                key: "world.map".into(),
                message: "must name a map".into(),
            });
        }
        let r = &self.robot;
        check_range("robot.radius", r.radius, 0.0, 10.0, true)?;
        check_range("robot.v_max", r.v_max, 0.0, 100.0, true)?;
        check_range("robot.omega_max", r.omega_max, 0.0, 100.0, true)?;
        check_range("robot.eps_v", r.eps_v, 0.0, 1.0 / w.dt, true)?;
        check_range("robot.eps_omega", r.eps_omega, 0.0, 1.0 / w.dt, true)?;
        check_range("robot.vitality", r.vitality, 1, 1000, false)?;
        let p = &self.perception;
        check_range("perception.rho_o", p.rho_o, 0.0, 10_000.0, true)?;
        check_range("perception.noise_sigma", p.noise_sigma, 0.0, 100.0, false)?;
        let c = &self.combat;
        check_range("combat.rho_a", c.rho_a, 0.0, 10_000.0, true)?;
        check_range("combat.psi_a", c.psi_a, 0.0, std::f32::consts::PI, true)?;
        check_range("combat.k_r", c.k_r, 0, 10_000, false)?;
        let s = &self.spawn;
        check_range("spawn.zone_fraction", s.zone_fraction, 0.0, 0.5, true)?;
        check_range("spawn.d_min", s.d_min, 0.0, 10_000.0, false)?;
        check_range(
            "spawn.team_spacing_radii",
            s.team_spacing_radii,
            2.0,
            100.0,
            false,
        )?;
        check_range(
            "spawn.grid_min_distance",
            s.grid_min_distance,
            2.0 * r.radius,
            10_000.0,
            false,
        )?;
        check_range("spawn.wall_margin", s.wall_margin, 0.0, 100.0, false)?;
        check_range("spawn.max_tries", s.max_tries, 1, 10_000_000, false)?;
        let m = &self.macro_actions;
        check_range("macro_actions.n_sync", m.n_sync, 1, 1_000_000, false)?;
        check_range(
            "macro_actions.search_reach",
            m.search_reach,
            0.0,
            1000.0,
            true,
        )?;
        check_range(
            "macro_actions.escape_lookahead",
            m.escape_lookahead,
            0.0,
            1000.0,
            true,
        )?;
        check_range(
            "macro_actions.escape_wall_range",
            m.escape_wall_range,
            0.0,
            1000.0,
            false,
        )?;
        for (key, levels, lo) in [
            ("macro_actions.primitive_speeds", &m.primitive_speeds, 0.0),
            ("macro_actions.primitive_turns", &m.primitive_turns, -1.0),
        ] {
            check_range(&format!("{key} (count)"), levels.len(), 1, 32, false)?;
            for v in levels {
                check_range(key, *v, lo, 1.0, false)?;
            }
        }
        let e = &self.expert;
        check_range(
            "expert.group_distance",
            e.group_distance,
            0.0,
            10_000.0,
            false,
        )?;
        check_range("expert.extrapolate_s", e.extrapolate_s, 0.0, 100.0, false)?;
        check_range("expert.cos_margin", e.cos_margin, -2.0, 2.0, false)?;
        check_range(
            "expert.reload_escape_range",
            e.reload_escape_range,
            0.0,
            10_000.0,
            false,
        )?;
        check_range(
            "expert.target_vitality_weight",
            e.target_vitality_weight,
            0.0,
            10_000.0,
            false,
        )?;
        let pl = &self.planner;
        check_range("planner.heading_gain", pl.heading_gain, 0.0, 100.0, true)?;
        check_range(
            "planner.heading_lookahead",
            pl.heading_lookahead,
            0.0,
            100.0,
            false,
        )?;
        check_range(
            "planner.wall_influence",
            pl.wall_influence,
            0.0,
            100.0,
            false,
        )?;
        check_range("planner.wall_gain", pl.wall_gain, 0.0, 1000.0, false)?;
        check_range(
            "planner.tangential_gain",
            pl.tangential_gain,
            0.0,
            100.0,
            false,
        )?;
        check_range(
            "planner.robot_influence",
            pl.robot_influence,
            0.0,
            100.0,
            false,
        )?;
        check_range("planner.robot_gain", pl.robot_gain, 0.0, 1000.0, false)?;
        check_range("planner.slow_radius", pl.slow_radius, 0.0, 1000.0, false)?;
        check_range(
            "planner.waypoint_offset",
            pl.waypoint_offset,
            0.0,
            100.0,
            true,
        )?;
        check_range(
            "planner.waypoint_reach",
            pl.waypoint_reach,
            0.0,
            100.0,
            false,
        )?;
        let rw = &self.reward;
        check_range("reward.scale", rw.scale, -1e6, 1e6, false)?;
        check_range("reward.kill_bonus", rw.kill_bonus, -1e6, 1e6, false)?;
        check_range("reward.death_penalty", rw.death_penalty, -1e6, 1e6, false)?;
        check_range("reward.win_bonus", rw.win_bonus, -1e6, 1e6, false)?;
        check_range("reward.eps_p", rw.eps_p, 0.0, 1.0, false)?;
        check_range(
            "reward.collision_penalty",
            rw.collision_penalty,
            -1e6,
            1e6,
            false,
        )?;
        Ok(())
    }
}

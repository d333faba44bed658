//! Recordings: per step and robot, everything a replay needs (pose, vitality, reload,
//! macro-action, subgoal, launches and hits), plus the config, map and seed. A replay
//! plays back from this alone, without re-running any policy.

use crate::config::GameConfig;
use crate::env::Outcome;
use crate::macro_action::MacroAction;
use crate::map::Map;
use crate::state::World;
use serde::{Deserialize, Serialize};

/// Format version of [`Recording`].
pub const RECORDING_VERSION: u32 = 1;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotFrame {
    pub x: f32,
    pub y: f32,
    pub heading: f32,
    pub vitality: u32,
    pub alive: bool,
    pub reload: u32,
    pub macro_action: MacroAction,
    pub subgoal: [f32; 2],
}

/// The state after a step (frame 0: the initial state), with that step's events.
/// Robot indices: blue `0..n`, red `n..2n`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    pub step: u32,
    pub robots: Vec<RobotFrame>,
    /// `[shooter, target]` of each launch.
    pub launches: Vec<[u32; 2]>,
    /// `[shooter, target]` of each hit.
    pub hits: Vec<[u32; 2]>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Recording {
    pub version: u32,
    pub scenario: String,
    pub n: usize,
    pub seed: u64,
    pub config: GameConfig,
    pub map: Map,
    pub frames: Vec<Frame>,
    pub outcome: Option<Outcome>,
}

impl Frame {
    pub fn capture(
        world: &World,
        step: u32,
        launches: Vec<[u32; 2]>,
        hits: Vec<[u32; 2]>,
    ) -> Frame {
        Frame {
            step,
            robots: world
                .robots
                .iter()
                .map(|r| RobotFrame {
                    x: r.p.x,
                    y: r.p.y,
                    heading: r.phi,
                    vitality: r.vitality,
                    alive: r.alive,
                    reload: r.reload,
                    macro_action: r.macro_action,
                    subgoal: [r.subgoal.x, r.subgoal.y],
                })
                .collect(),
            launches,
            hits,
        }
    }
}

impl Recording {
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a recording always serialises")
    }

    pub fn from_json(text: &str) -> Result<Recording, serde_json::Error> {
        serde_json::from_str(text)
    }

    /// A 64-bit FNV-1a digest of the serialised recording: equal recordings, equal digest.
    pub fn digest(&self) -> u64 {
        fnv1a(self.to_json().as_bytes())
    }
}

/// FNV-1a, 64 bit.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

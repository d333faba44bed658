//! Recordings: per step and robot, everything a replay needs (pose, vitality, reload,
//! macro-action, subgoal, launches and hits), plus the config, map and seed. A replay
//! plays back from this alone, without re-running any policy. When a learned policy
//! played (and explained itself), a frame also carries the decisions taken from its
//! state: each deciding blue agent's action, Q-values, avail mask and attention.

use crate::config::GameConfig;
use crate::env::Outcome;
use crate::macro_action::MacroAction;
use crate::map::Map;
use crate::state::World;
use serde::{Deserialize, Serialize};

/// Format version of [`Recording`] written by this build. Version 2 added
/// [`Frame::decisions`]; a version 1 recording reads as one without decisions.
pub const RECORDING_VERSION: u32 = 2;

/// The oldest format version [`Recording::from_json`] reads.
pub const OLDEST_RECORDING_VERSION: u32 = 1;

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
    /// The decisions blue agents took from this frame's state (frame t, shown when
    /// the decision was made), by agent; filled only when a learned policy played and
    /// explained itself, and not serialised when empty, so other recordings read as
    /// before.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub decisions: Vec<Decision>,
}

/// One blue agent's decision at a frame, and why: what a learned policy saw in it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// Blue robot index (`0..n`) that decided at this frame's state.
    pub agent: u32,
    /// The action it took: a macro-action index (search, escape, support, chase) or,
    /// under primitive timing, a command index.
    pub action: u16,
    /// True when epsilon-greedy picked another action than the greedy argmax; not
    /// serialised when false.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub explored: bool,
    /// Its Q-value for every action.
    pub q: Vec<f32>,
    /// Which actions were available.
    pub avail: Vec<bool>,
    /// What it attended to; None for a network without attention (the MLP-GRU actor).
    pub attention: Option<Attention>,
}

/// Attention weights behind a decision.
///
/// Transformer actor: the weights of token 0 (the hidden-state token, whose output is
/// the new h and feeds Q) over the tokens of the actor's last block, averaged over
/// heads; `memory` is token 0's weight on itself, `robots` are `[robot index, weight]`
/// for the observation rows the agent saw (self row included; unseen rows are masked to
/// 0 and omitted); together they sum to 1. Central network (FC-HMARL): agent i's token
/// over the 2N global-state tokens (every robot), `memory` None.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Attention {
    pub memory: Option<f32>,
    /// `[robot index, weight]` pairs (blue `0..n`, red `n..2n`), as `[[i, w], ...]`.
    pub robots: Vec<(u32, f32)>,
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
            decisions: Vec::new(),
        }
    }
}

impl Recording {
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a recording always serialises")
    }

    /// Reads a recording of format version [`OLDEST_RECORDING_VERSION`] to
    /// [`RECORDING_VERSION`]; refuses any other version, saying which.
    pub fn from_json(text: &str) -> Result<Recording, serde_json::Error> {
        let unsupported = |v: u32| {
            <serde_json::Error as serde::de::Error>::custom(format!(
                "recording format version {v} is not supported: this build reads versions \
                 {OLDEST_RECORDING_VERSION} to {RECORDING_VERSION}"
            ))
        };
        let supported = OLDEST_RECORDING_VERSION..=RECORDING_VERSION;
        match serde_json::from_str::<Recording>(text) {
            Ok(rec) if supported.contains(&rec.version) => Ok(rec),
            Ok(rec) => Err(unsupported(rec.version)),
            Err(e) => {
                // A file of another version may not parse at all: say so rather than
                // which field did not match.
                #[derive(Deserialize)]
                struct Version {
                    version: u32,
                }
                match serde_json::from_str::<Version>(text) {
                    Ok(v) if !supported.contains(&v.version) => Err(unsupported(v.version)),
                    _ => Err(e),
                }
            }
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{scenario_from, Env, EnvOptions};

    /// The recording of the first frames of a v4 episode (expert against expert).
    fn short_recording() -> Recording {
        let sc = scenario_from("v4", "paper", None, &[]).unwrap();
        let opts = EnvOptions {
            blue: crate::Control::Expert,
            red: crate::Control::Expert,
            record: true,
        };
        let mut env = Env::new(sc, opts).unwrap();
        env.reset(3).unwrap();
        for _ in 0..5 {
            env.step(&[]).unwrap();
        }
        env.take_recording().unwrap()
    }

    #[test]
    fn a_recording_without_decisions_serialises_as_before() {
        let rec = short_recording();
        assert_eq!(rec.version, RECORDING_VERSION);
        let json = rec.to_json();
        assert!(!json.contains("decisions"), "no decisions key when empty");
        assert!(!json.contains("explored"));
        // A version 1 file (the same text but its version) reads, without decisions.
        let v1 = json.replacen("\"version\":2", "\"version\":1", 1);
        assert_ne!(v1, json);
        let back = Recording::from_json(&v1).unwrap();
        assert_eq!(back.version, 1);
        assert!(back.frames.iter().all(|f| f.decisions.is_empty()));
        assert_eq!(back.frames, rec.frames);
    }

    #[test]
    fn decisions_round_trip_in_the_designed_schema() {
        let mut rec = short_recording();
        rec.frames[0].decisions = vec![
            Decision {
                agent: 2,
                action: 3,
                explored: false,
                q: vec![0.125, -0.5, 0.25, 0.75],
                avail: vec![true, true, false, true],
                attention: Some(Attention {
                    memory: Some(0.25),
                    robots: vec![(2, 0.125), (0, 0.125), (5, 0.5)],
                }),
            },
            Decision {
                agent: 3,
                action: 1,
                explored: true,
                q: vec![0.0; 4],
                avail: vec![true; 4],
                attention: None,
            },
        ];
        let json = rec.to_json();
        assert!(json.contains(
            "\"decisions\":[{\"agent\":2,\"action\":3,\"q\":[0.125,-0.5,0.25,0.75],\
             \"avail\":[true,true,false,true],\"attention\":{\"memory\":0.25,\
             \"robots\":[[2,0.125],[0,0.125],[5,0.5]]}},{\"agent\":3,\"action\":1,\
             \"explored\":true,"
        ));
        assert_eq!(
            json.matches("\"decisions\"").count(),
            1,
            "empty ones skipped"
        );
        assert_eq!(Recording::from_json(&json).unwrap(), rec);
    }

    #[test]
    fn set_recording_takes_effect_at_the_next_reset() {
        let sc = scenario_from("v4", "paper", None, &[]).unwrap();
        let opts = EnvOptions {
            blue: crate::Control::Expert,
            red: crate::Control::Expert,
            record: false,
        };
        let mut env = Env::new(sc, opts).unwrap();
        env.reset(1).unwrap();
        env.set_recording(true);
        env.step(&[]).unwrap();
        assert!(env.recording().is_none(), "not within the current episode");
        env.reset(1).unwrap();
        env.step(&[]).unwrap();
        let rec = env.recording_mut().expect("recording from this reset on");
        assert_eq!(rec.frames.len(), 2);
        rec.frames[1].decisions.push(Decision {
            agent: 0,
            action: 0,
            explored: false,
            q: vec![],
            avail: vec![],
            attention: None,
        });
        assert_eq!(env.recording().unwrap().frames[1].decisions.len(), 1);
        env.set_recording(false);
        env.step(&[]).unwrap();
        assert_eq!(
            env.recording().unwrap().frames.len(),
            3,
            "this episode goes on"
        );
        env.reset(2).unwrap();
        assert!(env.recording().is_none());
    }

    #[test]
    fn other_format_versions_are_refused_clearly() {
        let json = short_recording().to_json();
        for v in ["0", "3"] {
            let other = json.replacen("\"version\":2", &format!("\"version\":{v}"), 1);
            let err = Recording::from_json(&other).unwrap_err().to_string();
            assert!(
                err.contains(&format!("version {v} is not supported"))
                    && err.contains("versions 1 to 2"),
                "{err}"
            );
        }
        // A future version whose frames no longer parse still says it is the version.
        let future = json.replacen("\"version\":2", "\"version\":7", 1).replacen(
            "\"frames\":[",
            "\"frames\":[7,",
            1,
        );
        let err = Recording::from_json(&future).unwrap_err().to_string();
        assert!(err.contains("version 7 is not supported"), "{err}");
    }
}

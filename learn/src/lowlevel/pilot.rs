//! The trained actor as the game's [`Pilot`]: its weights copied out of burn into plain
//! vectors, so that driving a battle costs a few microseconds per robot and no tensor
//! machinery (the same arithmetic as [`PilotActor::forward`], in f32).
//!
//! A pilot folder (written by `swarm train-lowlevel --out DIR`) holds
//! - `pilot.json`: format version, the observation layout, widths, what it was trained
//!   on (scenario, profile, seed, episodes, the full config) and its final report;
//! - `actor.bpk`: the actor's weights (a burnpack record).

use super::nets::PilotActor;
use super::LowLevelConfig;
use crate::error::LearnError;
use burn::module::Module;
use burn::prelude::*;
use burn::store::ModuleRecord;
use serde::{Deserialize, Serialize};
use std::path::Path;
use swarm_sim::config::RobotConfig;
use swarm_sim::dynamics::Command;
use swarm_sim::lowlevel::{command_from_unit, ObsSpec, Pilot};

/// Format version of a pilot folder.
pub const PILOT_VERSION: u32 = 1;

/// `pilot.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PilotMeta {
    pub version: u32,
    pub observation: ObsSpec,
    pub hidden: usize,
    pub scenario: String,
    pub profile: String,
    pub seed: u64,
    pub episodes: u64,
    pub config: LowLevelConfig,
    /// The held-out comparison with the planner at the end of training.
    #[serde(default)]
    pub report: Option<super::LowLevelReport>,
}

/// A deterministic low-level policy.
#[derive(Clone, Debug)]
pub struct LearnedPilot {
    spec: ObsSpec,
    robot: RobotConfig,
    hidden: usize,
    w1: Vec<f32>,
    b1: Vec<f32>,
    w2: Vec<f32>,
    b2: Vec<f32>,
    w3: Vec<f32>,
    b3: Vec<f32>,
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("float parameters")
}

fn linear_parts(l: &burn::nn::Linear) -> (Vec<f32>, Vec<f32>) {
    let w = values(l.weight.val());
    let b = l
        .bias
        .as_ref()
        .map(|b| values(b.val()))
        .unwrap_or_else(|| vec![0.0; l.weight.val().dims()[1]]);
    (w, b)
}

/// y = x W + b for one row (W is [in, out], row-major, as burn's Linear).
fn affine(x: &[f32], w: &[f32], b: &[f32], out: &mut [f32]) {
    out.copy_from_slice(b);
    let o = b.len();
    for (i, &xi) in x.iter().enumerate() {
        if xi == 0.0 {
            continue;
        }
        let row = &w[i * o..(i + 1) * o];
        for (y, &wij) in out.iter_mut().zip(row) {
            *y += xi * wij;
        }
    }
}

impl LearnedPilot {
    /// A pilot with `actor`'s current weights, driving robots of `robot`'s bounds.
    pub fn from_actor(actor: &PilotActor, spec: ObsSpec, robot: RobotConfig) -> Self {
        let (w1, b1) = linear_parts(&actor.l1);
        let (w2, b2) = linear_parts(&actor.l2);
        let (w3, b3) = linear_parts(&actor.out);
        LearnedPilot {
            hidden: b1.len(),
            spec,
            robot,
            w1,
            b1,
            w2,
            b2,
            w3,
            b3,
        }
    }

    /// Unit actions in [-1, 1]^2 of k observations (k x features).
    pub fn unit_actions(&self, obs: &[f32]) -> Vec<[f32; 2]> {
        let f = self.spec.features();
        let h = self.hidden;
        let mut h1 = vec![0.0; h];
        let mut h2 = vec![0.0; h];
        let mut y = [0.0f32; 2];
        obs.chunks_exact(f)
            .map(|x| {
                affine(x, &self.w1, &self.b1, &mut h1);
                h1.iter_mut().for_each(|v| *v = v.max(0.0));
                affine(&h1, &self.w2, &self.b2, &mut h2);
                h2.iter_mut().for_each(|v| *v = v.max(0.0));
                affine(&h2, &self.w3, &self.b3, &mut y);
                [y[0].tanh(), y[1].tanh()]
            })
            .collect()
    }

    /// Loads a pilot folder for robots of `robot`'s bounds.
    pub fn load(dir: &Path, robot: &RobotConfig) -> Result<Self, LearnError> {
        let meta = load_meta(dir)?;
        let device = Device::flex();
        let actor = PilotActor::new(meta.observation.features(), meta.hidden, &device);
        let path = dir.join("actor.bpk");
        let record = ModuleRecord::load(&path).map_err(|e| LearnError::checkpoint(&path, e))?;
        let actor = actor
            .try_load_record(record)
            .map_err(|e| LearnError::checkpoint(&path, e))?;
        Ok(Self::from_actor(&actor, meta.observation, robot.clone()))
    }
}

impl Pilot for LearnedPilot {
    fn spec(&self) -> &ObsSpec {
        &self.spec
    }

    fn commands(&self, obs: &[f32], out: &mut [Command]) {
        for (c, a) in out.iter_mut().zip(self.unit_actions(obs)) {
            *c = command_from_unit(a[0], a[1], &self.robot);
        }
    }
}

/// Reads `pilot.json` of a pilot folder.
pub fn load_meta(dir: &Path) -> Result<PilotMeta, LearnError> {
    let path = dir.join("pilot.json");
    if !dir.is_dir() {
        return Err(LearnError::checkpoint(
            dir,
            "no such pilot folder (write one with `swarm train-lowlevel --out DIR`)",
        ));
    }
    let text = std::fs::read_to_string(&path).map_err(|_| {
        LearnError::checkpoint(
            dir,
            "not a pilot folder (no pilot.json; write one with `swarm train-lowlevel --out DIR`)",
        )
    })?;
    let meta: PilotMeta =
        serde_json::from_str(&text).map_err(|e| LearnError::checkpoint(&path, e))?;
    if meta.version != PILOT_VERSION {
        return Err(LearnError::checkpoint(
            &path,
            format!(
                "version {} (this build reads {PILOT_VERSION}; retrain the pilot)",
                meta.version
            ),
        ));
    }
    if meta.observation.features() == 0 || meta.hidden == 0 {
        return Err(LearnError::checkpoint(&path, "empty network"));
    }
    Ok(meta)
}

/// Writes a pilot folder: `meta` and the actor's weights. Written to a temporary
/// folder first and renamed, so a crash never leaves half a pilot.
pub fn save(dir: &Path, actor: &PilotActor, meta: &PilotMeta) -> Result<(), LearnError> {
    let tmp = dir.with_extension("partial");
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| LearnError::io(&tmp, e))?;
    }
    std::fs::create_dir_all(&tmp).map_err(|e| LearnError::io(&tmp, e))?;
    let text = serde_json::to_string_pretty(meta).map_err(|e| LearnError::io(&tmp, e))?;
    let json = tmp.join("pilot.json");
    std::fs::write(&json, text).map_err(|e| LearnError::io(&json, e))?;
    let bpk = tmp.join("actor.bpk");
    actor
        .clone()
        .into_record()
        .save(&bpk)
        .map_err(|e| LearnError::io(&bpk, e))?;
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(|e| LearnError::io(dir, e))?;
    }
    std::fs::rename(&tmp, dir).map_err(|e| LearnError::io(dir, e))
}

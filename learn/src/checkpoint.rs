//! Checkpoints: a folder that holds everything to resume or evaluate a run.
//!
//! - `spec.json`: method, scenario, seed, resolved game and learning configs, map;
//! - `progress.json`: episodes, env steps, epsilon, layout, random state, time;
//! - `learner.json`: gradient updates;
//! - `nets.bpk`, `target.bpk`: online and target networks (burnpack records);
//! - `optim.bin`: Adam's state;
//! - `buffer.bin`: the replay buffer, so that a resumed run continues exactly.

use crate::error::LearnError;
use crate::ess::{DecisionPoint, Episode};
use crate::learner::{Learner, Nets};
use crate::policy::Policy;
use crate::trainer::{Progress, RunSpec, Trainer};
use burn::module::Module;
use burn::prelude::Device;
use burn::store::ModuleRecord;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Format version of the checkpoint folder. Version 2: networks of any row of the
/// component table, and transitions with an `advanced` mask and any number of actions.
pub const CHECKPOINT_VERSION: u32 = 2;

#[derive(Serialize, Deserialize)]
struct LearnerState {
    version: u32,
    updates: u64,
    /// Absent in checkpoints written before non-finite updates were skipped: 0.
    #[serde(default)]
    skipped_updates: u64,
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<(), LearnError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| LearnError::io(path, e))?;
    std::fs::write(path, text).map_err(|e| LearnError::io(path, e))
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, LearnError> {
    let text = std::fs::read_to_string(path).map_err(|e| LearnError::checkpoint(path, e))?;
    serde_json::from_str(&text).map_err(|e| LearnError::checkpoint(path, e))
}

/// Writes a checkpoint into `dir` (created if needed). Files are written to a
/// temporary folder first and then renamed, so a crash never leaves half a checkpoint.
pub fn save(trainer: &Trainer, dir: &Path) -> Result<(), LearnError> {
    save_parts(trainer, dir, true)
}

/// Writes only what evaluating the run's policy needs (spec, progress, counters and
/// the online networks; no targets, optimiser or buffer): a small folder that
/// [`load_policy`] and `swarm eval --checkpoint` read, but that cannot be resumed.
pub fn save_policy(trainer: &Trainer, dir: &Path) -> Result<(), LearnError> {
    save_parts(trainer, dir, false)
}

fn save_parts(trainer: &Trainer, dir: &Path, resumable: bool) -> Result<(), LearnError> {
    let tmp = dir.with_extension("partial");
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| LearnError::io(&tmp, e))?;
    }
    std::fs::create_dir_all(&tmp).map_err(|e| LearnError::io(&tmp, e))?;
    write_json(&tmp.join("spec.json"), &trainer.spec)?;
    write_json(&tmp.join("progress.json"), &trainer.progress)?;
    let l = &trainer.learner;
    write_json(
        &tmp.join("learner.json"),
        &LearnerState {
            version: CHECKPOINT_VERSION,
            updates: l.updates,
            skipped_updates: l.skipped_updates,
        },
    )?;
    save_module(&l.nets, &tmp.join("nets.bpk"))?;
    if resumable {
        save_module(&l.target, &tmp.join("target.bpk"))?;
        let optim = tmp.join("optim.bin");
        l.optim
            .save(&optim)
            .map_err(|e| LearnError::io(&optim, e))?;
        let buffer = tmp.join("buffer.bin");
        std::fs::write(&buffer, encode_buffer(trainer.buffer.episodes()))
            .map_err(|e| LearnError::io(&buffer, e))?;
    }
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(|e| LearnError::io(dir, e))?;
    }
    std::fs::rename(&tmp, dir).map_err(|e| LearnError::io(dir, e))
}

fn save_module(nets: &Nets, path: &Path) -> Result<(), LearnError> {
    nets.clone()
        .into_record()
        .save(path)
        .map_err(|e| LearnError::io(path, e))
}

fn load_module(nets: Nets, path: &Path) -> Result<Nets, LearnError> {
    let record = ModuleRecord::load(path).map_err(|e| LearnError::checkpoint(path, e))?;
    nets.try_load_record(record)
        .map_err(|e| LearnError::checkpoint(path, e))
}

/// The spec of a checkpoint, without loading the networks.
pub fn load_spec(dir: &Path) -> Result<RunSpec, LearnError> {
    if !dir.exists() {
        return Err(LearnError::checkpoint(dir, "does not exist"));
    }
    if !dir.join("spec.json").exists() {
        return Err(LearnError::checkpoint(
            dir,
            "not a checkpoint folder (no spec.json)",
        ));
    }
    read_json(&dir.join("spec.json"))
}

/// The online networks of a checkpoint, for evaluation.
pub fn load_nets(dir: &Path, device: &Device) -> Result<(RunSpec, Nets), LearnError> {
    let spec = load_spec(dir)?;
    check_version(dir)?;
    let dims = spec.dims(&spec.scenario()?)?;
    let nets = Nets::new(&spec.learn, &dims, &device.clone().autodiff());
    let nets = load_module(nets, &dir.join("nets.bpk"))?;
    Ok((spec, nets))
}

/// The greedy-acting policy of a checkpoint.
pub fn load_policy(dir: &Path, device: &Device) -> Result<(RunSpec, Policy), LearnError> {
    let (spec, nets) = load_nets(dir, device)?;
    let dims = spec.dims(&spec.scenario()?)?;
    let policy = Policy::new(&nets.actor, dims, spec.learn.network.d);
    Ok((spec, policy))
}

fn check_version(dir: &Path) -> Result<(), LearnError> {
    let state: LearnerState = read_json(&dir.join("learner.json"))?;
    if state.version != CHECKPOINT_VERSION {
        return Err(LearnError::checkpoint(
            dir,
            format!(
                "version {} (this build reads {CHECKPOINT_VERSION}; retrain the run)",
                state.version
            ),
        ));
    }
    Ok(())
}

/// Restores a trainer exactly as it was saved.
pub fn load(dir: &Path, device: &Device) -> Result<Trainer, LearnError> {
    let spec = load_spec(dir)?;
    let progress: Progress = read_json(&dir.join("progress.json"))?;
    check_version(dir)?;
    let state: LearnerState = read_json(&dir.join("learner.json"))?;
    let scenario = spec.scenario()?;
    let env = spec.env(&scenario)?;
    let dims = spec.dims(&scenario)?;
    let mut learner = Learner::new(spec.learn.clone(), dims, device, spec.seed);
    learner.rule = spec.rule_view()?;
    learner.nets = load_module(learner.nets, &dir.join("nets.bpk"))?;
    learner.target = load_module(learner.target, &dir.join("target.bpk"))?.no_grad();
    let optim = dir.join("optim.bin");
    learner.optim = learner
        .optim
        .load(&optim)
        .map_err(|e| LearnError::checkpoint(&optim, e))?;
    learner.updates = state.updates;
    learner.skipped_updates = state.skipped_updates;
    let buffer_path = dir.join("buffer.bin");
    let bytes = std::fs::read(&buffer_path).map_err(|e| LearnError::checkpoint(&buffer_path, e))?;
    let mut buffer = crate::buffer::ReplayBuffer::new(spec.learn.train.buffer_episodes);
    for ep in decode_buffer(&bytes).map_err(|e| LearnError::checkpoint(&buffer_path, e))? {
        buffer.push(ep);
    }
    Ok(Trainer {
        spec,
        scenario,
        env,
        learner,
        buffer,
        progress,
    })
}

// The buffer's binary format: little-endian; a header of counts, then per point the
// fixed-size arrays. Only this crate writes and reads it.

fn put_u32(out: &mut Vec<u8>, v: u32) {
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_f32s(out: &mut Vec<u8>, v: &[f32]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

fn put_bools(out: &mut Vec<u8>, v: impl Iterator<Item = bool>) {
    out.extend(v.map(u8::from));
}

/// Encodes whole episodes.
pub fn encode_buffer<'a>(episodes: impl Iterator<Item = &'a Episode>) -> Vec<u8> {
    let episodes: Vec<&Episode> = episodes.collect();
    let mut out = Vec::new();
    out.extend_from_slice(b"SWR3");
    put_u32(&mut out, episodes.len() as u32);
    let first = episodes.iter().find_map(|e| e.points.first());
    let (n, obs, state, h, avail) = first.map_or((0, 0, 0, 0, 0), |p| {
        (
            p.actions.len(),
            p.obs.len(),
            p.state.len(),
            p.h_in.len(),
            p.avail.len(),
        )
    });
    for v in [n, obs, state, h, avail] {
        put_u32(&mut out, v as u32);
    }
    for ep in episodes {
        put_u32(&mut out, ep.points.len() as u32);
        for p in &ep.points {
            put_f32s(&mut out, &p.obs);
            for a in &p.actions {
                out.extend_from_slice(&a.to_le_bytes());
            }
            put_bools(&mut out, p.decided.iter().copied());
            put_bools(&mut out, p.advanced.iter().copied());
            put_bools(&mut out, p.alive.iter().copied());
            put_bools(&mut out, p.avail.iter().copied());
            put_f32s(&mut out, &p.state);
            put_f32s(&mut out, &p.h_in);
            put_f32s(&mut out, &[p.reward]);
            put_u32(&mut out, p.tau);
            out.push(u8::from(p.terminal));
            // SWR3: the lookahead targets (N x A, as the avail mask), when there are.
            out.push(u8::from(!p.lookahead.is_empty()));
            put_f32s(&mut out, &p.lookahead);
        }
    }
    out
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, len: usize) -> Result<&[u8], String> {
        let end = self
            .at
            .checked_add(len)
            .filter(|e| *e <= self.bytes.len())
            .ok_or("truncated buffer file")?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    fn f32s(&mut self, n: usize) -> Result<Vec<f32>, String> {
        Ok(self
            .take(n * 4)?
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect())
    }
    fn bools(&mut self, n: usize) -> Result<Vec<bool>, String> {
        Ok(self.take(n)?.iter().map(|b| *b != 0).collect())
    }
}

/// Decodes what [`encode_buffer`] wrote (and the SWR2 files written before the
/// lookahead targets existed: none).
pub fn decode_buffer(bytes: &[u8]) -> Result<Vec<Episode>, String> {
    let mut r = Reader { bytes, at: 0 };
    let with_lookahead = match r.take(4)? {
        b"SWR3" => true,
        b"SWR2" => false,
        _ => return Err("not a replay buffer file".into()),
    };
    let count = r.u32()? as usize;
    let (n, obs, state, h, avail_len) = (
        r.u32()? as usize,
        r.u32()? as usize,
        r.u32()? as usize,
        r.u32()? as usize,
        r.u32()? as usize,
    );
    let mut episodes = Vec::with_capacity(count.min(1 << 20));
    for _ in 0..count {
        let points = r.u32()? as usize;
        let mut ep = Episode::default();
        for _ in 0..points {
            let obs_v = r.f32s(obs)?;
            let actions = r
                .take(2 * n)?
                .chunks_exact(2)
                .map(|c| u16::from_le_bytes([c[0], c[1]]))
                .collect();
            let decided = r.bools(n)?;
            let advanced = r.bools(n)?;
            let alive = r.bools(n)?;
            let avail = r.bools(avail_len)?;
            let state_v = r.f32s(state)?;
            let h_in = r.f32s(h)?;
            let reward = r.f32s(1)?[0];
            let tau = r.u32()?;
            let terminal = r.take(1)?[0] != 0;
            let lookahead = if with_lookahead && r.take(1)?[0] != 0 {
                r.f32s(avail_len)?
            } else {
                Vec::new()
            };
            ep.points.push(DecisionPoint {
                obs: obs_v,
                actions,
                decided,
                advanced,
                alive,
                avail,
                state: state_v,
                h_in,
                reward,
                tau,
                terminal,
                lookahead,
            });
        }
        episodes.push(ep);
    }
    Ok(episodes)
}

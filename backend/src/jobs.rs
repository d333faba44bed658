//! The bodies of the queue's jobs, run on a job's own thread: `train` (a run, and for
//! a batch cell its protocol evaluation), `yardsticks` (a batch scenario's yardsticks
//! and bound, by the harness's code) and `eval` (an evaluation asked for over the API).
//! Every write is a transaction fenced by the job's lease token: a job that lost its
//! lease stops without writing.

use crate::queue::Claimed;
use crate::store::replays::{compress, ReplayOf};
use crate::store::{Store, StoreError};
use crate::worker::{Ctx, Flag, JobControl};
use std::path::{Path, PathBuf};
use swarm_learn::eval::{evaluate, evaluate_yardstick, EvalReport, LayoutKind, Seeds};
use swarm_learn::{checkpoint, trainer, LearnError, Trainer};
use swarm_sim::record::Recording;
use swarm_sim::yardstick::Yardstick;
use thiserror::Error;

#[derive(Debug, Error)]
enum JobError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Learn(#[from] LearnError),
    #[error("{0}")]
    Other(String),
}

impl From<sqlx::Error> for JobError {
    fn from(e: sqlx::Error) -> Self {
        JobError::Store(e.into())
    }
}

/// Opens a transaction fenced by the job's lease, runs the body in it and commits;
/// evaluates to Ok(false), committing nothing, when the lease is no longer held.
macro_rules! fenced {
    ($ctx:expr, $job:expr, $store:ident, $tx:ident => $body:block) => {
        $ctx.rt.block_on(async {
            let $store: &Store = &$ctx.store;
            let mut $tx = $store.begin().await?;
            if !$store.fence(&mut $tx, $job.id, $job.token, $ctx.ttl_ms).await? {
                $tx.rollback().await?;
                return Ok::<bool, JobError>(false);
            }
            $body
            $tx.commit().await?;
            Ok(true)
        })
    };
}

/// Runs a claimed job to its end (done, failed, stopped, or given back).
pub fn run(ctx: &Ctx, job: Claimed, control: &JobControl) {
    let result = match job.kind.as_str() {
        "train" => train(ctx, &job, control),
        "yardsticks" => yardsticks(ctx, &job),
        "eval" => adhoc_eval(ctx, &job),
        "battle" => battle(ctx, &job, control),
        other => Err(JobError::Other(format!("unknown job kind `{other}`"))),
    };
    if let Err(e) = result {
        if control.flag() == Flag::LeaseLost {
            return;
        }
        tracing::error!(job = job.id, "job failed: {e}");
        let message = e.to_string();
        let failed = fenced!(ctx, job, store, tx => {
            store.end_lease(&mut tx, job.id, job.token, "failed", Some(&message)).await?;
            if let Some(run) = job.run_id {
                store.set_run_status(&mut tx, run, "failed", None, Some(&message)).await?;
            }
            if let Some(b) = job.battle_id {
                store.set_battle(&mut tx, b, "failed", None, Some(&message)).await?;
            }
        });
        if let (Some(e), Ok(true)) = (job.evaluation_id, &failed) {
            let _ = ctx.rt.block_on(ctx.store.fail_evaluation(e, &message));
        }
        if let Err(e) = failed {
            tracing::error!(job = job.id, "cannot record the failure: {e}");
        }
    }
}

/// The folder of a run's files under the data dir.
pub fn run_dir(data: &Path, run: i64) -> PathBuf {
    data.join("runs").join(run.to_string())
}

/// Bytes under `dir`.
fn dir_bytes(dir: &Path) -> i64 {
    std::fs::read_dir(dir)
        .map(|entries| {
            entries
                .flatten()
                .map(|e| match e.metadata() {
                    Ok(m) if m.is_dir() => dir_bytes(&e.path()),
                    Ok(m) => m.len() as i64,
                    Err(_) => 0,
                })
                .sum()
        })
        .unwrap_or(0)
}

/// Saves a resume checkpoint into a fresh folder and records it, fenced; the older
/// folders are removed once the reference commits.
fn save_checkpoint(
    ctx: &Ctx,
    job: &Claimed,
    run: i64,
    trainer: &Trainer,
) -> Result<bool, JobError> {
    let episode = trainer.progress.episode as i64;
    let dir = run_dir(&ctx.data, run).join(format!("ckpt-e{episode}-t{}", job.token));
    trainer.save(&dir)?;
    let rel = dir
        .strip_prefix(&ctx.data)
        .unwrap_or(&dir)
        .to_string_lossy()
        .into_owned();
    let bytes = dir_bytes(&dir);
    let mut old = Vec::new();
    let ok = fenced!(ctx, job, store, tx => {
        old = store.put_checkpoint(&mut tx, run, episode, &rel, bytes, job.token).await?;
    })?;
    if ok {
        // Only folders of the data dir: an imported run's checkpoint is the user's.
        for p in old.iter().filter(|p| Path::new(p).is_relative()) {
            let _ = std::fs::remove_dir_all(ctx.data.join(p));
        }
    } else {
        let _ = std::fs::remove_dir_all(&dir);
    }
    Ok(ok)
}

fn train(ctx: &Ctx, job: &Claimed, control: &JobControl) -> Result<(), JobError> {
    let run = job
        .run_id
        .ok_or_else(|| JobError::Other("a train job without a run".into()))?;
    let store = &ctx.store;
    let work = ctx
        .rt
        .block_on(store.run_work(run))?
        .ok_or_else(|| JobError::Other(format!("run {run} is gone")))?;
    ctx.rt.block_on(store.drop_unfinished_evaluations(run))?;
    let device = trainer::device(&work.device)?;
    let mut trainer = match ctx.rt.block_on(store.checkpoint(run, "resume"))? {
        Some((_, path)) => {
            let mut t = checkpoint::load(&ctx.data.join(path), &device)?;
            // A resume may have changed the keys that steer the rest of the run.
            t.spec.learn = work.spec.learn.clone();
            t.learner.cfg = work.spec.learn.clone();
            t
        }
        None => Trainer::new(work.spec.clone(), &device)?,
    };
    let live = ctx.hub.source("run", run);
    let every = trainer.spec.learn.train.checkpoint_every.max(1);
    loop {
        let flag = control.flag();
        let over_budget = work.budget.as_ref().is_some_and(|b| {
            b.seconds
                .is_some_and(|s| trainer.progress.seconds >= s as f64)
                || b.env_steps.is_some_and(|s| trainer.progress.env_steps >= s)
        });
        if flag != Flag::Go || over_budget {
            return end_early(
                ctx,
                job,
                run,
                &trainer,
                if over_budget && flag == Flag::Go {
                    Flag::Stop
                } else {
                    flag
                },
                over_budget,
            );
        }
        if trainer.is_finished() {
            break;
        }
        let e = trainer.progress.episode;
        let save = work.replay_every > 0 && e.is_multiple_of(work.replay_every);
        let viewers = live.viewers() > 0;
        let (m, rec) = trainer.train_episode_recorded(save || viewers)?;
        if let (true, Some(rec)) = (viewers, &rec) {
            live.publish(crate::live::EpisodeFrames::new(e, "train", m.ret, rec));
        }
        let blob = rec.as_ref().filter(|_| save).map(|r| (r, compress(r)));
        let (steps, seconds) = (trainer.progress.env_steps, trainer.progress.seconds);
        let ok = fenced!(ctx, job, store, tx => {
            store.put_episode(&mut tx, run, &m, steps, seconds).await?;
            if let Some((rec, (data, raw))) = &blob {
                store.put_replay(&mut tx, "train", ReplayOf { run: Some(run), ..Default::default() }, e as i64, rec, data, *raw).await?;
            }
        })?;
        if !ok {
            control.raise(Flag::LeaseLost);
            return Ok(());
        }
        ctx.changed(run);
        if trainer.progress.episode.is_multiple_of(every)
            && !trainer.is_finished()
            && !save_checkpoint(ctx, job, run, &trainer)?
        {
            control.raise(Flag::LeaseLost);
            return Ok(());
        }
    }
    // Trained: the last checkpoint (a finished run can be resumed with more episodes),
    // then, for a batch cell, the protocol evaluation of its final policy.
    if !save_checkpoint(ctx, job, run, &trainer)? {
        control.raise(Flag::LeaseLost);
        return Ok(());
    }
    let mut eval = None;
    if let Some(seeds) = work.final_eval {
        let policy_dir = run_dir(&ctx.data, run).join("policy");
        checkpoint::save_policy(&trainer, &policy_dir)?;
        let report = protocol_eval(ctx, job, run, &trainer, seeds, control)?;
        match report {
            Some(r) => eval = Some(r),
            None => return end_early(ctx, job, run, &trainer, control.flag(), false),
        }
    }
    let episodes = trainer.progress.episode as i64;
    let ok = fenced!(ctx, job, store, tx => {
        if let Some((id, report, replays)) = &eval {
            store.finish_evaluation(&mut tx, *id, report, Some(episodes), Some(job.id)).await?;
            for (k, rec, data, raw) in replays {
                store.put_replay(&mut tx, "eval", ReplayOf { run: Some(run), evaluation: Some(*id), battle: None }, *k as i64, rec, data, *raw).await?;
            }
        }
        store.end_lease(&mut tx, job.id, job.token, "done", None).await?;
        store.set_run_status(&mut tx, run, "finished", None, None).await?;
    })?;
    if !ok {
        control.raise(Flag::LeaseLost);
    }
    Ok(())
}

type Replays = Vec<(u64, Recording, Vec<u8>, usize)>;

/// A batch cell's protocol evaluation of its final policy: the first batch of
/// episodes is recorded. None when a stop arrived between episodes.
fn protocol_eval(
    ctx: &Ctx,
    job: &Claimed,
    run: i64,
    trainer: &Trainer,
    seeds: Seeds,
    control: &JobControl,
) -> Result<Option<(i64, EvalReport, Replays)>, JobError> {
    // Fenced like every write: a holder that lost its lease leaves no evaluation row.
    let mut id = 0;
    let new = crate::store::evaluations::NewEvaluation {
        run_id: Some(run),
        batch_id: job.batch_id,
        purpose: "protocol",
        policy: "run",
        scenario: &trainer.spec.scenario,
        seeds: &seeds,
        layout: "fresh",
        record: "first_batch",
        status: "running",
    };
    if !fenced!(ctx, job, store, tx => {
        id = store.insert_evaluation(&mut tx, new).await?;
    })? {
        control.raise(Flag::LeaseLost);
        return Ok(None);
    }
    let mut replays = Vec::new();
    let mut on_rec = |k: u64, rec: Recording| -> Result<(), LearnError> {
        if control.flag() != Flag::Go {
            return Err(LearnError::Interrupted);
        }
        if k < seeds.episodes {
            let (data, raw) = compress(&rec);
            replays.push((k, rec, data, raw));
        }
        Ok(())
    };
    match evaluate(
        &trainer.spec,
        &trainer.policy(),
        seeds,
        LayoutKind::Fresh,
        0.0,
        Some(&mut on_rec),
    ) {
        Ok(report) => Ok(Some((id, report, replays))),
        Err(LearnError::Interrupted) => Ok(None),
        Err(e) => Err(e.into()),
    }
}

/// Ends a train job before its last episode: stop (checkpoint, run stopped), cancel
/// (no checkpoint), shutdown (checkpoint, job back to the queue, run interrupted).
fn end_early(
    ctx: &Ctx,
    job: &Claimed,
    run: i64,
    trainer: &Trainer,
    flag: Flag,
    budget: bool,
) -> Result<(), JobError> {
    if flag == Flag::LeaseLost {
        return Ok(());
    }
    if matches!(flag, Flag::Stop | Flag::Shutdown) && !save_checkpoint(ctx, job, run, trainer)? {
        return Ok(());
    }
    let (state, status, reason) = match flag {
        Flag::Shutdown => ("queued", "interrupted", "shutdown"),
        Flag::Cancel => ("stopped", "stopped", "cancelled"),
        _ if budget => ("stopped", "stopped", "budget"),
        _ => ("stopped", "stopped", "user"),
    };
    fenced!(ctx, job, store, tx => {
        store.end_lease(&mut tx, job.id, job.token, state, None).await?;
        store.set_run_status(&mut tx, run, status, Some(reason), None).await?;
    })?;
    ctx.changed(run);
    Ok(())
}

/// A batch scenario's yardsticks and winnable bound, by the harness's code.
fn yardsticks(ctx: &Ctx, job: &Claimed) -> Result<(), JobError> {
    let batch = job
        .batch_id
        .ok_or_else(|| JobError::Other("a yardsticks job without a batch".into()))?;
    let payload: serde_json::Value =
        serde_json::from_str(&job.payload).map_err(|e| JobError::Other(format!("payload: {e}")))?;
    let scenario = payload["scenario"].as_str().unwrap_or_default().to_string();
    let b = ctx
        .rt
        .block_on(ctx.store.batch(batch))?
        .ok_or_else(|| JobError::Other(format!("batch {batch} is gone")))?;
    let result = swarm_learn::experiment::measure_yardsticks(&b.grid, &scenario)?;
    fenced!(ctx, job, store, tx => {
        store.put_yardsticks(&mut tx, batch, &scenario, &result, Some(job.id)).await?;
        store.end_lease(&mut tx, job.id, job.token, "done", None).await?;
    })?;
    Ok(())
}

/// An evaluation asked for over the API: a run's policy (its final policy, else its
/// latest checkpoint) or a yardstick, every episode recorded unless told otherwise.
fn adhoc_eval(ctx: &Ctx, job: &Claimed) -> Result<(), JobError> {
    let id = job
        .evaluation_id
        .ok_or_else(|| JobError::Other("an eval job without an evaluation".into()))?;
    let e = ctx
        .rt
        .block_on(ctx.store.evaluation(id, false))?
        .ok_or_else(|| JobError::Other(format!("evaluation {id} is gone")))?;
    let layout = if e.layout == "train" {
        LayoutKind::Train
    } else {
        LayoutKind::Fresh
    };
    let record_all = e.record == "all";
    let record_first = e.record == "first_batch";
    let mut replays: Replays = Vec::new();
    let mut on_rec = |k: u64, rec: Recording| -> Result<(), LearnError> {
        if record_all || (record_first && k < e.seeds.episodes) {
            let (data, raw) = compress(&rec);
            replays.push((k, rec, data, raw));
        }
        Ok(())
    };
    let record = (record_all || record_first)
        .then_some(&mut on_rec as &mut dyn FnMut(u64, Recording) -> Result<(), LearnError>);
    let (report, episode) = match (e.policy.as_str(), e.run_id) {
        ("run", Some(run)) => {
            let store = &ctx.store;
            let found = match ctx.rt.block_on(store.checkpoint(run, "resume"))? {
                Some((ep, path)) => (ep, ctx.data.join(path)),
                None => return Err(JobError::Other(format!("run {run} has no checkpoint yet"))),
            };
            let device = trainer::device("cpu")?;
            let t = checkpoint::load(&found.1, &device)?;
            (
                evaluate(&t.spec, &t.policy(), e.seeds, layout, 0.0, record)?,
                Some(found.0),
            )
        }
        (name, _) => {
            let y = Yardstick::parse(name).map_err(JobError::Other)?;
            let spec = swarm_learn::RunSpec::new("ours", &e.scenario, "paper", 0, &[])?;
            (evaluate_yardstick(&spec, y, e.seeds, record)?, None)
        }
    };
    fenced!(ctx, job, store, tx => {
        store.finish_evaluation(&mut tx, id, &report, episode, Some(job.id)).await?;
        for (k, rec, data, raw) in &replays {
            store.put_replay(&mut tx, "eval", ReplayOf { run: e.run_id, evaluation: Some(id), battle: None }, *k as i64, rec, data, *raw).await?;
        }
        store.end_lease(&mut tx, job.id, job.token, "done", None).await?;
    })?;
    Ok(())
}

/// Who plays blue in a battle.
enum Blue {
    Expert,
    Yardstick(Yardstick),
    Policy(Box<swarm_learn::policy::Policy>),
}

/// A battle: its episodes played one after another (at sim rate when paced), each
/// streamed to the live viewers and saved as a replay.
fn battle(ctx: &Ctx, job: &Claimed, control: &JobControl) -> Result<(), JobError> {
    use rand::SeedableRng;
    let id = job
        .battle_id
        .ok_or_else(|| JobError::Other("a battle job without a battle".into()))?;
    let b = ctx
        .rt
        .block_on(ctx.store.battle(id))?
        .ok_or_else(|| JobError::Other(format!("battle {id} is gone")))?;
    let (spec, blue) = match (b.blue.as_str(), b.run_id) {
        ("run", Some(run)) => {
            let (_, path) = ctx
                .rt
                .block_on(ctx.store.checkpoint(run, "resume"))?
                .ok_or_else(|| JobError::Other(format!("run {run} has no checkpoint yet")))?;
            let (spec, policy) =
                checkpoint::load_policy(&ctx.data.join(path), &trainer::device("cpu")?)?;
            (spec, Blue::Policy(Box::new(policy)))
        }
        ("expert", _) => (
            swarm_learn::RunSpec::new("ours", &b.scenario, "paper", 0, &[])?,
            Blue::Expert,
        ),
        (name, _) => (
            swarm_learn::RunSpec::new("ours", &b.scenario, "paper", 0, &[])?,
            Blue::Yardstick(Yardstick::parse(name).map_err(JobError::Other)?),
        ),
    };
    let scenario = spec.scenario()?;
    let mut env = spec.env_recording(&scenario, true)?;
    let live = ctx.hub.source("battle", id);
    let dt = f64::from(spec.game.world.dt);
    for e in b.episodes_done as u64..b.episodes as u64 {
        let flag = control.flag();
        if flag != Flag::Go {
            return end_battle(ctx, job, id, flag);
        }
        let seed = (b.seed as u64).wrapping_add(e);
        let (rec, ret) = match &blue {
            Blue::Expert => {
                let (summary, rec) = swarm_sim::rollout::play_episode(
                    &scenario,
                    swarm_sim::rollout::BlueKind::Expert,
                    e,
                    seed,
                    true,
                )
                .map_err(LearnError::from)?;
                (rec, summary.ret)
            }
            Blue::Yardstick(y) => {
                let ep = swarm_sim::yardstick::play_yardstick(&mut env, *y, seed)
                    .map_err(LearnError::from)?;
                (env.take_recording(), ep.ret)
            }
            Blue::Policy(p) => {
                let mut acting = spec.acting(0.0, false);
                acting.explain = true;
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
                let (r, _) = swarm_learn::episode::play(&mut env, p, None, seed, acting, &mut rng)
                    .map_err(LearnError::from)?;
                (env.take_recording(), r.ret)
            }
        };
        let rec = rec.ok_or_else(|| JobError::Other("the battle's env did not record".into()))?;
        let started = std::time::Instant::now();
        live.publish(crate::live::EpisodeFrames::new(e, "battle", ret, &rec));
        let (data, raw) = compress(&rec);
        let ok = fenced!(ctx, job, store, tx => {
            let of = ReplayOf { battle: Some(id), ..Default::default() };
            store.put_replay(&mut tx, "battle", of, e as i64, &rec, &data, raw).await?;
            store.set_battle(&mut tx, id, "running", Some(e as i64 + 1), None).await?;
        })?;
        if !ok {
            control.raise(Flag::LeaseLost);
            return Ok(());
        }
        // Paced: the next episode starts when this one has played out at sim rate.
        if b.pace {
            let until = started + std::time::Duration::from_secs_f64(dt * rec.frames.len() as f64);
            while std::time::Instant::now() < until && control.flag() == Flag::Go {
                std::thread::sleep(
                    std::time::Duration::from_millis(50)
                        .min(until.saturating_duration_since(std::time::Instant::now())),
                );
            }
        }
    }
    fenced!(ctx, job, store, tx => {
        store.end_lease(&mut tx, job.id, job.token, "done", None).await?;
        store.set_battle(&mut tx, id, "finished", None, None).await?;
    })?;
    Ok(())
}

fn end_battle(ctx: &Ctx, job: &Claimed, id: i64, flag: Flag) -> Result<(), JobError> {
    let (state, status) = match flag {
        Flag::LeaseLost => return Ok(()),
        Flag::Shutdown => ("queued", "interrupted"),
        _ => ("stopped", "stopped"),
    };
    fenced!(ctx, job, store, tx => {
        store.end_lease(&mut tx, job.id, job.token, state, None).await?;
        store.set_battle(&mut tx, id, status, None, None).await?;
    })?;
    Ok(())
}

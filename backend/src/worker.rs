//! The in-process worker pool: `slots` compute slots claim jobs from the store's
//! queue; each job runs on its own named OS thread (a job is one core for minutes to
//! days, which tokio's blocking pool is not for) and talks to the store through the
//! runtime's handle. A heartbeat task per job renews its lease and carries stop
//! requests to it; a reaper takes back the jobs of dead workers.

use crate::jobs;
use crate::live::Hub;
use crate::queue::{Beat, Claimed, Scope};
use crate::store::Store;
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::runtime::Handle;
use tokio::sync::{broadcast, Notify};
use tokio_util::sync::CancellationToken;

/// What a job's thread is asked to do at its next episode boundary.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Flag {
    Go = 0,
    /// Stop after the episode, with a checkpoint (the user, or a budget).
    Stop = 1,
    /// End at once, without a checkpoint (a delete).
    Cancel = 2,
    /// The server is shutting down: checkpoint and give the job back to the queue.
    Shutdown = 3,
    /// Another worker holds the job now: write nothing more.
    LeaseLost = 4,
}

/// The control block shared by a job's thread, its heartbeat and the pool.
#[derive(Default)]
pub struct JobControl {
    flag: AtomicU8,
    done: std::sync::atomic::AtomicBool,
}

impl JobControl {
    pub fn flag(&self) -> Flag {
        match self.flag.load(Ordering::SeqCst) {
            1 => Flag::Stop,
            2 => Flag::Cancel,
            3 => Flag::Shutdown,
            4 => Flag::LeaseLost,
            _ => Flag::Go,
        }
    }

    /// Raises the flag; a stronger request is never weakened (a lost lease stays lost).
    pub fn raise(&self, f: Flag) {
        self.flag.fetch_max(f as u8, Ordering::SeqCst);
    }
}

/// What every job needs from the process.
pub struct Ctx {
    pub store: Store,
    pub rt: Handle,
    pub hub: Arc<Hub>,
    /// Run ids whose rows changed (wakes the run WebSockets).
    pub events: broadcast::Sender<i64>,
    pub data: PathBuf,
    pub ttl_ms: i64,
    pub owner: String,
}

impl Ctx {
    pub fn changed(&self, run: i64) {
        let _ = self.events.send(run);
    }
}

pub struct Pool {
    pub ctx: Arc<Ctx>,
    pub slots: usize,
    /// `compute` (one core a job) or `battle` (paced, mostly sleeping).
    pub class: &'static str,
    pub scope: Scope,
    running: Mutex<HashMap<i64, Arc<JobControl>>>,
    threads: Mutex<Vec<std::thread::JoinHandle<()>>>,
    /// Wakes the claim loop (a local enqueue, a finished job).
    pub wake: Notify,
    pub cancel: CancellationToken,
}

impl Pool {
    pub fn new(
        ctx: Arc<Ctx>,
        slots: usize,
        class: &'static str,
        scope: Scope,
        cancel: CancellationToken,
    ) -> Arc<Pool> {
        Arc::new(Pool {
            ctx,
            slots,
            class,
            scope,
            running: Mutex::new(HashMap::new()),
            threads: Mutex::new(Vec::new()),
            wake: Notify::new(),
            cancel,
        })
    }

    pub fn busy(&self) -> usize {
        self.running.lock().map(|r| r.len()).unwrap_or(0)
    }

    /// Raises `flag` on a local job, if this process runs it.
    pub fn signal(&self, job: i64, flag: Flag) -> bool {
        match self.running.lock().ok().and_then(|r| r.get(&job).cloned()) {
            Some(c) => {
                c.raise(flag);
                true
            }
            None => false,
        }
    }

    /// Claims jobs while slots are free; sleeps until woken or a second passes.
    pub async fn claim_loop(self: Arc<Self>) {
        loop {
            if self.cancel.is_cancelled() {
                return;
            }
            while self.busy() < self.slots && !self.cancel.is_cancelled() {
                match self
                    .ctx
                    .store
                    .claim(&self.ctx.owner, self.ctx.ttl_ms, self.class, self.scope)
                    .await
                {
                    Ok(Some(job)) => self.start(job),
                    Ok(None) => break,
                    Err(e) => {
                        tracing::warn!("claim: {e}");
                        break;
                    }
                }
            }
            tokio::select! {
                _ = self.wake.notified() => {}
                _ = tokio::time::sleep(Duration::from_secs(1)) => {}
                _ = self.cancel.cancelled() => return,
            }
        }
    }

    fn start(self: &Arc<Self>, job: Claimed) {
        let control = Arc::new(JobControl::default());
        if let Ok(mut r) = self.running.lock() {
            r.insert(job.id, control.clone());
        }
        if let Some(run) = job.run_id {
            self.ctx.changed(run);
        }
        tracing::info!(job = job.id, kind = %job.kind, run = ?job.run_id, "job started");
        tokio::spawn(heartbeat(
            self.ctx.clone(),
            job.id,
            job.token,
            control.clone(),
        ));
        let pool = self.clone();
        let spawned = std::thread::Builder::new()
            .name(format!("job-{}", job.id))
            .stack_size(8 << 20)
            .spawn(move || {
                let id = job.id;
                let run = job.run_id;
                jobs::run(&pool.ctx, job, &control);
                control.done.store(true, Ordering::SeqCst);
                if let Ok(mut r) = pool.running.lock() {
                    r.remove(&id);
                }
                if let Some(run) = run {
                    pool.ctx.changed(run);
                }
                pool.wake.notify_one();
            });
        match spawned {
            Ok(handle) => {
                if let Ok(mut t) = self.threads.lock() {
                    t.retain(|h| !h.is_finished());
                    t.push(handle);
                }
            }
            Err(e) => tracing::error!("cannot start a job thread: {e}"),
        }
    }

    /// Asks every local job to checkpoint and give itself back, and waits for their
    /// threads up to `timeout`.
    pub async fn shutdown(&self, timeout: Duration) {
        if let Ok(r) = self.running.lock() {
            for c in r.values() {
                c.raise(Flag::Shutdown);
            }
        }
        let threads: Vec<_> = self
            .threads
            .lock()
            .map(|mut t| t.drain(..).collect())
            .unwrap_or_default();
        let join = tokio::task::spawn_blocking(move || {
            for t in threads {
                let _ = t.join();
            }
        });
        if tokio::time::timeout(timeout, join).await.is_err() {
            tracing::warn!("jobs did not stop within {timeout:?}; their leases will expire");
        }
    }
}

/// The compute pool (`slots`) and the battle pool (`battle_slots`) of a process, their
/// claim loops started; a pool of zero slots is not made.
pub fn start_pools(
    ctx: &Arc<Ctx>,
    slots: usize,
    battle_slots: usize,
    cancel: &CancellationToken,
) -> Vec<Arc<Pool>> {
    let scope = Scope::default();
    let pools: Vec<Arc<Pool>> = [(slots, "compute"), (battle_slots, "battle")]
        .into_iter()
        .filter(|(n, _)| *n > 0)
        .map(|(n, class)| Pool::new(ctx.clone(), n, class, scope, cancel.clone()))
        .collect();
    for p in &pools {
        tokio::spawn(p.clone().claim_loop());
    }
    pools
}

/// Renews a job's lease every ttl/3 until the job ends; a lost lease or a stop
/// request raises the job's flag.
async fn heartbeat(ctx: Arc<Ctx>, job: i64, token: i64, control: Arc<JobControl>) {
    let period = Duration::from_millis((ctx.ttl_ms / 3).max(50) as u64);
    let mut tick = tokio::time::interval(period);
    tick.tick().await;
    loop {
        tick.tick().await;
        if control.done.load(Ordering::SeqCst) {
            return;
        }
        match ctx.store.heartbeat(job, token, ctx.ttl_ms).await {
            Ok(Beat::Held(None)) => {}
            Ok(Beat::Held(Some(how))) => control.raise(if how == "cancel" {
                Flag::Cancel
            } else {
                Flag::Stop
            }),
            Ok(Beat::Lost) => {
                control.raise(Flag::LeaseLost);
                return;
            }
            Err(e) => tracing::warn!(job, "heartbeat: {e}"),
        }
    }
}

/// Takes back expired leases every `period` (every worker and server runs one).
pub async fn reaper(ctx: Arc<Ctx>, period: Duration, cancel: CancellationToken) {
    loop {
        tokio::select! {
            _ = tokio::time::sleep(period) => {}
            _ = cancel.cancelled() => return,
        }
        match ctx.store.reap().await {
            Ok(reaped) => {
                for r in reaped {
                    tracing::warn!(job = r.id, state = %r.state, "lease expired");
                    if let Some(run) = r.run_id {
                        ctx.changed(run);
                    }
                }
            }
            Err(e) => tracing::warn!("reaper: {e}"),
        }
        let _ = ctx.store.beat_worker(&ctx.owner).await;
    }
}

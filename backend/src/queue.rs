//! The job queue, in the store: runs, batch cells, yardsticks and evaluations become
//! `jobs` rows that workers claim with a lease (an expiry time renewed by heartbeats)
//! and a fencing token (bumped on every claim). Every write a job makes is fenced by
//! its token in the same transaction, so a worker that lost its lease can never
//! commit, and a job's result is written exactly once. An expired lease sends the job
//! back to the queue, and its next holder continues from its last checkpoint. The
//! design and the comparison with apalis are in docs/design/server.md, section 1.

use crate::store::{Store, StoreResult};
use sqlx::{Any, Row, Transaction};

/// Which jobs a pool takes: all, or only a batch's or a run's (the CLI working its
/// own submission).
#[derive(Clone, Copy, Debug, Default)]
pub struct Scope {
    pub batch: Option<i64>,
    pub run: Option<i64>,
}

/// A job a worker holds.
#[derive(Clone, Debug)]
pub struct Claimed {
    pub id: i64,
    pub kind: String,
    pub run_id: Option<i64>,
    pub batch_id: Option<i64>,
    pub evaluation_id: Option<i64>,
    pub battle_id: Option<i64>,
    pub payload: String,
    /// The fencing token of this lease.
    pub token: i64,
}

/// A job to queue.
pub struct NewJob<'a> {
    pub kind: &'a str,
    pub class: &'a str,
    pub run_id: Option<i64>,
    pub batch_id: Option<i64>,
    pub evaluation_id: Option<i64>,
    pub battle_id: Option<i64>,
    pub payload: String,
    pub priority: i64,
}

/// What a heartbeat learned.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Beat {
    /// The lease is renewed; `Some(stop|cancel)` when someone asked the job to end.
    Held(Option<String>),
    /// Another worker holds the job now, or it is no longer leased.
    Lost,
}

/// A job the reaper took back from a lost worker, with its new state.
#[derive(Clone, Debug)]
pub struct Reaped {
    pub id: i64,
    pub run_id: Option<i64>,
    pub evaluation_id: Option<i64>,
    pub battle_id: Option<i64>,
    pub state: String,
}

impl Store {
    pub async fn enqueue(
        &self,
        tx: &mut Transaction<'static, Any>,
        j: NewJob<'_>,
    ) -> StoreResult<i64> {
        let sql = self.sql(
            "INSERT INTO jobs (kind, class, run_id, batch_id, evaluation_id, battle_id, payload, state, priority, \
             created_at, updated_at) VALUES ($1, $2, $3, $4, $5, $6, $7, 'queued', $8, {now}, {now}) RETURNING id",
        );
        let row = sqlx::query(sql)
            .bind(j.kind)
            .bind(j.class)
            .bind(j.run_id)
            .bind(j.batch_id)
            .bind(j.evaluation_id)
            .bind(j.battle_id)
            .bind(j.payload)
            .bind(j.priority)
            .fetch_one(&mut **tx)
            .await?;
        Ok(row.try_get("id")?)
    }

    /// Takes the highest-priority queued job of `class` (of `batch` only, when given)
    /// for `owner`, leased for `ttl_ms`; its run becomes `running`.
    pub async fn claim(
        &self,
        owner: &str,
        ttl_ms: i64,
        class: &str,
        scope: Scope,
    ) -> StoreResult<Option<Claimed>> {
        let mut tx = self.begin().await?;
        let sql = self.sql(&format!(
            "UPDATE jobs SET state = 'leased', lease_owner = $1, lease_token = lease_token + 1, \
             lease_until = {{now}} + $2, heartbeat_at = {{now}}, updated_at = {{now}}, stop_requested = NULL \
             WHERE id = (SELECT id FROM jobs WHERE state = 'queued' AND class = $3 AND ($4 = 0 OR batch_id = $4) AND ($5 = 0 OR run_id = $5) \
             ORDER BY priority DESC, id LIMIT 1{}) \
             RETURNING id, kind, run_id, batch_id, evaluation_id, battle_id, payload, lease_token",
            self.dialect.skip_locked()
        ));
        let row = sqlx::query(sql)
            .bind(owner)
            .bind(ttl_ms)
            .bind(class)
            .bind(scope.batch.unwrap_or(0))
            .bind(scope.run.unwrap_or(0))
            .fetch_optional(&mut *tx)
            .await?;
        let Some(row) = row else {
            tx.rollback().await?;
            return Ok(None);
        };
        let job = Claimed {
            id: row.try_get("id")?,
            kind: row.try_get("kind")?,
            run_id: row.try_get("run_id")?,
            batch_id: row.try_get("batch_id")?,
            evaluation_id: row.try_get("evaluation_id")?,
            battle_id: row.try_get("battle_id")?,
            payload: row.try_get("payload")?,
            token: row.try_get("lease_token")?,
        };
        if let Some(run) = job.run_id {
            self.set_run_status(&mut tx, run, "running", None, None)
                .await?;
        }
        if let Some(e) = job.evaluation_id {
            sqlx::query("UPDATE evaluations SET status = 'running' WHERE id = $1")
                .bind(e)
                .execute(&mut *tx)
                .await?;
        }
        if let Some(b) = job.battle_id {
            self.set_battle(&mut tx, b, "running", None, None).await?;
        }
        tx.commit().await?;
        Ok(Some(job))
    }

    /// Renews a lease; says whether it is still held and whether a stop was asked.
    pub async fn heartbeat(&self, id: i64, token: i64, ttl_ms: i64) -> StoreResult<Beat> {
        let sql = self.sql(
            "UPDATE jobs SET lease_until = {now} + $3, heartbeat_at = {now} \
             WHERE id = $1 AND lease_token = $2 AND state = 'leased' RETURNING stop_requested",
        );
        let row = sqlx::query(sql)
            .bind(id)
            .bind(token)
            .bind(ttl_ms)
            .fetch_optional(&self.pool)
            .await?;
        Ok(match row {
            Some(r) => Beat::Held(r.try_get("stop_requested")?),
            None => Beat::Lost,
        })
    }

    /// The fence that opens every write of a job: renews the lease and says whether
    /// this token still holds it. On false the caller rolls back.
    pub async fn fence(
        &self,
        tx: &mut Transaction<'static, Any>,
        id: i64,
        token: i64,
        ttl_ms: i64,
    ) -> StoreResult<bool> {
        let sql = self.sql(
            "UPDATE jobs SET heartbeat_at = {now}, lease_until = {now} + $3 \
             WHERE id = $1 AND lease_token = $2 AND state = 'leased'",
        );
        let done = sqlx::query(sql)
            .bind(id)
            .bind(token)
            .bind(ttl_ms)
            .execute(&mut **tx)
            .await?;
        Ok(done.rows_affected() == 1)
    }

    /// Ends a lease in `state` (done, failed, stopped, or queued to release it without
    /// counting an attempt), fenced; false when the token no longer holds the job.
    pub async fn end_lease(
        &self,
        tx: &mut Transaction<'static, Any>,
        id: i64,
        token: i64,
        state: &str,
        error: Option<&str>,
    ) -> StoreResult<bool> {
        let finished = if state == "queued" { "NULL" } else { "{now}" };
        let sql = self.sql(&format!(
            "UPDATE jobs SET state = $3, lease_owner = NULL, lease_until = NULL, stop_requested = NULL, \
             error = COALESCE($4, error), updated_at = {{now}}, finished_at = {finished} \
             WHERE id = $1 AND lease_token = $2 AND state = 'leased'"
        ));
        let done = sqlx::query(sql)
            .bind(id)
            .bind(token)
            .bind(state)
            .bind(error)
            .execute(&mut **tx)
            .await?;
        Ok(done.rows_affected() == 1)
    }

    /// Takes back every job whose lease expired: queued again (its run
    /// `interrupted`) while it has attempts left, else failed; jobs a CLI process held
    /// for itself are stopped instead (their folder belongs to the user).
    pub async fn reap(&self) -> StoreResult<Vec<Reaped>> {
        self.reap_where("lease_until < {now}", &[]).await
    }

    /// Takes back at once the jobs leased by `owners` (workers known to be dead).
    pub async fn reap_owners(&self, owners: &[String]) -> StoreResult<Vec<Reaped>> {
        if owners.is_empty() {
            return Ok(Vec::new());
        }
        let marks: Vec<String> = (1..=owners.len()).map(|i| format!("${i}")).collect();
        self.reap_where(&format!("lease_owner IN ({})", marks.join(", ")), owners)
            .await
    }

    async fn reap_where(&self, cond: &str, binds: &[String]) -> StoreResult<Vec<Reaped>> {
        let mut tx = self.begin().await?;
        let sql = self.sql(&format!(
            "UPDATE jobs SET state = CASE WHEN auto_retry = 1 AND attempts + 1 < max_attempts THEN 'queued' \
             WHEN auto_retry = 1 THEN 'failed' ELSE 'stopped' END, attempts = attempts + 1, \
             error = 'lease of ' || COALESCE(lease_owner, '?') || ' expired', lease_owner = NULL, \
             lease_until = NULL, updated_at = {{now}} WHERE state = 'leased' AND {cond} \
             RETURNING id, run_id, evaluation_id, battle_id, state"
        ));
        let mut q = sqlx::query(sql);
        for b in binds {
            q = q.bind(b.clone());
        }
        let rows = q.fetch_all(&mut *tx).await?;
        let mut out = Vec::new();
        for r in &rows {
            let job = Reaped {
                id: r.try_get("id")?,
                run_id: r.try_get("run_id")?,
                evaluation_id: r.try_get("evaluation_id")?,
                battle_id: r.try_get("battle_id")?,
                state: r.try_get("state")?,
            };
            if let Some(b) = job.battle_id {
                let status = if job.state == "queued" {
                    "interrupted"
                } else {
                    "failed"
                };
                self.set_battle(&mut tx, b, status, None, None).await?;
            }
            if let Some(run) = job.run_id {
                let (status, reason) = match job.state.as_str() {
                    "queued" => ("interrupted", Some("lease expired")),
                    "failed" => ("failed", None),
                    _ => ("interrupted", Some("lease expired")),
                };
                let error =
                    (job.state == "failed").then_some("its job lost its lease too many times");
                self.set_run_status(&mut tx, run, status, reason, error)
                    .await?;
            }
            if let Some(e) = job.evaluation_id {
                let status = if job.state == "queued" {
                    "queued"
                } else {
                    "failed"
                };
                sqlx::query("UPDATE evaluations SET status = $2 WHERE id = $1")
                    .bind(e)
                    .bind(status)
                    .execute(&mut *tx)
                    .await?;
            }
            out.push(job);
        }
        tx.commit().await?;
        Ok(out)
    }

    /// Asks the job of a run to stop (`stop`: after the episode, with a checkpoint;
    /// `cancel`: at once, without). A queued job is stopped at once; returns the job's
    /// state before.
    pub async fn request_stop(
        &self,
        tx: &mut Transaction<'static, Any>,
        job: i64,
        how: &str,
    ) -> StoreResult<Option<String>> {
        let row = sqlx::query("SELECT state FROM jobs WHERE id = $1")
            .bind(job)
            .fetch_optional(&mut **tx)
            .await?;
        let Some(row) = row else { return Ok(None) };
        let state: String = row.try_get("state")?;
        let sql = match state.as_str() {
            "leased" => "UPDATE jobs SET stop_requested = $2, updated_at = {now} WHERE id = $1",
            "queued" => "UPDATE jobs SET state = 'stopped', stop_requested = $2, updated_at = {now}, finished_at = {now} WHERE id = $1",
            _ => return Ok(Some(state)),
        };
        sqlx::query(self.sql(sql))
            .bind(job)
            .bind(how)
            .execute(&mut **tx)
            .await?;
        Ok(Some(state))
    }

    /// Queues a stopped, failed or finished job again (resume), attempts reset.
    pub async fn requeue(&self, tx: &mut Transaction<'static, Any>, job: i64) -> StoreResult<bool> {
        let sql = self.sql(
            "UPDATE jobs SET state = 'queued', attempts = 0, stop_requested = NULL, error = NULL, \
             finished_at = NULL, updated_at = {now} WHERE id = $1 AND state IN ('stopped', 'failed', 'done')",
        );
        Ok(sqlx::query(sql)
            .bind(job)
            .execute(&mut **tx)
            .await?
            .rows_affected()
            == 1)
    }

    pub async fn job_of_run(&self, run: i64) -> StoreResult<Option<(i64, String)>> {
        let row = sqlx::query("SELECT id, state FROM jobs WHERE run_id = $1")
            .bind(run)
            .fetch_optional(&self.pool)
            .await?;
        row.map(|r| Ok((r.try_get("id")?, r.try_get("state")?)))
            .transpose()
    }

    /// Registers (or refreshes) a worker row.
    pub async fn register_worker(&self, id: &str, kind: &str, slots: i64) -> StoreResult<()> {
        let host = hostname();
        let sql = self.sql(
            "INSERT INTO workers (id, kind, host, pid, slots, started_at, heartbeat_at, version) \
             VALUES ($1, $2, $3, $4, $5, {now}, {now}, $6) ON CONFLICT (id) DO UPDATE SET heartbeat_at = {now}",
        );
        sqlx::query(sql)
            .bind(id)
            .bind(kind)
            .bind(host)
            .bind(i64::from(std::process::id()))
            .bind(slots)
            .bind(env!("CARGO_PKG_VERSION"))
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    pub async fn beat_worker(&self, id: &str) -> StoreResult<()> {
        sqlx::query(self.sql("UPDATE workers SET heartbeat_at = {now} WHERE id = $1"))
            .bind(id)
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    pub async fn remove_worker(&self, id: &str) -> StoreResult<()> {
        sqlx::query("DELETE FROM workers WHERE id = $1")
            .bind(id)
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    /// Workers of `kind` other than `except` (for start-up recovery).
    pub async fn workers_of_kind(&self, kind: &str, except: &str) -> StoreResult<Vec<String>> {
        let rows = sqlx::query("SELECT id FROM workers WHERE kind = $1 AND id <> $2")
            .bind(kind)
            .bind(except)
            .fetch_all(&self.pool)
            .await?;
        Ok(rows
            .iter()
            .map(|r| r.try_get("id"))
            .collect::<Result<_, _>>()?)
    }
}

/// A worker id: `host:pid:nonce`, unique per process start.
pub fn worker_id() -> String {
    let nonce = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!("{}:{}:{nonce:08x}", hostname(), std::process::id())
}

/// This machine's name, for worker ids.
pub fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "localhost".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;
    use std::sync::{Arc, Mutex};

    use crate::store::{test_store, Dialect};

    /// SQLite, and PostgreSQL when `SWARM_TEST_PG` names a server.
    async fn stores(name: &str) -> Vec<Store> {
        let mut out = vec![test_store(name, Dialect::Sqlite).await.unwrap()];
        out.extend(test_store(name, Dialect::Postgres).await);
        out
    }

    async fn enqueue_n(s: &Store, n: usize) {
        let mut tx = s.begin().await.unwrap();
        for i in 0..n {
            let job = NewJob {
                kind: "test",
                class: "compute",
                run_id: None,
                batch_id: None,
                evaluation_id: None,
                battle_id: None,
                payload: i.to_string(),
                priority: 0,
            };
            s.enqueue(&mut tx, job).await.unwrap();
        }
        tx.commit().await.unwrap();
    }

    /// 200 jobs, 4 claimers, leases of 200 ms that some holders let expire: every job
    /// ends `done` exactly once, and a stale token can never finish a job.
    #[tokio::test(flavor = "multi_thread", worker_threads = 4)]
    async fn every_job_is_done_exactly_once_under_lost_leases() {
        for s in stores("once").await {
            done_once(s).await;
        }
    }

    async fn done_once(s: Store) {
        enqueue_n(&s, 200).await;
        let finished: Arc<Mutex<HashMap<i64, usize>>> = Arc::default();
        let stale_refused = Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let mut tasks = Vec::new();
        for w in 0..4 {
            let (s, finished, stale) = (s.clone(), finished.clone(), stale_refused.clone());
            tasks.push(tokio::spawn(async move {
                let owner = format!("w{w}");
                let mut k = 0u64;
                loop {
                    let _ = s.reap().await.unwrap();
                    let Some(job) = s
                        .claim(&owner, 200, "compute", Scope::default())
                        .await
                        .unwrap()
                    else {
                        let left: i64 =
                            sqlx::query("SELECT COUNT(*) AS n FROM jobs WHERE state <> 'done'")
                                .fetch_one(&s.pool)
                                .await
                                .unwrap()
                                .try_get("n")
                                .unwrap();
                        if left == 0 {
                            return;
                        }
                        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
                        continue;
                    };
                    k += 1;
                    // Every 7th holder stalls past its lease: the job goes back, and this
                    // holder's late finish must be refused.
                    if (k + w).is_multiple_of(7) {
                        tokio::time::sleep(std::time::Duration::from_millis(300)).await;
                        let _ = s.reap().await.unwrap();
                    }
                    let mut tx = s.begin().await.unwrap();
                    if s.end_lease(&mut tx, job.id, job.token, "done", None)
                        .await
                        .unwrap()
                    {
                        tx.commit().await.unwrap();
                        *finished.lock().unwrap().entry(job.id).or_default() += 1;
                    } else {
                        tx.rollback().await.unwrap();
                        stale.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    }
                }
            }));
        }
        for t in tasks {
            t.await.unwrap();
        }
        let finished = finished.lock().unwrap();
        assert_eq!(finished.len(), 200, "every job done");
        assert!(finished.values().all(|&n| n == 1), "none twice");
        assert!(
            stale_refused.load(std::sync::atomic::Ordering::SeqCst) > 0,
            "some stale holders were refused"
        );
    }

    #[tokio::test]
    async fn a_stop_request_reaches_the_holder_at_its_next_heartbeat() {
        for s in stores("stop").await {
            stop_reaches(s).await;
        }
    }

    async fn stop_reaches(s: Store) {
        enqueue_n(&s, 1).await;
        let job = s
            .claim("w", 10_000, "compute", Scope::default())
            .await
            .unwrap()
            .unwrap();
        assert_eq!(
            s.heartbeat(job.id, job.token, 10_000).await.unwrap(),
            Beat::Held(None)
        );
        let mut tx = s.begin().await.unwrap();
        assert_eq!(
            s.request_stop(&mut tx, job.id, "stop")
                .await
                .unwrap()
                .as_deref(),
            Some("leased")
        );
        tx.commit().await.unwrap();
        assert_eq!(
            s.heartbeat(job.id, job.token, 10_000).await.unwrap(),
            Beat::Held(Some("stop".into()))
        );
        // A stale token is told the lease is lost.
        assert_eq!(
            s.heartbeat(job.id, job.token - 1, 10_000).await.unwrap(),
            Beat::Lost
        );
    }

    #[tokio::test]
    async fn a_newer_schema_is_refused() {
        let s = test_store("newer", Dialect::Sqlite).await.unwrap();
        sqlx::query(
            "INSERT INTO _swarm_migrations (version, description, success, checksum, execution_time) \
             VALUES (99, 'future', TRUE, X'00', 0)",
        )
        .execute(&s.pool)
        .await
        .unwrap();
        let dir = std::env::temp_dir().join(format!("swarm-store-newer-{}", std::process::id()));
        let err = Store::open(
            &format!("sqlite://{}?mode=rwc", dir.join("t.db").display()),
            0,
        )
        .await
        .unwrap_err();
        assert!(err.to_string().contains("version 99"), "{err}");
    }
}

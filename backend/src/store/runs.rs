//! Runs and what training writes for them: the per-episode metrics, the periodic
//! evaluations, and checkpoint references.

use super::{json_col, json_opt, Store, StoreResult};
use serde::{Deserialize, Deserializer, Serialize};
use sqlx::any::AnyRow;
use sqlx::{Any, AssertSqlSafe, Row, Transaction};
use swarm_learn::trainer::EpisodeMetrics;
use utoipa::ToSchema;

/// What a run is doing. `interrupted`: its job lost its lease or the server shut
/// down; it continues from its checkpoint when claimed again.
pub const RUN_STATUSES: &[&str] = &[
    "queued",
    "running",
    "finished",
    "failed",
    "interrupted",
    "stopped",
];

/// A run's budget: the training schedule it was resolved with (learning.md's
/// "Budgets") and limits on its training; when a limit runs out the run stops
/// (`stop_reason` budget). A request may give the schedule's name alone: `"long"` is
/// `{"name": "long"}`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, ToSchema)]
pub struct Budget {
    /// The training schedule: `paper` (learning.md's, the default) or `long` (`GET
    /// /budgets`). Every run inserted since budgets exist records it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(schema_with = budget_name_schema)]
    pub name: Option<swarm_learn::config::Budget>,
    /// Training seconds (1..=2,592,000).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seconds: Option<u64>,
    /// Environment steps (1..=10^12).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub env_steps: Option<u64>,
}

/// The schema of a budget's name: a string, one of the budgets.
pub fn budget_name_schema() -> utoipa::openapi::schema::Object {
    use utoipa::openapi::schema::{ObjectBuilder, Type};
    ObjectBuilder::new()
        .schema_type(Type::String)
        .enum_values(Some(swarm_learn::config::budget_names()))
        .description(Some(
            "A training schedule (learning.md, \"Budgets\"; `GET /budgets`): `paper`, \
             learning.md's, the default; `long`, the longer recipe",
        ))
        .build()
}

impl<'de> Deserialize<'de> for Budget {
    /// The object, or a budget's name alone (an unknown name is an unknown variant).
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::{self, IntoDeserializer, MapAccess, Visitor};
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Fields {
            #[serde(default)]
            name: Option<swarm_learn::config::Budget>,
            #[serde(default)]
            seconds: Option<u64>,
            #[serde(default)]
            env_steps: Option<u64>,
        }
        struct Either;
        impl<'de> Visitor<'de> for Either {
            type Value = Budget;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a budget's name or an object {\"name\", \"seconds\", \"env_steps\"}")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Budget, E> {
                let name = swarm_learn::config::Budget::deserialize(v.into_deserializer())?;
                Ok(Budget {
                    name: Some(name),
                    ..Budget::default()
                })
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Budget, A::Error> {
                let f = Fields::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Ok(Budget {
                    name: f.name,
                    seconds: f.seconds,
                    env_steps: f.env_steps,
                })
            }
        }
        d.deserialize_any(Either)
    }
}

/// A training run, as the API shows it.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct Run {
    pub id: i64,
    pub method: String,
    pub scenario: String,
    pub n: i64,
    pub seed: i64,
    pub profile: String,
    pub overrides: Vec<String>,
    /// queued, running, finished, failed, interrupted or stopped.
    pub status: String,
    pub episodes: i64,
    pub episodes_done: i64,
    /// api, batch, cli, import or demo.
    pub origin: String,
    pub batch_id: Option<i64>,
    pub train_seconds: f64,
    pub env_steps: i64,
    /// Mean return of the last 10 episodes.
    pub return_recent: Option<f64>,
    /// Win rate of the last periodic evaluation, and the episodes trained by then.
    pub win_rate: Option<f64>,
    pub win_rate_episode: Option<i64>,
    pub checkpoint_episode: Option<i64>,
    pub stop_requested: bool,
    pub stop_reason: Option<String>,
    pub error: Option<String>,
    /// Leases of its job that were lost (a crash, a shutdown's release is not one).
    pub attempts: i64,
    /// Its training schedule and limits (null for runs stored before budgets existed:
    /// those are `paper`).
    pub budget: Option<Budget>,
    pub replay_every: i64,
    pub device: String,
    /// The worker holding its job, if any.
    pub worker: Option<String>,
    pub created_at: i64,
    pub updated_at: i64,
    pub started_at: Option<i64>,
    pub finished_at: Option<i64>,
}

/// The columns of [`Run`]: the run and its job.
pub const RUN_SELECT: &str =
    "SELECT r.id, r.method, r.scenario, r.n, r.seed, r.profile, r.overrides, \
    r.status, r.episodes, r.episodes_done, r.origin, r.batch_id, r.train_seconds, r.env_steps, \
    r.return_recent, r.win_rate, r.win_rate_episode, r.checkpoint_episode, r.stop_reason, r.error, \
    r.budget, r.replay_every, r.device, r.created_at, r.updated_at, r.started_at, r.finished_at, \
    j.stop_requested, j.attempts, j.lease_owner, j.state AS job_state \
    FROM runs r LEFT JOIN jobs j ON j.run_id = r.id";

pub fn run_from_row(row: &AnyRow) -> StoreResult<Run> {
    let stop: Option<String> = row.try_get("stop_requested")?;
    let job_state: Option<String> = row.try_get("job_state")?;
    Ok(Run {
        id: row.try_get("id")?,
        method: row.try_get("method")?,
        scenario: row.try_get("scenario")?,
        n: row.try_get("n")?,
        seed: row.try_get("seed")?,
        profile: row.try_get("profile")?,
        overrides: json_col(row, "overrides", "run overrides")?,
        status: row.try_get("status")?,
        episodes: row.try_get("episodes")?,
        episodes_done: row.try_get("episodes_done")?,
        origin: row.try_get("origin")?,
        batch_id: row.try_get("batch_id")?,
        train_seconds: row.try_get("train_seconds")?,
        env_steps: row.try_get("env_steps")?,
        return_recent: row.try_get("return_recent")?,
        win_rate: row.try_get("win_rate")?,
        win_rate_episode: row.try_get("win_rate_episode")?,
        checkpoint_episode: row.try_get("checkpoint_episode")?,
        stop_requested: stop.is_some() && job_state.as_deref() == Some("leased"),
        stop_reason: row.try_get("stop_reason")?,
        error: row.try_get("error")?,
        attempts: row.try_get::<Option<i64>, _>("attempts")?.unwrap_or(0),
        budget: json_opt(row, "budget", "run budget")?,
        replay_every: row.try_get("replay_every")?,
        device: row.try_get("device")?,
        worker: row.try_get("lease_owner")?,
        created_at: row.try_get("created_at")?,
        updated_at: row.try_get("updated_at")?,
        started_at: row.try_get("started_at")?,
        finished_at: row.try_get("finished_at")?,
    })
}

/// A run to insert.
pub struct NewRun<'a> {
    pub origin: &'a str,
    pub batch_id: Option<i64>,
    pub spec: &'a swarm_learn::RunSpec,
    pub profile: &'a str,
    pub overrides: &'a [String],
    pub config_toml: &'a str,
    pub final_eval: Option<&'a swarm_learn::eval::Seeds>,
    /// Its limits; the stored budget's name is always the spec's.
    pub budget: Option<&'a Budget>,
    pub replay_every: u64,
    pub device: &'a str,
    pub status: &'a str,
    pub folder: Option<&'a str>,
}

/// One page of a list.
#[derive(Clone, Debug, Default)]
pub struct RunFilter {
    pub statuses: Vec<String>,
    pub method: Option<String>,
    pub scenario: Option<String>,
    pub seed: Option<i64>,
    pub batch: Option<i64>,
    pub origin: Option<String>,
    /// A column of [`SORT_KEYS`], descending when true.
    pub sort: (&'static str, bool),
    pub limit: i64,
    pub offset: i64,
}

/// The keys `GET /runs?sort=` takes.
pub const SORT_KEYS: &[&str] = &[
    "created_at",
    "method",
    "scenario",
    "seed",
    "status",
    "episodes_done",
    "win_rate",
    "return_recent",
    "train_seconds",
];

/// The sort keys that may be NULL (no evaluation or episode yet).
const NULLABLE_SORT_KEYS: &[&str] = &["win_rate", "return_recent"];

/// What the train job reads of its run.
pub struct RunWork {
    pub spec: swarm_learn::RunSpec,
    pub final_eval: Option<swarm_learn::eval::Seeds>,
    pub budget: Option<Budget>,
    pub replay_every: u64,
    pub device: String,
}

impl Store {
    pub async fn insert_run(
        &self,
        tx: &mut Transaction<'static, Any>,
        r: NewRun<'_>,
    ) -> StoreResult<i64> {
        let spec = serde_json::to_string(r.spec).expect("a spec serialises");
        let budget = Budget {
            name: Some(r.spec.budget),
            ..r.budget.cloned().unwrap_or_default()
        };
        let sql = self.sql(
            "INSERT INTO runs (origin, batch_id, method, scenario, n, seed, profile, overrides, spec, \
             config_toml, final_eval, episodes, status, budget, replay_every, device, folder, \
             created_at, updated_at) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, \
             $14, $15, $16, $17, {now}, {now}) RETURNING id",
        );
        let row = sqlx::query(sql)
            .bind(r.origin)
            .bind(r.batch_id)
            .bind(&r.spec.method)
            .bind(&r.spec.scenario)
            .bind(r.spec.n as i64)
            .bind(r.spec.seed as i64)
            .bind(r.profile)
            .bind(serde_json::to_string(r.overrides).expect("strings serialise"))
            .bind(spec)
            .bind(r.config_toml)
            .bind(
                r.final_eval
                    .map(|s| serde_json::to_string(s).expect("seeds serialise")),
            )
            .bind(r.spec.learn.train.episodes as i64)
            .bind(r.status)
            .bind(serde_json::to_string(&budget).expect("a budget serialises"))
            .bind(r.replay_every as i64)
            .bind(r.device)
            .bind(r.folder)
            .fetch_one(&mut **tx)
            .await?;
        Ok(row.try_get("id")?)
    }

    pub async fn run(&self, id: i64) -> StoreResult<Option<Run>> {
        let sql = format!("{RUN_SELECT} WHERE r.id = $1");
        let row = sqlx::query(AssertSqlSafe(sql))
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(run_from_row).transpose()
    }

    pub async fn runs(&self, f: &RunFilter) -> StoreResult<(Vec<Run>, i64)> {
        let mut clauses = Vec::new();
        let mut binds: Vec<Bind> = Vec::new();
        if !f.statuses.is_empty() {
            let marks: Vec<String> = f
                .statuses
                .iter()
                .map(|s| {
                    binds.push(Bind::Text(s.clone()));
                    format!("${}", binds.len())
                })
                .collect();
            clauses.push(format!("r.status IN ({})", marks.join(", ")));
        }
        for (col, v) in [
            ("r.method", &f.method),
            ("r.scenario", &f.scenario),
            ("r.origin", &f.origin),
        ] {
            if let Some(v) = v {
                binds.push(Bind::Text(v.clone()));
                clauses.push(format!("{col} = ${}", binds.len()));
            }
        }
        for (col, v) in [("r.seed", f.seed), ("r.batch_id", f.batch)] {
            if let Some(v) = v {
                binds.push(Bind::Int(v));
                clauses.push(format!("{col} = ${}", binds.len()));
            }
        }
        let filter = if clauses.is_empty() {
            String::new()
        } else {
            format!(" WHERE {}", clauses.join(" AND "))
        };
        let (key, desc) = f.sort;
        debug_assert!(SORT_KEYS.contains(&key));
        let order = if desc { "DESC" } else { "ASC" };
        // The id breaks ties, so pages never overlap; NULLs go last either way. Only
        // the nullable keys get the NULL term: on the others it would keep the index
        // from ordering the page (a sort of every row, 7 ms at 1,000 runs).
        let nulls = if NULLABLE_SORT_KEYS.contains(&key) {
            format!("(r.{key} IS NULL), ")
        } else {
            String::new()
        };
        let sql = format!(
            "{RUN_SELECT}{filter} ORDER BY {nulls}r.{key} {order}, r.id {order} LIMIT {} OFFSET {}",
            f.limit, f.offset
        );
        let count = format!("SELECT COUNT(*) AS n FROM runs r{filter}");
        let mut q = sqlx::query(AssertSqlSafe(sql));
        let mut c = sqlx::query(AssertSqlSafe(count));
        for b in &binds {
            q = b.bind(q);
            c = b.bind(c);
        }
        let rows = q.fetch_all(&self.pool).await?;
        let total: i64 = c.fetch_one(&self.pool).await?.try_get("n")?;
        let runs = rows.iter().map(run_from_row).collect::<StoreResult<_>>()?;
        Ok((runs, total))
    }

    pub async fn run_work(&self, id: i64) -> StoreResult<Option<RunWork>> {
        let row = sqlx::query(
            "SELECT spec, final_eval, budget, replay_every, device FROM runs WHERE id = $1",
        )
        .bind(id)
        .fetch_optional(&self.pool)
        .await?;
        let Some(row) = row else { return Ok(None) };
        Ok(Some(RunWork {
            spec: json_col(&row, "spec", "run spec")?,
            final_eval: json_opt(&row, "final_eval", "run final evaluation")?,
            budget: json_opt(&row, "budget", "run budget")?,
            replay_every: row.try_get::<i64, _>("replay_every")? as u64,
            device: row.try_get("device")?,
        }))
    }

    pub async fn run_config(&self, id: i64) -> StoreResult<Option<String>> {
        let row = sqlx::query("SELECT config_toml FROM runs WHERE id = $1")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        Ok(row.map(|r| r.try_get("config_toml")).transpose()?)
    }

    /// Sets a run's status (and its reason or error) inside a transaction.
    pub async fn set_run_status(
        &self,
        tx: &mut Transaction<'static, Any>,
        id: i64,
        status: &str,
        reason: Option<&str>,
        error: Option<&str>,
    ) -> StoreResult<()> {
        let finished = matches!(status, "finished" | "failed" | "stopped");
        let sql = self.sql(&format!(
            "UPDATE runs SET status = $2, stop_reason = $3, error = $4, updated_at = {{now}}{}{} WHERE id = $1",
            if status == "running" { ", started_at = COALESCE(started_at, {now})" } else { "" },
            if finished { ", finished_at = {now}" } else { ", finished_at = NULL" },
        ));
        sqlx::query(sql)
            .bind(id)
            .bind(status)
            .bind(reason)
            .bind(error)
            .execute(&mut **tx)
            .await?;
        Ok(())
    }

    /// Writes one episode's row (and its periodic evaluation), and the run's counters.
    /// Upserts: an episode played again after a resume writes the same values.
    pub async fn put_episode(
        &self,
        tx: &mut Transaction<'static, Any>,
        run: i64,
        m: &EpisodeMetrics,
        env_steps: u64,
        train_seconds: f64,
    ) -> StoreResult<()> {
        let sql = "INSERT INTO metrics (run_id, episode, ret, outcome, epsilon, loss, decisions, seconds) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8) ON CONFLICT (run_id, episode) DO UPDATE SET \
             ret = excluded.ret, outcome = excluded.outcome, epsilon = excluded.epsilon, loss = excluded.loss, \
             decisions = excluded.decisions, seconds = excluded.seconds";
        sqlx::query(sql)
            .bind(run)
            .bind(m.episode as i64)
            .bind(f64::from(m.ret))
            .bind(&m.outcome)
            .bind(f64::from(m.epsilon))
            .bind(m.loss.map(f64::from))
            .bind(m.decisions as i64)
            .bind(m.seconds)
            .execute(&mut **tx)
            .await?;
        if let Some(e) = &m.eval {
            let sql = "INSERT INTO evals (run_id, episode, win_rate, win_rate_std, return_mean, return_std, \
                 draw_rate, loss_rate) VALUES ($1, $2, $3, $4, $5, $6, $7, $8) ON CONFLICT (run_id, episode) \
                 DO UPDATE SET win_rate = excluded.win_rate, win_rate_std = excluded.win_rate_std, \
                 return_mean = excluded.return_mean, return_std = excluded.return_std, \
                 draw_rate = excluded.draw_rate, loss_rate = excluded.loss_rate";
            sqlx::query(sql)
                .bind(run)
                .bind(m.episode as i64 + 1)
                .bind(e.win_rate_mean)
                .bind(e.win_rate_std)
                .bind(e.return_mean)
                .bind(e.return_std)
                .bind(e.draw_rate)
                .bind(e.loss_rate)
                .execute(&mut **tx)
                .await?;
            let sql =
                self.sql("UPDATE runs SET win_rate = $2, win_rate_episode = $3 WHERE id = $1");
            sqlx::query(sql)
                .bind(run)
                .bind(e.win_rate_mean)
                .bind(m.episode as i64 + 1)
                .execute(&mut **tx)
                .await?;
        }
        let sql = self.sql(
            "UPDATE runs SET episodes_done = $2, env_steps = $3, train_seconds = $4, \
             return_recent = (SELECT AVG(ret) FROM metrics WHERE run_id = $1 AND episode > $2 - 11), \
             updated_at = {now} WHERE id = $1",
        );
        sqlx::query(sql)
            .bind(run)
            .bind(m.episode as i64 + 1)
            .bind(env_steps as i64)
            .bind(train_seconds)
            .execute(&mut **tx)
            .await?;
        Ok(())
    }

    /// The metric rows of a run with `from <= episode < to`, in episode order.
    pub async fn metrics(
        &self,
        run: i64,
        from: i64,
        to: i64,
        limit: i64,
    ) -> StoreResult<Vec<EpisodeMetrics>> {
        let rows = sqlx::query(
            "SELECT episode, ret, outcome, epsilon, loss, decisions, seconds FROM metrics \
             WHERE run_id = $1 AND episode >= $2 AND episode < $3 ORDER BY episode LIMIT $4",
        )
        .bind(run)
        .bind(from)
        .bind(to)
        .bind(limit)
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|r| {
                Ok(EpisodeMetrics {
                    episode: r.try_get::<i64, _>("episode")? as u64,
                    ret: r.try_get::<f64, _>("ret")? as f32,
                    outcome: r.try_get("outcome")?,
                    epsilon: r.try_get::<f64, _>("epsilon")? as f32,
                    loss: r.try_get::<Option<f64>, _>("loss")?.map(|l| l as f32),
                    decisions: r.try_get::<i64, _>("decisions")? as u64,
                    seconds: r.try_get("seconds")?,
                    eval: None,
                })
            })
            .collect()
    }

    pub async fn evals(&self, run: i64, after: i64) -> StoreResult<Vec<EvalRow>> {
        let rows = sqlx::query(
            "SELECT episode, win_rate, win_rate_std, return_mean, return_std, draw_rate, loss_rate \
             FROM evals WHERE run_id = $1 AND episode > $2 ORDER BY episode",
        )
        .bind(run)
        .bind(after)
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|r| {
                Ok(EvalRow {
                    episode: r.try_get("episode")?,
                    win_rate: r.try_get("win_rate")?,
                    win_rate_std: r.try_get("win_rate_std")?,
                    return_mean: r.try_get("return_mean")?,
                    return_std: r.try_get("return_std")?,
                    draw_rate: r.try_get("draw_rate")?,
                    loss_rate: r.try_get("loss_rate")?,
                })
            })
            .collect()
    }

    /// The latest checkpoint of `kind` of a run: (episode, path).
    pub async fn checkpoint(&self, run: i64, kind: &str) -> StoreResult<Option<(i64, String)>> {
        let row = sqlx::query(
            "SELECT episode, path FROM checkpoints WHERE run_id = $1 AND kind = $2 ORDER BY episode DESC LIMIT 1",
        )
        .bind(run)
        .bind(kind)
        .fetch_optional(&self.pool)
        .await?;
        row.map(|r| Ok((r.try_get("episode")?, r.try_get("path")?)))
            .transpose()
    }

    pub async fn checkpoints(&self, run: i64) -> StoreResult<Vec<CheckpointRow>> {
        let rows = sqlx::query(
            "SELECT episode, kind, bytes, created_at FROM checkpoints WHERE run_id = $1 ORDER BY episode, kind",
        )
        .bind(run)
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|r| {
                Ok(CheckpointRow {
                    episode: r.try_get("episode")?,
                    kind: r.try_get("kind")?,
                    bytes: r.try_get("bytes")?,
                    created_at: r.try_get("created_at")?,
                })
            })
            .collect()
    }

    /// Records a run's resume checkpoint and drops the older ones; returns their paths
    /// (to remove from disk once this commits).
    pub async fn put_checkpoint(
        &self,
        tx: &mut Transaction<'static, Any>,
        run: i64,
        episode: i64,
        path: &str,
        bytes: i64,
        token: i64,
    ) -> StoreResult<Vec<String>> {
        let kind = "resume";
        let old = sqlx::query(
            "SELECT path FROM checkpoints WHERE run_id = $1 AND kind = $2 AND episode <> $3",
        )
        .bind(run)
        .bind(kind)
        .bind(episode)
        .fetch_all(&mut **tx)
        .await?;
        let old: Vec<String> = old
            .iter()
            .map(|r| r.try_get("path"))
            .collect::<Result<_, _>>()?;
        sqlx::query("DELETE FROM checkpoints WHERE run_id = $1 AND kind = $2 AND episode <> $3")
            .bind(run)
            .bind(kind)
            .bind(episode)
            .execute(&mut **tx)
            .await?;
        let sql = self.sql(
            "INSERT INTO checkpoints (run_id, episode, kind, storage, path, bytes, lease_token, created_at) \
             VALUES ($1, $2, $3, 'dir', $4, $5, $6, {now}) ON CONFLICT (run_id, kind, episode) DO UPDATE SET \
             path = excluded.path, bytes = excluded.bytes, lease_token = excluded.lease_token",
        );
        sqlx::query(sql)
            .bind(run)
            .bind(episode)
            .bind(kind)
            .bind(path)
            .bind(bytes)
            .bind(token)
            .execute(&mut **tx)
            .await?;
        sqlx::query("UPDATE runs SET checkpoint_episode = $2 WHERE id = $1")
            .bind(run)
            .bind(episode)
            .execute(&mut **tx)
            .await?;
        Ok(old)
    }

    /// Every checkpoint path the store names (for the start-up sweep of orphans).
    pub async fn checkpoint_paths(&self) -> StoreResult<Vec<String>> {
        let rows = sqlx::query("SELECT path FROM checkpoints")
            .fetch_all(&self.pool)
            .await?;
        Ok(rows
            .iter()
            .map(|r| r.try_get("path"))
            .collect::<Result<_, _>>()?)
    }

    pub async fn delete_run(&self, id: i64) -> StoreResult<()> {
        let mut tx = self.begin().await?;
        for table in [
            "replay_blobs",
            "replays",
            "metrics",
            "evals",
            "checkpoints",
            "evaluations",
            "jobs",
        ] {
            let sql = if table == "replay_blobs" {
                "DELETE FROM replay_blobs WHERE replay_id IN (SELECT id FROM replays WHERE run_id = $1)".to_string()
            } else {
                format!("DELETE FROM {table} WHERE run_id = $1")
            };
            sqlx::query(AssertSqlSafe(sql))
                .bind(id)
                .execute(&mut *tx)
                .await?;
        }
        sqlx::query("DELETE FROM runs WHERE id = $1")
            .bind(id)
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        Ok(())
    }
}

/// A periodic evaluation of a run.
#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct EvalRow {
    /// Episodes trained when it was measured.
    pub episode: i64,
    pub win_rate: f64,
    /// Std over the evaluation's episodes (not in an imported evals.csv).
    pub win_rate_std: Option<f64>,
    pub return_mean: f64,
    pub return_std: Option<f64>,
    pub draw_rate: f64,
    pub loss_rate: f64,
}

#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct CheckpointRow {
    pub episode: i64,
    /// resume or policy.
    pub kind: String,
    pub bytes: i64,
    pub created_at: i64,
}

/// A bound parameter of a dynamically built query.
pub enum Bind {
    Int(i64),
    Text(String),
}

impl Bind {
    pub fn bind<'q>(
        &self,
        q: sqlx::query::Query<'q, Any, sqlx::any::AnyArguments>,
    ) -> sqlx::query::Query<'q, Any, sqlx::any::AnyArguments> {
        match self {
            Bind::Int(v) => q.bind(*v),
            Bind::Text(v) => q.bind(v.clone()),
        }
    }
}

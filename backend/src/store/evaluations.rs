//! Evaluations: the protocol's evaluation of a batch cell, and evaluations asked for
//! over the API (a run's policy or a yardstick on chosen layouts). The whole
//! `EvalReport`, per-episode outcomes included, is kept as JSON.

use super::{json_col, json_opt, Store, StoreResult};
use serde::Serialize;
use sqlx::any::AnyRow;
use sqlx::{Any, Row, Transaction};
use swarm_learn::eval::{EvalReport, Seeds};
use utoipa::ToSchema;

#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct Evaluation {
    pub id: i64,
    pub run_id: Option<i64>,
    pub batch_id: Option<i64>,
    /// protocol (a batch cell's) or adhoc (asked for over the API).
    pub purpose: String,
    /// `run`, or a yardstick: random, chase, rule.
    pub policy: String,
    pub scenario: String,
    pub checkpoint_episode: Option<i64>,
    #[schema(value_type = Object)]
    pub seeds: Seeds,
    /// fresh or fixed.
    pub layout: String,
    /// all, first_batch or none: which episodes are saved as replays.
    pub record: String,
    /// queued, running, finished or failed.
    pub status: String,
    pub win_rate_mean: Option<f64>,
    pub win_rate_std: Option<f64>,
    pub return_mean: Option<f64>,
    pub return_std: Option<f64>,
    pub draw_rate: Option<f64>,
    pub loss_rate: Option<f64>,
    pub episodes: Option<i64>,
    pub error: Option<String>,
    /// The full report (per episode) when asked for with `?episodes=true`.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Object>)]
    pub report: Option<EvalReport>,
    pub created_at: i64,
    pub finished_at: Option<i64>,
}

pub struct NewEvaluation<'a> {
    pub run_id: Option<i64>,
    pub batch_id: Option<i64>,
    pub purpose: &'a str,
    pub policy: &'a str,
    pub scenario: &'a str,
    pub seeds: &'a Seeds,
    pub layout: &'a str,
    pub record: &'a str,
    pub status: &'a str,
}

fn evaluation_from_row(r: &AnyRow, with_report: bool) -> StoreResult<Evaluation> {
    Ok(Evaluation {
        id: r.try_get("id")?,
        run_id: r.try_get("run_id")?,
        batch_id: r.try_get("batch_id")?,
        purpose: r.try_get("purpose")?,
        policy: r.try_get("policy")?,
        scenario: r.try_get("scenario")?,
        checkpoint_episode: r.try_get("checkpoint_episode")?,
        seeds: json_col(r, "seeds", "evaluation seeds")?,
        layout: r.try_get("layout")?,
        record: r.try_get("record")?,
        status: r.try_get("status")?,
        win_rate_mean: r.try_get("win_rate_mean")?,
        win_rate_std: r.try_get("win_rate_std")?,
        return_mean: r.try_get("return_mean")?,
        return_std: r.try_get("return_std")?,
        draw_rate: r.try_get("draw_rate")?,
        loss_rate: r.try_get("loss_rate")?,
        episodes: r.try_get("episodes")?,
        error: r.try_get("error")?,
        report: if with_report {
            json_opt(r, "report", "evaluation report")?
        } else {
            None
        },
        created_at: r.try_get("created_at")?,
        finished_at: r.try_get("finished_at")?,
    })
}

impl Store {
    pub async fn insert_evaluation(
        &self,
        tx: &mut Transaction<'static, Any>,
        e: NewEvaluation<'_>,
    ) -> StoreResult<i64> {
        let sql = self.sql(
            "INSERT INTO evaluations (run_id, batch_id, purpose, policy, scenario, seeds, layout, record, status, \
             created_at) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, {now}) RETURNING id",
        );
        let row = sqlx::query(sql)
            .bind(e.run_id)
            .bind(e.batch_id)
            .bind(e.purpose)
            .bind(e.policy)
            .bind(e.scenario)
            .bind(serde_json::to_string(e.seeds).expect("seeds serialise"))
            .bind(e.layout)
            .bind(e.record)
            .bind(e.status)
            .fetch_one(&mut **tx)
            .await?;
        Ok(row.try_get("id")?)
    }

    pub async fn finish_evaluation(
        &self,
        tx: &mut Transaction<'static, Any>,
        id: i64,
        report: &EvalReport,
        checkpoint_episode: Option<i64>,
        job: Option<i64>,
    ) -> StoreResult<()> {
        let sql = self.sql(
            "UPDATE evaluations SET status = 'finished', win_rate_mean = $2, win_rate_std = $3, return_mean = $4, \
             return_std = $5, draw_rate = $6, loss_rate = $7, episodes = $8, report = $9, checkpoint_episode = $10, \
             job_id = $11, finished_at = {now} WHERE id = $1",
        );
        sqlx::query(sql)
            .bind(id)
            .bind(report.win_rate_mean)
            .bind(report.win_rate_std)
            .bind(report.return_mean)
            .bind(report.return_std)
            .bind(report.draw_rate)
            .bind(report.loss_rate)
            .bind(report.episodes as i64)
            .bind(serde_json::to_string(report).expect("a report serialises"))
            .bind(checkpoint_episode)
            .bind(job)
            .execute(&mut **tx)
            .await?;
        Ok(())
    }

    pub async fn fail_evaluation(&self, id: i64, error: &str) -> StoreResult<()> {
        sqlx::query(self.sql("UPDATE evaluations SET status = 'failed', error = $2, finished_at = {now} WHERE id = $1"))
            .bind(id)
            .bind(error)
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    pub async fn evaluation(&self, id: i64, with_report: bool) -> StoreResult<Option<Evaluation>> {
        let row = sqlx::query("SELECT * FROM evaluations WHERE id = $1")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref()
            .map(|r| evaluation_from_row(r, with_report))
            .transpose()
    }

    /// Evaluations, newest first; `run`/`batch` filter.
    pub async fn evaluations(
        &self,
        run: Option<i64>,
        batch: Option<i64>,
        limit: i64,
        offset: i64,
    ) -> StoreResult<(Vec<Evaluation>, i64)> {
        let rows = sqlx::query(
            "SELECT * FROM evaluations WHERE ($1 = 0 OR run_id = $1) AND ($2 = 0 OR batch_id = $2) \
             ORDER BY id DESC LIMIT $3 OFFSET $4",
        )
        .bind(run.unwrap_or(0))
        .bind(batch.unwrap_or(0))
        .bind(limit)
        .bind(offset)
        .fetch_all(&self.pool)
        .await?;
        let total: i64 = sqlx::query(
            "SELECT COUNT(*) AS n FROM evaluations WHERE ($1 = 0 OR run_id = $1) AND ($2 = 0 OR batch_id = $2)",
        )
        .bind(run.unwrap_or(0))
        .bind(batch.unwrap_or(0))
        .fetch_one(&self.pool)
        .await?
        .try_get("n")?;
        Ok((
            rows.iter()
                .map(|r| evaluation_from_row(r, false))
                .collect::<StoreResult<_>>()?,
            total,
        ))
    }

    /// Removes a run's unfinished protocol evaluations (a re-claimed job redoes it).
    pub async fn drop_unfinished_evaluations(&self, run: i64) -> StoreResult<()> {
        sqlx::query("DELETE FROM replays WHERE evaluation_id IN (SELECT id FROM evaluations WHERE run_id = $1 AND status <> 'finished' AND purpose = 'protocol')")
            .bind(run)
            .execute(&self.pool)
            .await?;
        sqlx::query("DELETE FROM evaluations WHERE run_id = $1 AND status <> 'finished' AND purpose = 'protocol'")
            .bind(run)
            .execute(&self.pool)
            .await?;
        Ok(())
    }
}

//! Battles: a blue player that does not learn (the expert, a yardstick) or a run's
//! policy against the red expert, for a number of episodes at sim rate; each episode
//! is streamed live and saved as a replay.

use super::{Store, StoreResult};
use serde::Serialize;
use sqlx::any::AnyRow;
use sqlx::{Any, Row, Transaction};
use utoipa::ToSchema;

#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct Battle {
    pub id: i64,
    pub scenario: String,
    /// expert, random, chase, rule, or run (then `run_id`).
    pub blue: String,
    pub run_id: Option<i64>,
    pub seed: i64,
    pub episodes: i64,
    pub episodes_done: i64,
    /// Played at sim rate (true) or as fast as the machine goes.
    pub pace: bool,
    /// queued, running, finished, failed, stopped or interrupted.
    pub status: String,
    pub error: Option<String>,
    pub created_at: i64,
    pub finished_at: Option<i64>,
}

fn battle_from_row(r: &AnyRow) -> StoreResult<Battle> {
    Ok(Battle {
        id: r.try_get("id")?,
        scenario: r.try_get("scenario")?,
        blue: r.try_get("blue")?,
        run_id: r.try_get("run_id")?,
        seed: r.try_get("seed")?,
        episodes: r.try_get("episodes")?,
        episodes_done: r.try_get("episodes_done")?,
        pace: r.try_get::<i64, _>("pace")? == 1,
        status: r.try_get("status")?,
        error: r.try_get("error")?,
        created_at: r.try_get("created_at")?,
        finished_at: r.try_get("finished_at")?,
    })
}

const COLS: &str = "id, scenario, blue, run_id, seed, episodes, episodes_done, pace, status, error, created_at, finished_at";

impl Store {
    #[allow(clippy::too_many_arguments)]
    pub async fn insert_battle(
        &self,
        tx: &mut Transaction<'static, Any>,
        scenario: &str,
        blue: &str,
        run: Option<i64>,
        seed: u64,
        episodes: u64,
        pace: bool,
    ) -> StoreResult<i64> {
        let sql = self.sql(
            "INSERT INTO battles (scenario, blue, run_id, seed, episodes, pace, status, created_at, updated_at) \
             VALUES ($1, $2, $3, $4, $5, $6, 'queued', {now}, {now}) RETURNING id",
        );
        let row = sqlx::query(sql)
            .bind(scenario)
            .bind(blue)
            .bind(run)
            .bind(seed as i64)
            .bind(episodes as i64)
            .bind(i64::from(pace))
            .fetch_one(&mut **tx)
            .await?;
        Ok(row.try_get("id")?)
    }

    pub async fn battle(&self, id: i64) -> StoreResult<Option<Battle>> {
        let sql = format!("SELECT {COLS} FROM battles WHERE id = $1");
        let row = sqlx::query(sqlx::AssertSqlSafe(sql))
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(battle_from_row).transpose()
    }

    pub async fn battles(&self, limit: i64, offset: i64) -> StoreResult<(Vec<Battle>, i64)> {
        let sql = format!("SELECT {COLS} FROM battles ORDER BY id DESC LIMIT $1 OFFSET $2");
        let rows = sqlx::query(sqlx::AssertSqlSafe(sql))
            .bind(limit)
            .bind(offset)
            .fetch_all(&self.pool)
            .await?;
        let total: i64 = sqlx::query("SELECT COUNT(*) AS n FROM battles")
            .fetch_one(&self.pool)
            .await?
            .try_get("n")?;
        Ok((
            rows.iter()
                .map(battle_from_row)
                .collect::<StoreResult<_>>()?,
            total,
        ))
    }

    /// Sets a battle's status (and error), inside a job's transaction.
    pub async fn set_battle(
        &self,
        tx: &mut Transaction<'static, Any>,
        id: i64,
        status: &str,
        episodes_done: Option<i64>,
        error: Option<&str>,
    ) -> StoreResult<()> {
        let finished = if matches!(status, "finished" | "failed" | "stopped") {
            "{now}"
        } else {
            "NULL"
        };
        let sql = self.sql(&format!(
            "UPDATE battles SET status = $2, episodes_done = COALESCE($3, episodes_done), error = COALESCE($4, error), \
             updated_at = {{now}}, finished_at = {finished} WHERE id = $1"
        ));
        sqlx::query(sql)
            .bind(id)
            .bind(status)
            .bind(episodes_done)
            .bind(error)
            .execute(&mut **tx)
            .await?;
        Ok(())
    }

    pub async fn job_of_battle(&self, battle: i64) -> StoreResult<Option<(i64, String)>> {
        let row = sqlx::query("SELECT id, state FROM jobs WHERE battle_id = $1")
            .bind(battle)
            .fetch_optional(&self.pool)
            .await?;
        row.map(|r| Ok((r.try_get("id")?, r.try_get("state")?)))
            .transpose()
    }
}

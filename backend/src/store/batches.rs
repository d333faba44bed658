//! Batches: a grid of methods x scenarios x seeds (the harness's `Grid`), whose cells
//! are runs with this `batch_id`, and the yardsticks measured per scenario. The
//! report is rebuilt from these rows with the harness's report code.

use super::{json_col, Store, StoreResult};
use serde::Serialize;
use sqlx::any::AnyRow;
use sqlx::{Any, Row, Transaction};
use swarm_learn::experiment::{Grid, ScenarioYardsticks};
use swarm_learn::report::{Cell, CurvePoint, EvalPoint};
use utoipa::ToSchema;

#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct Batch {
    pub id: i64,
    /// The harness's grid: methods, scenarios, seeds, episodes, budget, eval, profile,
    /// overrides, bound_tries.
    #[schema(value_type = Object)]
    pub grid: Grid,
    /// queued, running, finished, failed or stopped.
    pub status: String,
    pub cells: i64,
    pub cells_done: i64,
    pub cells_failed: i64,
    pub runs: Vec<i64>,
    pub episodes_total: i64,
    pub episodes_done: i64,
    pub yardsticks_done: i64,
    pub created_at: i64,
    pub finished_at: Option<i64>,
}

impl Store {
    pub async fn insert_batch(
        &self,
        tx: &mut Transaction<'static, Any>,
        origin: &str,
        grid: &Grid,
        cells: i64,
    ) -> StoreResult<i64> {
        let sql = self.sql(
            "INSERT INTO batches (origin, grid, status, cells, created_at, updated_at) \
             VALUES ($1, $2, 'queued', $3, {now}, {now}) RETURNING id",
        );
        let row = sqlx::query(sql)
            .bind(origin)
            .bind(serde_json::to_string(grid).expect("a grid serialises"))
            .bind(cells)
            .fetch_one(&mut **tx)
            .await?;
        Ok(row.try_get("id")?)
    }

    async fn batch_from_row(&self, r: &AnyRow) -> StoreResult<Batch> {
        let id: i64 = r.try_get("id")?;
        let grid: Grid = json_col(r, "grid", "batch grid")?;
        let runs = sqlx::query(
            "SELECT id, episodes_done, status FROM runs WHERE batch_id = $1 ORDER BY id",
        )
        .bind(id)
        .fetch_all(&self.pool)
        .await?;
        let mut ids = Vec::new();
        let (mut done, mut failed, mut episodes_done, mut running) = (0, 0, 0, 0);
        for row in &runs {
            ids.push(row.try_get::<i64, _>("id")?);
            episodes_done += row.try_get::<i64, _>("episodes_done")?;
            match row.try_get::<String, _>("status")?.as_str() {
                "finished" => done += 1,
                "failed" => failed += 1,
                "running" => running += 1,
                _ => {}
            }
        }
        let ys = sqlx::query("SELECT COUNT(*) AS n FROM batch_yardsticks WHERE batch_id = $1")
            .bind(id)
            .fetch_one(&self.pool)
            .await?;
        let yardsticks_done: i64 = ys.try_get("n")?;
        let cells: i64 = r.try_get("cells")?;
        let stopped: String = r.try_get("status")?;
        let all_ys = yardsticks_done >= grid.scenarios.len() as i64;
        let status = if stopped == "stopped" && done + failed < cells {
            "stopped"
        } else if done + failed == cells && all_ys {
            if failed > 0 {
                "failed"
            } else {
                "finished"
            }
        } else if running > 0 || done > 0 || yardsticks_done > 0 {
            "running"
        } else {
            "queued"
        };
        Ok(Batch {
            id,
            status: status.to_string(),
            cells,
            cells_done: done,
            cells_failed: failed,
            runs: ids,
            episodes_total: cells * grid.episodes as i64,
            episodes_done,
            yardsticks_done,
            grid,
            created_at: r.try_get("created_at")?,
            finished_at: r.try_get("finished_at")?,
        })
    }

    pub async fn batch(&self, id: i64) -> StoreResult<Option<Batch>> {
        let row = sqlx::query("SELECT * FROM batches WHERE id = $1")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        match row {
            Some(r) => Ok(Some(self.batch_from_row(&r).await?)),
            None => Ok(None),
        }
    }

    pub async fn batches(&self, limit: i64, offset: i64) -> StoreResult<(Vec<Batch>, i64)> {
        let rows = sqlx::query("SELECT * FROM batches ORDER BY id DESC LIMIT $1 OFFSET $2")
            .bind(limit)
            .bind(offset)
            .fetch_all(&self.pool)
            .await?;
        let mut out = Vec::new();
        for r in &rows {
            out.push(self.batch_from_row(r).await?);
        }
        let total: i64 = sqlx::query("SELECT COUNT(*) AS n FROM batches")
            .fetch_one(&self.pool)
            .await?
            .try_get("n")?;
        Ok((out, total))
    }

    pub async fn set_batch_status(&self, id: i64, status: &str) -> StoreResult<()> {
        sqlx::query(self.sql("UPDATE batches SET status = $2, updated_at = {now} WHERE id = $1"))
            .bind(id)
            .bind(status)
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    pub async fn put_yardsticks(
        &self,
        tx: &mut Transaction<'static, Any>,
        batch: i64,
        scenario: &str,
        result: &ScenarioYardsticks,
        job: Option<i64>,
    ) -> StoreResult<()> {
        sqlx::query(
            "INSERT INTO batch_yardsticks (batch_id, scenario, result, job_id) VALUES ($1, $2, $3, $4) \
             ON CONFLICT (batch_id, scenario) DO UPDATE SET result = excluded.result, job_id = excluded.job_id",
        )
        .bind(batch)
        .bind(scenario)
        .bind(serde_json::to_string(result).expect("yardsticks serialise"))
        .bind(job)
        .execute(&mut **tx)
        .await?;
        Ok(())
    }

    pub async fn yardsticks(&self, batch: i64) -> StoreResult<Vec<ScenarioYardsticks>> {
        let rows = sqlx::query(
            "SELECT result FROM batch_yardsticks WHERE batch_id = $1 ORDER BY scenario",
        )
        .bind(batch)
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|r| json_col(r, "result", "batch yardsticks"))
            .collect()
    }

    /// The finished cells of a batch as the report reads them: the training curve,
    /// the periodic evaluations and the protocol evaluation's outcomes.
    pub async fn batch_cells(&self, batch: i64, grid: &Grid) -> StoreResult<Vec<Cell>> {
        let rows = sqlx::query(
            "SELECT r.id, r.method, r.scenario, r.seed, r.train_seconds, e.report FROM runs r \
             JOIN evaluations e ON e.run_id = r.id AND e.purpose = 'protocol' AND e.status = 'finished' \
             WHERE r.batch_id = $1 AND r.status = 'finished' ORDER BY r.id",
        )
        .bind(batch)
        .fetch_all(&self.pool)
        .await?;
        let mut cells = Vec::new();
        for r in &rows {
            let run: i64 = r.try_get("id")?;
            let report: swarm_learn::eval::EvalReport = json_col(r, "report", "evaluation report")?;
            let curve = self
                .metrics(run, 0, i64::MAX, i64::MAX)
                .await?
                .iter()
                .map(|m| CurvePoint {
                    episode: m.episode,
                    ret: f64::from(m.ret),
                    win: m.outcome == "win",
                })
                .collect();
            let eval_curve = self
                .evals(run, -1)
                .await?
                .iter()
                .map(|e| EvalPoint {
                    episode: e.episode as u64,
                    win_rate: e.win_rate,
                    ret: e.return_mean,
                })
                .collect();
            cells.push(Cell {
                method: r.try_get("method")?,
                scenario: r.try_get("scenario")?,
                seed: r.try_get::<i64, _>("seed")? as u64,
                train_seconds: r.try_get("train_seconds")?,
                curve,
                eval_curve,
                eval: swarm_learn::experiment::outcomes(&report, grid.eval.episodes),
            });
        }
        Ok(cells)
    }

    pub async fn delete_batch(&self, id: i64) -> StoreResult<Vec<i64>> {
        let runs = sqlx::query("SELECT id FROM runs WHERE batch_id = $1")
            .bind(id)
            .fetch_all(&self.pool)
            .await?;
        let runs: Vec<i64> = runs
            .iter()
            .map(|r| r.try_get("id"))
            .collect::<Result<_, _>>()?;
        for &r in &runs {
            self.delete_run(r).await?;
        }
        let mut tx = self.begin().await?;
        for sql in [
            "DELETE FROM batch_yardsticks WHERE batch_id = $1",
            "DELETE FROM jobs WHERE batch_id = $1",
            "DELETE FROM evaluations WHERE batch_id = $1",
            "DELETE FROM batches WHERE id = $1",
        ] {
            sqlx::query(sql).bind(id).execute(&mut *tx).await?;
        }
        tx.commit().await?;
        Ok(runs)
    }
}

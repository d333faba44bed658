//! Replays: recordings of episodes, stored as zstd-compressed JSON blobs; the listing
//! reads the metadata rows only.

use super::{Store, StoreResult};
use crate::store::runs::Bind;
use serde::Serialize;
use sqlx::any::AnyRow;
use sqlx::{Any, AssertSqlSafe, Row, Transaction};
use swarm_sim::record::Recording;
use utoipa::ToSchema;

/// The zstd level of stored replays: level 9 saves ~12 % for ten times the time.
pub const ZSTD_LEVEL: i32 = 3;

/// The kinds of replays.
pub const REPLAY_KINDS: &[&str] = &["train", "eval", "battle", "import"];

#[derive(Clone, Debug, Serialize, ToSchema)]
pub struct Replay {
    pub id: i64,
    /// train, eval, battle or import.
    pub kind: String,
    pub run_id: Option<i64>,
    pub evaluation_id: Option<i64>,
    pub battle_id: Option<i64>,
    /// The training episode, or the evaluation episode's index.
    pub episode: i64,
    /// The episode's env seed, a full u64 (stored as its i64 bit pattern); above 2^53
    /// a JavaScript number cannot hold it exactly.
    pub seed: u64,
    pub scenario: String,
    pub n: i64,
    pub steps: i64,
    /// win, loss, draw, or none for an unfinished episode.
    pub outcome: String,
    pub raw_bytes: i64,
    pub stored_bytes: i64,
    pub created_at: i64,
}

fn replay_from_row(r: &AnyRow) -> StoreResult<Replay> {
    Ok(Replay {
        id: r.try_get("id")?,
        kind: r.try_get("kind")?,
        run_id: r.try_get("run_id")?,
        evaluation_id: r.try_get("evaluation_id")?,
        battle_id: r.try_get("battle_id")?,
        episode: r.try_get("episode")?,
        seed: r.try_get::<i64, _>("seed")? as u64,
        scenario: r.try_get("scenario")?,
        n: r.try_get("n")?,
        steps: r.try_get("steps")?,
        outcome: r.try_get("outcome")?,
        raw_bytes: r.try_get("raw_bytes")?,
        stored_bytes: r.try_get("stored_bytes")?,
        created_at: r.try_get("created_at")?,
    })
}

const REPLAY_COLS: &str =
    "id, kind, run_id, evaluation_id, battle_id, episode, seed, scenario, n, steps, outcome, \
    raw_bytes, stored_bytes, created_at";

/// What a replay is of: a run's training episode, an evaluation's episode, a battle's.
#[derive(Clone, Copy, Debug, Default)]
pub struct ReplayOf {
    pub run: Option<i64>,
    pub evaluation: Option<i64>,
    pub battle: Option<i64>,
}

/// A replay list's filter.
#[derive(Clone, Debug, Default)]
pub struct ReplayFilter {
    pub run: Option<i64>,
    pub evaluation: Option<i64>,
    pub battle: Option<i64>,
    pub kind: Option<String>,
    pub scenario: Option<String>,
    pub seed: Option<i64>,
    pub limit: i64,
    pub offset: i64,
}

/// Compresses a recording for storage: (stored bytes, raw length).
pub fn compress(rec: &Recording) -> (Vec<u8>, usize) {
    let json = rec.to_json();
    let data =
        zstd::bulk::compress(json.as_bytes(), ZSTD_LEVEL).expect("zstd compresses bytes in memory");
    (data, json.len())
}

impl Store {
    /// Stores a replay (replacing the one of the same kind, source and episode).
    #[allow(clippy::too_many_arguments)]
    pub async fn put_replay(
        &self,
        tx: &mut Transaction<'static, Any>,
        kind: &str,
        of: ReplayOf,
        episode: i64,
        rec: &Recording,
        data: &[u8],
        raw: usize,
    ) -> StoreResult<i64> {
        let old = sqlx::query(
            "SELECT id FROM replays WHERE kind = $1 AND COALESCE(run_id, 0) = $2 \
             AND COALESCE(evaluation_id, 0) = $3 AND COALESCE(battle_id, 0) = $4 AND episode = $5",
        )
        .bind(kind)
        .bind(of.run.unwrap_or(0))
        .bind(of.evaluation.unwrap_or(0))
        .bind(of.battle.unwrap_or(0))
        .bind(episode)
        .fetch_all(&mut **tx)
        .await?;
        // Imported recordings have no source to be replaced by.
        let old = if kind == "import" { Vec::new() } else { old };
        for r in old {
            let id: i64 = r.try_get("id")?;
            sqlx::query("DELETE FROM replay_blobs WHERE replay_id = $1")
                .bind(id)
                .execute(&mut **tx)
                .await?;
            sqlx::query("DELETE FROM replays WHERE id = $1")
                .bind(id)
                .execute(&mut **tx)
                .await?;
        }
        let outcome = rec.outcome.map_or("none", |o| o.name());
        let sql = self.sql(
            "INSERT INTO replays (kind, run_id, evaluation_id, battle_id, episode, seed, scenario, n, steps, \
             outcome, raw_bytes, stored_bytes, digest, created_at) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, \
             $10, $11, $12, $13, {now}) RETURNING id",
        );
        let row = sqlx::query(sql)
            .bind(kind)
            .bind(of.run)
            .bind(of.evaluation)
            .bind(of.battle)
            .bind(episode)
            .bind(rec.seed as i64)
            .bind(&rec.scenario)
            .bind(rec.n as i64)
            .bind(rec.frames.len().saturating_sub(1) as i64)
            .bind(outcome)
            .bind(raw as i64)
            .bind(data.len() as i64)
            .bind(format!("{:016x}", swarm_sim::record::fnv1a(data)))
            .fetch_one(&mut **tx)
            .await?;
        let id: i64 = row.try_get("id")?;
        sqlx::query("INSERT INTO replay_blobs (replay_id, data) VALUES ($1, $2)")
            .bind(id)
            .bind(data.to_vec())
            .execute(&mut **tx)
            .await?;
        Ok(id)
    }

    pub async fn replays(&self, f: &ReplayFilter) -> StoreResult<(Vec<Replay>, i64)> {
        let mut clauses = Vec::new();
        let mut binds = Vec::new();
        for (col, v) in [
            ("run_id", f.run),
            ("evaluation_id", f.evaluation),
            ("battle_id", f.battle),
            ("seed", f.seed),
        ] {
            if let Some(v) = v {
                binds.push(Bind::Int(v));
                clauses.push(format!("{col} = ${}", binds.len()));
            }
        }
        for (col, v) in [("kind", &f.kind), ("scenario", &f.scenario)] {
            if let Some(v) = v {
                binds.push(Bind::Text(v.clone()));
                clauses.push(format!("{col} = ${}", binds.len()));
            }
        }
        let filter = if clauses.is_empty() {
            String::new()
        } else {
            format!(" WHERE {}", clauses.join(" AND "))
        };
        let sql = format!(
            "SELECT {REPLAY_COLS} FROM replays{filter} ORDER BY id DESC LIMIT {} OFFSET {}",
            f.limit, f.offset
        );
        let count = format!("SELECT COUNT(*) AS n FROM replays{filter}");
        let (mut q, mut c) = (
            sqlx::query(AssertSqlSafe(sql)),
            sqlx::query(AssertSqlSafe(count)),
        );
        for b in &binds {
            q = b.bind(q);
            c = b.bind(c);
        }
        let rows = q.fetch_all(&self.pool).await?;
        let total: i64 = c.fetch_one(&self.pool).await?.try_get("n")?;
        Ok((
            rows.iter()
                .map(replay_from_row)
                .collect::<StoreResult<_>>()?,
            total,
        ))
    }

    /// The stored (zstd) bytes of a replay.
    pub async fn replay_blob(&self, id: i64) -> StoreResult<Option<Vec<u8>>> {
        let row = sqlx::query("SELECT data FROM replay_blobs WHERE replay_id = $1")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        Ok(row.map(|r| r.try_get("data")).transpose()?)
    }
}

//! Versioned migrations: `backend/migrations/NNNN_name.sql`, applied in order by
//! sqlx's migrator into the `_swarm_migrations` table (never another tool's
//! `_sqlx_migrations`). A database that a newer build migrated is refused.

use super::{Store, StoreError, StoreResult};
use sqlx::migrate::{Migration, MigrationType, Migrator};
use sqlx::{AssertSqlSafe, Row, SqlSafeStr};

/// The migration files, in version order.
const MIGRATIONS: &[(i64, &str, &str)] = &[
    (1, "init", include_str!("../../migrations/0001_init.sql")),
    (
        2,
        "battles",
        include_str!("../../migrations/0002_battles.sql"),
    ),
];

/// The newest schema version this build knows.
pub fn latest() -> i64 {
    MIGRATIONS.last().map_or(0, |m| m.0)
}

pub async fn run(store: &Store) -> StoreResult<()> {
    let table = "_swarm_migrations";
    // A version this build does not know means a newer build migrated the database.
    let applied = sqlx::query(AssertSqlSafe(format!(
        "SELECT MAX(version) AS v FROM {table}"
    )))
    .fetch_one(&store.pool)
    .await;
    if let Ok(row) = applied {
        let v: Option<i64> = row.try_get("v").ok().flatten();
        if let Some(v) = v.filter(|&v| v > latest()) {
            return Err(StoreError::Schema(format!(
                "the store's schema is version {v}, newer than this build's {}: upgrade swarm",
                latest()
            )));
        }
    }
    let migrations = MIGRATIONS
        .iter()
        .map(|(version, name, sql)| {
            Migration::new(
                *version,
                (*name).into(),
                MigrationType::Simple,
                AssertSqlSafe(store.dialect.ddl(sql)).into_sql_str(),
                false,
            )
        })
        .collect();
    let mut migrator = Migrator::with_migrations(migrations);
    migrator.dangerous_set_table_name(table);
    let mut conn = store.pool.acquire().await?;
    migrator.run(&mut *conn).await?;
    Ok(())
}

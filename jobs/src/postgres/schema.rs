//! The schema of the shared job tables: embedded migrations applied at start in one
//! transaction under an advisory lock (so replicas that start together apply each once), and
//! the check that a replica's data directory is the one the database belongs to.

use crate::clock::now_ms;
use crate::error::StoreError;
use deadpool_postgres::Pool;
use std::path::Path;

/// Key of the advisory lock that serialises migrations (any fixed 64-bit number).
const MIGRATION_LOCK: i64 = 0x7570_6c69_6674_6a62; // "upliftjb"

/// The schema, in order; each runs once, in the start-up transaction.
pub const MIGRATIONS: [(i32, &str); 3] = [
    (
        1,
        "CREATE TABLE uplift_jobs (
        id TEXT PRIMARY KEY,
        seq BIGINT GENERATED ALWAYS AS IDENTITY UNIQUE,
        state TEXT NOT NULL,
        progress DOUBLE PRECISION NOT NULL DEFAULT 0,
        model TEXT NOT NULL,
        name TEXT NOT NULL,
        params TEXT NOT NULL,
        input_bytes BIGINT NOT NULL,
        created_ms BIGINT NOT NULL,
        started_ms BIGINT,
        finished_ms BIGINT,
        attempts BIGINT NOT NULL DEFAULT 0,
        error TEXT,
        artifacts TEXT,
        report TEXT,
        replica TEXT,
        artifact_dir TEXT,
        lease_expires_at TIMESTAMPTZ
    );
    CREATE INDEX uplift_jobs_claimable ON uplift_jobs (seq) WHERE state IN ('queued', 'running');
    CREATE TABLE uplift_job_claims (
        job_id TEXT NOT NULL REFERENCES uplift_jobs (id) ON DELETE CASCADE,
        attempt BIGINT NOT NULL,
        replica TEXT NOT NULL,
        claimed_ms BIGINT NOT NULL,
        ended_ms BIGINT,
        outcome TEXT,
        PRIMARY KEY (job_id, attempt)
    );
    CREATE TABLE uplift_meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);",
    ),
    // Where a running attempt is, for status reads on any replica.
    (
        2,
        "ALTER TABLE uplift_jobs ADD COLUMN stage TEXT,
            ADD COLUMN stage_fraction DOUBLE PRECISION, ADD COLUMN eta_s DOUBLE PRECISION;",
    ),
    // What each job holds on disk and is expected to write, for retention and the quota.
    (
        3,
        "ALTER TABLE uplift_jobs ADD COLUMN artifact_bytes BIGINT,
            ADD COLUMN estimate_bytes BIGINT;
        UPDATE uplift_jobs SET artifact_bytes = (
            SELECT COALESCE(SUM((e->>'bytes')::bigint), 0)
            FROM jsonb_array_elements(artifacts::jsonb) e)
        WHERE artifacts IS NOT NULL AND state = 'done';
        CREATE INDEX uplift_jobs_finished ON uplift_jobs (finished_ms)
            WHERE state IN ('done', 'failed', 'cancelled');",
    ),
];

/// The file in the data directory that names it; the database keeps the same token, so a
/// replica whose `--data-dir` is not the shared volume refuses to start.
pub const DATA_DIR_TOKEN: &str = "store-id";

/// Applies the missing migrations and checks the data directory, under the advisory lock.
pub(super) async fn migrate(pool: &Pool, data_dir: &Path) -> Result<(), StoreError> {
    let mut client = pool.get().await?;
    let tx = client.transaction().await?;
    tx.execute("SELECT pg_advisory_xact_lock($1)", &[&MIGRATION_LOCK])
        .await?;
    tx.batch_execute("SET LOCAL client_min_messages = warning")
        .await?;
    tx.batch_execute(
        "CREATE TABLE IF NOT EXISTS uplift_migrations (
            version INTEGER PRIMARY KEY,
            applied_at TIMESTAMPTZ NOT NULL DEFAULT now()
        )",
    )
    .await?;
    let applied: Vec<i32> = tx
        .query("SELECT version FROM uplift_migrations", &[])
        .await?
        .iter()
        .map(|r| r.try_get(0))
        .collect::<Result<_, _>>()?;
    for (version, sql) in MIGRATIONS {
        if applied.contains(&version) {
            continue;
        }
        tx.batch_execute(sql).await?;
        tx.execute(
            "INSERT INTO uplift_migrations (version) VALUES ($1)",
            &[&version],
        )
        .await?;
        tracing::info!(version, "job database: migration applied");
    }
    let token: Option<String> = tx
        .query_opt(
            "SELECT value FROM uplift_meta WHERE key = 'data_dir_token'",
            &[],
        )
        .await?
        .map(|r| r.try_get(0))
        .transpose()?;
    let file = data_dir.join(DATA_DIR_TOKEN);
    let on_disk = std::fs::read_to_string(&file)
        .ok()
        .map(|s| s.trim().to_string());
    match (token, on_disk) {
        (Some(db), Some(disk)) if db == disk => {}
        (Some(db), Some(disk)) => {
            return Err(StoreError::Other(format!(
                "{} holds store token {disk:?} but the job database belongs to the data \
                 directory with token {db:?}: --data-dir must be the volume every replica \
                 mounts",
                file.display()
            )))
        }
        (Some(db), None) => {
            return Err(StoreError::Other(format!(
                "the job database belongs to a data directory with token {db:?}, and {} \
                 has none: --data-dir must be the shared volume every replica mounts (if \
                 that volume was replaced, delete the row: DELETE FROM uplift_meta WHERE \
                 key = 'data_dir_token')",
                data_dir.display()
            )))
        }
        (None, disk) => {
            let value = match disk {
                Some(v) if !v.is_empty() => v,
                _ => {
                    let v = fresh_token();
                    uplift_durable::write_atomic(&file, format!("{v}\n").as_bytes()).map_err(
                        |e| StoreError::Other(format!("cannot write {}: {e}", file.display())),
                    )?;
                    v
                }
            };
            tx.execute(
                "INSERT INTO uplift_meta (key, value) VALUES ('data_dir_token', $1)",
                &[&value],
            )
            .await?;
        }
    }
    tx.commit().await?;
    Ok(())
}

/// A fresh random token naming a data directory.
fn fresh_token() -> String {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_i64(now_ms());
    h.write_u32(std::process::id());
    let a = h.finish();
    h.write_u64(a);
    format!("{a:016x}{:016x}", h.finish())
}

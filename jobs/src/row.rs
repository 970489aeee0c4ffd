//! The one column list both engines select, and the one way they read a row of it.

/// The columns every record query selects, in the order [`record_from_row!`] reads them.
pub(crate) const COLUMNS: &str = "id, seq, state, progress, model, name, params, input_bytes, \
                                  created_ms, started_ms, finished_ms, attempts, error, artifacts, \
                                  report, replica, artifact_dir, stage, stage_fraction, eta_s";

/// The assignments that clear a heartbeat's stage: every move out of `running` makes them.
pub(crate) const CLEAR_STAGE: &str = "stage = NULL, stage_fraction = NULL, eta_s = NULL";

/// A [`crate::JobRecord`] from a row selected with [`COLUMNS`]. `$get` names the driver's
/// fallible getter by position (`get` for rusqlite, `try_get` for tokio-postgres), so both
/// engines read one column list one way; the caller's error type takes each `?`.
macro_rules! record_from_row {
    ($row:expr, $get:ident) => {{
        let row = $row;
        let state: String = row.$get(2)?;
        let artifacts: Option<String> = row.$get(13)?;
        Ok($crate::record::JobRecord {
            id: row.$get(0)?,
            seq: row.$get(1)?,
            state: uplift_api::JobState::from_name(&state),
            progress: row.$get(3)?,
            model: row.$get(4)?,
            name: row.$get(5)?,
            params: row.$get(6)?,
            input_bytes: row.$get::<_, i64>(7)?.max(0) as u64,
            created_ms: row.$get(8)?,
            started_ms: row.$get(9)?,
            finished_ms: row.$get(10)?,
            attempts: row.$get(11)?,
            error: row.$get(12)?,
            artifacts: artifacts
                .and_then(|a| serde_json::from_str(&a).ok())
                .unwrap_or_default(),
            report: row.$get(14)?,
            replica: row.$get(15)?,
            artifact_dir: row.$get(16)?,
            beat: $crate::record::Beat {
                fraction: row.$get(3)?,
                stage: row.$get(17)?,
                stage_fraction: row.$get(18)?,
                eta_s: row.$get(19)?,
            },
        })
    }};
}
pub(crate) use record_from_row;

//! Command line and environment configuration (`clap`); every flag has an `UPLIFT_*` variable.

use clap::Parser;
use std::path::PathBuf;
use std::time::Duration;

/// Whether `t` is an RFC 6750 `b64token`: `1*( ALPHA / DIGIT / "-" / "." / "_" / "~" / "+" /
/// "/" ) *"="`, the only form a bearer token can take in the header.
pub fn is_b64token(t: &[u8]) -> bool {
    let body = t.iter().rposition(|&b| b != b'=').map_or(0, |i| i + 1);
    body > 0
        && t[..body]
            .iter()
            .all(|&b| b.is_ascii_alphanumeric() || b"-._~+/".contains(&b))
}

/// Environment variable holding the optional bearer token (never a flag: flags show in `ps`).
pub const TOKEN_ENV: &str = "UPLIFT_TOKEN";

/// `uplift-server`: serves RGB → reflectance spectrum queries over HTTP.
#[derive(Parser, Debug, Clone)]
#[command(
    name = "uplift-server",
    version,
    about,
    long_about = None,
    after_help = "Environment: UPLIFT_TOKEN=<token> requires `Authorization: Bearer <token>` on every route \
                  except /healthz and /readyz. RUST_LOG sets the log filter (default info).\n\
                  Routes: /healthz /readyz /metrics /openapi.json /v1/models /v1/models/{id} /v1/models/{id}/uplift /v1/lights /v1/lights/{id} /v1/lights/{id}/spectrum /v1/jobs /v1/jobs/{id} /v1/jobs/{id}/artifacts/{name} (the last three with --jobs)"
)]
pub struct Config {
    /// A model file to serve (repeatable; id = file stem). Env: comma-separated list.
    #[arg(
        long = "model",
        value_name = "FILE",
        env = "UPLIFT_MODEL",
        value_delimiter = ','
    )]
    pub models: Vec<PathBuf>,
    /// An emission model file to serve at `/v1/lights/{id}` (`uplift fit --emission`;
    /// repeatable; id = file stem). Env: comma-separated list.
    #[arg(
        long = "emission-model",
        value_name = "FILE",
        env = "UPLIFT_EMISSION_MODEL",
        value_delimiter = ','
    )]
    pub emission_models: Vec<PathBuf>,
    /// Serve every `*.uplift` file in this directory (id = file stem).
    #[arg(long, value_name = "DIR", env = "UPLIFT_MODELS_DIR")]
    pub models_dir: Option<PathBuf>,
    /// Address to listen on (`host:port`; port 0 picks a free one, printed on stdout).
    #[arg(
        long,
        value_name = "ADDR",
        env = "UPLIFT_LISTEN",
        default_value = "127.0.0.1:8080"
    )]
    pub listen: String,
    /// Where the default model is fitted and cached when no model is given.
    #[arg(long, value_name = "DIR", env = "UPLIFT_CACHE_DIR")]
    pub cache_dir: Option<PathBuf>,
    /// Largest request body accepted, bytes (larger → 413).
    #[arg(long, value_name = "N", env = "UPLIFT_MAX_BODY_BYTES", default_value_t = 16 << 20)]
    pub max_body_bytes: usize,
    /// Most colours in one request (more → 413); output is also capped at N × 81 samples.
    #[arg(
        long,
        value_name = "N",
        env = "UPLIFT_MAX_COLOURS",
        default_value_t = 100_000
    )]
    pub max_colours: usize,
    /// Longest time to answer a /v1 request, milliseconds (longer → 503 timeout).
    #[arg(
        long,
        value_name = "N",
        env = "UPLIFT_TIMEOUT_MS",
        default_value_t = 10_000
    )]
    pub timeout_ms: u64,
    /// Most /v1 requests in flight at once (more → 503 overloaded, with Retry-After).
    #[arg(
        long,
        value_name = "N",
        env = "UPLIFT_MAX_CONCURRENT",
        default_value_t = 1024
    )]
    pub max_concurrent: usize,
    /// Most connections open at once; past it, new connections wait in the listen backlog
    /// until one closes (keep it below the process's open-file limit).
    #[arg(
        long,
        value_name = "N",
        env = "UPLIFT_MAX_CONNECTIONS",
        default_value_t = 4096
    )]
    pub max_connections: usize,
    /// How long a client may take to send a request head, milliseconds, counted from its first
    /// byte (from accept on a new connection); slower or silent connections are closed.
    #[arg(
        long,
        value_name = "N",
        env = "UPLIFT_HEADER_READ_TIMEOUT_MS",
        default_value_t = 10_000
    )]
    pub header_read_timeout_ms: u64,
    /// How long a kept-alive connection may sit idle between requests, milliseconds, before it
    /// is closed (0 turns keep-alive off: one request per connection).
    #[arg(
        long,
        value_name = "N",
        env = "UPLIFT_KEEP_ALIVE_TIMEOUT_MS",
        default_value_t = 75_000
    )]
    pub keep_alive_timeout_ms: u64,
    /// Threads computing large batches (default: the number of cores).
    #[arg(long, value_name = "N", env = "UPLIFT_COMPUTE_THREADS")]
    pub compute_threads: Option<usize>,
    /// After SIGTERM/SIGINT, how long in-flight requests may take before the server exits anyway.
    #[arg(
        long,
        value_name = "N",
        env = "UPLIFT_SHUTDOWN_GRACE_MS",
        default_value_t = 30_000
    )]
    pub shutdown_grace_ms: u64,
    /// Serve the durable texture job API (`/v1/jobs`). Off by default. With the default
    /// SQLite store only a single-replica job service may turn it on; with `--jobs-db` any
    /// number of replicas share one queue.
    #[arg(long, env = "UPLIFT_JOBS")]
    pub jobs: bool,
    /// Where jobs keep their uploads and artifacts, and with SQLite their database (default:
    /// `<cache dir>/jobs`; needs `--jobs`). With `--jobs-db` it must be given, and be the
    /// volume every replica mounts.
    #[arg(long, value_name = "DIR", env = "UPLIFT_DATA_DIR")]
    pub data_dir: Option<PathBuf>,
    /// The job records in a PostgreSQL database shared by many replicas
    /// (`postgres://user[:password]@host[:port]/db`; needs `--jobs`). Default: SQLite in the
    /// data directory, one replica.
    #[arg(
        long,
        value_name = "URL",
        env = "UPLIFT_JOBS_DB",
        hide_env_values = true
    )]
    pub jobs_db: Option<String>,
    /// How long a replica's claim on a running job holds without a heartbeat, milliseconds
    /// (heartbeats come every third of it); a dead replica's job is claimed again after it.
    #[arg(
        long,
        value_name = "N",
        env = "UPLIFT_JOB_LEASE_MS",
        default_value_t = 30_000
    )]
    pub job_lease_ms: u64,
    /// This replica's name in the job records (default: host name and process id).
    #[arg(long, value_name = "NAME", env = "UPLIFT_REPLICA_ID")]
    pub replica_id: Option<String>,
    /// Largest texture upload to `POST /v1/jobs`, bytes (larger → 413).
    #[arg(long, value_name = "N", env = "UPLIFT_MAX_UPLOAD_BYTES", default_value_t = 512 << 20)]
    pub max_upload_bytes: usize,
    /// Uploads to `POST /v1/jobs` received at once (more → 503 overloaded, with Retry-After);
    /// each is streamed to disk, so memory does not grow with upload size.
    #[arg(
        long,
        value_name = "N",
        env = "UPLIFT_MAX_CONCURRENT_UPLOADS",
        default_value_t = 4
    )]
    pub max_concurrent_uploads: usize,
    /// Of those, the most one client (by IP address) may hold at once (more → 503 overloaded);
    /// by default all of them.
    #[arg(long, value_name = "N", env = "UPLIFT_MAX_UPLOADS_PER_CLIENT")]
    pub max_uploads_per_client: Option<usize>,
    /// Least pace of an upload, bytes per second, held over each window of
    /// --upload-rate-window-ms after the first (slower → 408, and its slot is free); 0 = off.
    #[arg(
        long,
        value_name = "BYTES",
        env = "UPLIFT_MIN_UPLOAD_RATE",
        default_value_t = 16_384
    )]
    pub min_upload_rate: u64,
    /// The window over which --min-upload-rate is held, milliseconds; the first window is a
    /// grace period, so a stalled upload is cut after one to two windows.
    #[arg(
        long,
        value_name = "N",
        env = "UPLIFT_UPLOAD_RATE_WINDOW_MS",
        default_value_t = 5_000
    )]
    pub upload_rate_window_ms: u64,
    /// Longest time an upload's body may take to arrive, milliseconds (longer → 408).
    #[arg(
        long,
        value_name = "N",
        env = "UPLIFT_UPLOAD_TIMEOUT_MS",
        default_value_t = 300_000
    )]
    pub upload_timeout_ms: u64,
    /// Largest texture a job accepts, pixels (larger → the job fails before decoding).
    #[arg(long, value_name = "N", env = "UPLIFT_MAX_JOB_PIXELS", default_value_t = uplift_texture::DEFAULT_MAX_PIXELS)]
    pub max_job_pixels: u64,
    /// Jobs processed at once; the others wait in the queue.
    #[arg(
        long,
        value_name = "N",
        env = "UPLIFT_MAX_CONCURRENT_JOBS",
        default_value_t = 1
    )]
    pub max_concurrent_jobs: usize,
    /// Remove finished jobs (done, failed, cancelled) and their artifacts this long after they
    /// finished: a number and a unit, `90s`, `30m`, `12h`, `7d` (default: kept until deleted).
    #[arg(long, value_name = "DURATION", env = "UPLIFT_JOB_RETENTION", value_parser = parse_duration)]
    pub job_retention: Option<Duration>,
    /// Most bytes the finished jobs' artifacts may hold: the oldest finished are removed past
    /// it, and a submission whose estimated output cannot fit is refused (507). Default: no
    /// limit.
    #[arg(long, value_name = "BYTES", env = "UPLIFT_MAX_ARTIFACT_BYTES")]
    pub max_artifact_bytes: Option<u64>,
    /// Free space to keep on the data directory's file system: a submission whose estimated
    /// output (with the unfinished jobs') would leave less is refused (507). Default: the
    /// check runs with no margin when --max-artifact-bytes is given, and not at all otherwise.
    #[arg(long, value_name = "BYTES", env = "UPLIFT_MIN_FREE_BYTES")]
    pub min_free_bytes: Option<u64>,
    /// How often retention sweeps, milliseconds (default: a tenth of --job-retention, within
    /// 1 s..=60 s).
    #[arg(long, value_name = "N", env = "UPLIFT_RETENTION_SWEEP_MS")]
    pub retention_sweep_ms: Option<u64>,
    /// Log JSON lines instead of text (logs go to stderr; filter with RUST_LOG).
    #[arg(long, env = "UPLIFT_LOG_JSON")]
    pub log_json: bool,
    /// Bearer token required on every route except /healthz and /readyz (from `UPLIFT_TOKEN`).
    #[arg(skip)]
    pub token: Option<String>,
}

impl Config {
    /// Parses flags and environment, reading the token from `UPLIFT_TOKEN` (empty = none).
    pub fn from_env_and_args() -> Config {
        let mut c = Config::parse();
        c.token = std::env::var(TOKEN_ENV).ok().filter(|t| !t.is_empty());
        c
    }

    /// Checks values that clap cannot.
    pub fn validate(&self) -> Result<(), String> {
        if let Some(t) = &self.token {
            if !is_b64token(t.as_bytes()) {
                return Err(format!(
                    "{TOKEN_ENV} must be one RFC 6750 b64token (letters, digits and -._~+/, \
                     then optional '='), which is all a client can send after `Bearer `"
                ));
            }
        }
        if self.max_body_bytes == 0 {
            return Err("--max-body-bytes must be at least 1".into());
        }
        if self.max_colours == 0 {
            return Err("--max-colours must be at least 1".into());
        }
        if self.timeout_ms == 0 {
            return Err("--timeout-ms must be at least 1".into());
        }
        if self.max_concurrent == 0 {
            return Err("--max-concurrent must be at least 1".into());
        }
        if !(1..=1_000_000).contains(&self.max_connections) {
            return Err("--max-connections must be in 1..=1000000".into());
        }
        if self.header_read_timeout_ms == 0 {
            return Err("--header-read-timeout-ms must be at least 1".into());
        }
        if self.max_concurrent_uploads == 0 {
            return Err("--max-concurrent-uploads must be at least 1".into());
        }
        if self.max_uploads_per_client == Some(0) {
            return Err("--max-uploads-per-client must be at least 1".into());
        }
        if self.upload_timeout_ms == 0 {
            return Err("--upload-timeout-ms must be at least 1".into());
        }
        if self.upload_rate_window_ms == 0 {
            return Err("--upload-rate-window-ms must be at least 1".into());
        }
        if self.max_upload_bytes == 0 {
            return Err("--max-upload-bytes must be at least 1".into());
        }
        if self.max_job_pixels == 0 || self.max_job_pixels > u32::MAX as u64 {
            return Err("--max-job-pixels must be in 1..=4294967295".into());
        }
        if self.max_concurrent_jobs == 0 {
            return Err("--max-concurrent-jobs must be at least 1".into());
        }
        if self.data_dir.is_some() && !self.jobs {
            return Err(
                "--data-dir (UPLIFT_DATA_DIR) is the job store's directory; turn the job API on with --jobs (UPLIFT_JOBS=true)"
                    .into(),
            );
        }
        if let Some(url) = &self.jobs_db {
            if !self.jobs {
                return Err(
                    "--jobs-db (UPLIFT_JOBS_DB) is the job database; turn the job API on with --jobs (UPLIFT_JOBS=true)"
                        .into(),
                );
            }
            if !(url.starts_with("postgres://") || url.starts_with("postgresql://")) {
                return Err(
                    "--jobs-db must be a PostgreSQL URL, postgres://user@host:port/database (without it jobs use SQLite in --data-dir)"
                        .into(),
                );
            }
            if self.data_dir.is_none() {
                return Err(
                    "--jobs-db needs --data-dir (UPLIFT_DATA_DIR): the uploads and artifacts directory every replica mounts"
                        .into(),
                );
            }
        }
        if !(300..=86_400_000).contains(&self.job_lease_ms) {
            return Err("--job-lease-ms must be in 300..=86400000".into());
        }
        if let Some(r) = &self.replica_id {
            if r.trim().is_empty() || r.len() > 200 {
                return Err("--replica-id must be 1 to 200 characters".into());
            }
        }
        let retention = [
            ("--job-retention", self.job_retention.is_some()),
            ("--max-artifact-bytes", self.max_artifact_bytes.is_some()),
            ("--min-free-bytes", self.min_free_bytes.is_some()),
            ("--retention-sweep-ms", self.retention_sweep_ms.is_some()),
        ];
        if let Some((flag, _)) = retention.iter().find(|(_, on)| *on && !self.jobs) {
            return Err(format!(
                "{flag} governs the job store; turn the job API on with --jobs (UPLIFT_JOBS=true)"
            ));
        }
        if self.job_retention == Some(Duration::ZERO) {
            return Err("--job-retention must be longer than 0".into());
        }
        if self.max_artifact_bytes == Some(0) {
            return Err("--max-artifact-bytes must be at least 1".into());
        }
        if self.retention_sweep_ms == Some(0) {
            return Err("--retention-sweep-ms must be at least 1".into());
        }
        if self.compute_threads == Some(0) {
            return Err("--compute-threads must be at least 1".into());
        }
        Ok(())
    }

    /// The request timeout.
    pub fn timeout(&self) -> Duration {
        Duration::from_millis(self.timeout_ms)
    }

    /// The connection limits.
    pub(crate) fn conn_limits(&self) -> crate::serve::ConnLimits {
        crate::serve::ConnLimits {
            max_connections: self.max_connections,
            header_read_timeout: Duration::from_millis(self.header_read_timeout_ms),
            keep_alive_timeout: Duration::from_millis(self.keep_alive_timeout_ms),
        }
    }

    /// How often retention sweeps: `--retention-sweep-ms`, or a tenth of `--job-retention`
    /// within 1 s..=60 s, or 60 s.
    pub fn retention_sweep(&self) -> Duration {
        match (self.retention_sweep_ms, self.job_retention) {
            (Some(ms), _) => Duration::from_millis(ms),
            (None, Some(age)) => (age / 10).clamp(Duration::from_secs(1), Duration::from_secs(60)),
            (None, None) => Duration::from_secs(60),
        }
    }

    /// Compute threads to use.
    pub fn threads(&self) -> usize {
        self.compute_threads.unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(2)
        })
    }
}

/// A duration flag: a whole number and a unit, `s`, `m`, `h` or `d` (`90s`, `12h`, `7d`).
pub fn parse_duration(s: &str) -> Result<Duration, String> {
    let t = s.trim();
    let split = t.find(|c: char| !c.is_ascii_digit()).unwrap_or(t.len());
    let (n, unit) = t.split_at(split);
    let secs_per: u64 = match unit {
        "s" => 1,
        "m" => 60,
        "h" => 3600,
        "d" => 86_400,
        _ => {
            return Err(format!(
                "{s:?} is not a duration: give a whole number and a unit, s, m, h or d \
                 (e.g. 90s, 30m, 12h, 7d)"
            ))
        }
    };
    let n: u64 = n.parse().map_err(|_| {
        format!("{s:?} is not a duration: it needs a whole number before the unit (e.g. 7d)")
    })?;
    n.checked_mul(secs_per)
        .filter(|&secs| secs <= 100 * 365 * 86_400)
        .map(Duration::from_secs)
        .ok_or_else(|| format!("{s:?} is longer than 100 years"))
}

impl Default for Config {
    fn default() -> Self {
        Config {
            models: vec![],
            emission_models: vec![],
            models_dir: None,
            listen: "127.0.0.1:8080".into(),
            cache_dir: None,
            max_body_bytes: 16 << 20,
            max_colours: 100_000,
            timeout_ms: 10_000,
            max_concurrent: 1024,
            max_connections: 4096,
            header_read_timeout_ms: 10_000,
            keep_alive_timeout_ms: 75_000,
            compute_threads: None,
            shutdown_grace_ms: 30_000,
            jobs: false,
            data_dir: None,
            jobs_db: None,
            job_lease_ms: 30_000,
            replica_id: None,
            max_upload_bytes: 512 << 20,
            max_concurrent_uploads: 4,
            max_uploads_per_client: None,
            upload_timeout_ms: 300_000,
            min_upload_rate: 16_384,
            upload_rate_window_ms: 5_000,
            max_job_pixels: uplift_texture::DEFAULT_MAX_PIXELS,
            max_concurrent_jobs: 1,
            job_retention: None,
            max_artifact_bytes: None,
            min_free_bytes: None,
            retention_sweep_ms: None,
            log_json: false,
            token: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(f: impl FnOnce(&mut Config)) -> Result<(), String> {
        let mut c = Config::default();
        f(&mut c);
        c.validate()
    }

    #[test]
    fn durations_take_a_number_and_a_unit() {
        assert_eq!(parse_duration("90s"), Ok(Duration::from_secs(90)));
        assert_eq!(parse_duration("30m"), Ok(Duration::from_secs(1800)));
        assert_eq!(parse_duration("12h"), Ok(Duration::from_secs(43_200)));
        assert_eq!(parse_duration("7d"), Ok(Duration::from_secs(604_800)));
        for bad in [
            "",
            "7",
            "d",
            "7w",
            "-1d",
            "1.5h",
            "7 d",
            "99999999999999999999d",
        ] {
            let e = parse_duration(bad).unwrap_err();
            assert!(e.contains("duration") || e.contains("years"), "{bad}: {e}");
        }
        let e = with(|c| c.job_retention = Some(Duration::from_secs(60))).unwrap_err();
        assert!(e.contains("--job-retention") && e.contains("--jobs"), "{e}");
        let sweep = |r: u64| {
            let c = Config {
                job_retention: Some(Duration::from_secs(r)),
                ..Config::default()
            };
            c.retention_sweep().as_secs()
        };
        assert_eq!((sweep(5), sweep(300), sweep(7 * 86_400)), (1, 30, 60));
    }

    #[test]
    fn the_job_database_needs_jobs_a_postgres_url_and_a_data_dir() {
        let url = "postgres://u@h:5432/db".to_string();
        let e = with(|c| c.jobs_db = Some(url.clone())).unwrap_err();
        assert!(e.contains("--jobs"), "{e}");
        let e = with(|c| {
            c.jobs = true;
            c.jobs_db = Some("mysql://h/db".into());
        })
        .unwrap_err();
        assert!(e.contains("PostgreSQL URL"), "{e}");
        let e = with(|c| {
            c.jobs = true;
            c.jobs_db = Some(url.clone());
        })
        .unwrap_err();
        assert!(e.contains("--data-dir"), "{e}");
        assert!(with(|c| {
            c.jobs = true;
            c.jobs_db = Some(url.clone());
            c.data_dir = Some("/shared".into());
        })
        .is_ok());
        let e = with(|c| c.job_lease_ms = 10).unwrap_err();
        assert!(e.contains("--job-lease-ms"), "{e}");
        let e = with(|c| c.replica_id = Some(" ".into())).unwrap_err();
        assert!(e.contains("--replica-id"), "{e}");
    }
}

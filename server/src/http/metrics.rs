//! Prometheus metrics, kept in atomics: request counts and latency histograms per method, route
//! and status, requests in flight, colours uplifted per model, model info, readiness.

use axum::extract::{MatchedPath, Request, State};
use axum::middleware::Next;
use axum::response::Response;
use std::collections::HashMap;
use std::fmt::Write;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, RwLock};
use std::time::Instant;

/// Upper bounds of the latency histogram buckets, seconds.
pub const BUCKETS: [f64; 16] = [
    0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5,
    5.0, 10.0,
];

/// Label of requests that matched no route.
pub const UNMATCHED: &str = "unmatched";

/// One (method, route, status) series: a count and a latency histogram.
#[derive(Default)]
struct Series {
    count: AtomicU64,
    sum_ns: AtomicU64,
    buckets: [AtomicU64; BUCKETS.len()],
}

impl Series {
    fn observe(&self, seconds: f64) {
        self.count.fetch_add(1, Ordering::Relaxed);
        self.sum_ns
            .fetch_add((seconds * 1e9) as u64, Ordering::Relaxed);
        if let Some(i) = BUCKETS.iter().position(|&b| seconds <= b) {
            self.buckets[i].fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// A series key: (HTTP method, status code).
type MethodStatus = (&'static str, u16);

/// Every series of one route.
#[derive(Default)]
struct RouteSeries(RwLock<Vec<(MethodStatus, Arc<Series>)>>);

impl RouteSeries {
    fn get(&self, key: MethodStatus) -> Arc<Series> {
        if let Ok(v) = self.0.read() {
            if let Some((_, s)) = v.iter().find(|(k, _)| *k == key) {
                return s.clone();
            }
        }
        let mut v = self.0.write().unwrap_or_else(|e| e.into_inner());
        if let Some((_, s)) = v.iter().find(|(k, _)| *k == key) {
            return s.clone();
        }
        let s = Arc::new(Series::default());
        v.push((key, s.clone()));
        s
    }
}

/// The service's metrics.
#[derive(Default)]
pub struct Metrics {
    routes: RwLock<HashMap<String, Arc<RouteSeries>>>,
    in_flight: AtomicI64,
}

/// A model's line in the exposition, supplied by the state when rendering.
pub struct ModelLine<'a> {
    /// Model id.
    pub id: &'a str,
    /// Gamut name.
    pub gamut: &'a str,
    /// Constraints honoured.
    pub constraints: usize,
    /// Tree nodes.
    pub nodes: usize,
    /// Bytes of cached spectra.
    pub cached_bytes: usize,
    /// Colours uplifted so far.
    pub colours: u64,
    /// Uplift requests answered successfully so far.
    pub requests: u64,
}

fn method_label(m: &axum::http::Method) -> &'static str {
    match m.as_str() {
        "GET" => "GET",
        "POST" => "POST",
        "HEAD" => "HEAD",
        "PUT" => "PUT",
        "DELETE" => "DELETE",
        "PATCH" => "PATCH",
        "OPTIONS" => "OPTIONS",
        _ => "OTHER",
    }
}

/// Keeps the in-flight gauge right even when a request is dropped mid-way.
struct InFlight<'a>(&'a AtomicI64);

impl Drop for InFlight<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::Relaxed);
    }
}

impl Metrics {
    fn route(&self, route: &str) -> Arc<RouteSeries> {
        if let Ok(m) = self.routes.read() {
            if let Some(r) = m.get(route) {
                return r.clone();
            }
        }
        let mut m = self.routes.write().unwrap_or_else(|e| e.into_inner());
        m.entry(route.to_string()).or_default().clone()
    }

    /// Records one finished request.
    pub fn observe(&self, method: &'static str, route: &str, status: u16, seconds: f64) {
        self.route(route).get((method, status)).observe(seconds);
    }

    /// Requests in flight now.
    pub fn in_flight(&self) -> i64 {
        self.in_flight.load(Ordering::Relaxed)
    }

    /// The text exposition format (version 0.0.4).
    pub fn render(&self, ready: bool, models: &[ModelLine]) -> String {
        let mut out = String::with_capacity(8192);
        let _ = writeln!(out, "# HELP uplift_http_requests_total HTTP requests answered, by method, route and status.");
        let _ = writeln!(out, "# TYPE uplift_http_requests_total counter");
        let mut rows: Vec<(String, MethodStatus, Arc<Series>)> = Vec::new();
        if let Ok(m) = self.routes.read() {
            for (route, rs) in m.iter() {
                if let Ok(v) = rs.0.read() {
                    rows.extend(v.iter().map(|(k, s)| (route.clone(), *k, s.clone())));
                }
            }
        }
        rows.sort_by(|a, b| (&a.0, a.1).cmp(&(&b.0, b.1)));
        for (route, (method, status), s) in &rows {
            let _ = writeln!(
                out,
                "uplift_http_requests_total{{method=\"{method}\",route=\"{}\",status=\"{status}\"}} {}",
                escape(route),
                s.count.load(Ordering::Relaxed)
            );
        }
        let _ = writeln!(
            out,
            "# HELP uplift_http_request_duration_seconds Time from request head to response head."
        );
        let _ = writeln!(out, "# TYPE uplift_http_request_duration_seconds histogram");
        for (route, (method, status), s) in &rows {
            let labels = format!(
                "method=\"{method}\",route=\"{}\",status=\"{status}\"",
                escape(route)
            );
            let mut cumulative = 0;
            for (b, n) in BUCKETS.iter().zip(&s.buckets) {
                cumulative += n.load(Ordering::Relaxed);
                let _ = writeln!(out, "uplift_http_request_duration_seconds_bucket{{{labels},le=\"{b}\"}} {cumulative}");
            }
            let count = s.count.load(Ordering::Relaxed);
            let _ = writeln!(
                out,
                "uplift_http_request_duration_seconds_bucket{{{labels},le=\"+Inf\"}} {count}"
            );
            let sum = s.sum_ns.load(Ordering::Relaxed) as f64 / 1e9;
            let _ = writeln!(
                out,
                "uplift_http_request_duration_seconds_sum{{{labels}}} {sum}"
            );
            let _ = writeln!(
                out,
                "uplift_http_request_duration_seconds_count{{{labels}}} {count}"
            );
        }
        let _ = writeln!(
            out,
            "# HELP uplift_http_requests_in_flight HTTP requests being served now."
        );
        let _ = writeln!(out, "# TYPE uplift_http_requests_in_flight gauge");
        let _ = writeln!(out, "uplift_http_requests_in_flight {}", self.in_flight());
        let _ = writeln!(out, "# HELP uplift_ready 1 when every model is loaded.");
        let _ = writeln!(out, "# TYPE uplift_ready gauge");
        let _ = writeln!(out, "uplift_ready {}", ready as u8);
        per_model(
            &mut out,
            "uplift_colours_served_total",
            "counter",
            "Colours uplifted to spectra, by model.",
            models,
            |m| m.colours,
        );
        per_model(
            &mut out,
            "uplift_queries_served_total",
            "counter",
            "Uplift requests answered with spectra, by model.",
            models,
            |m| m.requests,
        );
        let _ = writeln!(out, "# HELP uplift_model_info Models served (value 1), with their gamut and sizes as labels.");
        let _ = writeln!(out, "# TYPE uplift_model_info gauge");
        for m in models {
            let _ = writeln!(
                out,
                "uplift_model_info{{model=\"{}\",gamut=\"{}\",constraints=\"{}\",nodes=\"{}\"}} 1",
                escape(m.id),
                m.gamut,
                m.constraints,
                m.nodes
            );
        }
        per_model(
            &mut out,
            "uplift_model_cached_bytes",
            "gauge",
            "Bytes of cached vertex spectra, by model.",
            models,
            |m| m.cached_bytes as u64,
        );
        out
    }
}

/// The job store's lines: what its jobs hold and what retention did on this replica.
pub struct JobLines {
    /// Bytes the done jobs' artifacts hold and queued/running jobs' estimated output, and the
    /// finished jobs kept (`None` when the store did not answer).
    pub usage: Option<uplift_jobs::Usage>,
    /// `--max-artifact-bytes`, if given.
    pub quota: Option<u64>,
    /// Finished jobs removed by retention here since start.
    pub expired: u64,
    /// Finished jobs removed by `DELETE` here since start.
    pub deleted: u64,
    /// Submissions refused for storage here since start.
    pub refused: u64,
}

/// Appends the job store's lines to an exposition.
pub fn render_jobs(out: &mut String, j: &JobLines) {
    let mut line = |name: &str, kind: &str, help: &str, value: u64| {
        let _ = writeln!(out, "# HELP {name} {help}");
        let _ = writeln!(out, "# TYPE {name} {kind}");
        let _ = writeln!(out, "{name} {value}");
    };
    if let Some(u) = j.usage {
        line(
            "uplift_job_artifact_bytes",
            "gauge",
            "Bytes the done jobs' artifacts hold (all replicas).",
            u.held_bytes,
        );
        line(
            "uplift_job_pending_bytes",
            "gauge",
            "Estimated output bytes of queued and running jobs (all replicas; 0 unless submissions are checked).",
            u.pending_bytes,
        );
        line(
            "uplift_jobs_finished",
            "gauge",
            "Finished jobs kept (done, failed, cancelled; all replicas).",
            u.finished,
        );
    }
    if let Some(q) = j.quota {
        line(
            "uplift_job_artifact_bytes_limit",
            "gauge",
            "--max-artifact-bytes.",
            q,
        );
    }
    line(
        "uplift_jobs_expired_total",
        "counter",
        "Finished jobs removed by retention (age or bytes) on this replica.",
        j.expired,
    );
    line(
        "uplift_jobs_deleted_total",
        "counter",
        "Finished jobs removed by DELETE on this replica.",
        j.deleted,
    );
    line(
        "uplift_job_submissions_refused_storage_total",
        "counter",
        "Submissions refused (507) because their estimated output did not fit, on this replica.",
        j.refused,
    );
}

/// One metric with a `model` label: its HELP and TYPE lines, then a sample per model.
fn per_model(
    out: &mut String,
    name: &str,
    kind: &str,
    help: &str,
    models: &[ModelLine],
    value: impl Fn(&ModelLine) -> u64,
) {
    let _ = writeln!(out, "# HELP {name} {help}");
    let _ = writeln!(out, "# TYPE {name} {kind}");
    for m in models {
        let _ = writeln!(out, "{name}{{model=\"{}\"}} {}", escape(m.id), value(m));
    }
}

/// Escapes a label value (backslash, quote, newline).
fn escape(s: &str) -> String {
    s.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

/// Middleware: counts and times each request by its matched route (inside the router).
pub async fn track(State(metrics): State<Arc<Metrics>>, req: Request, next: Next) -> Response {
    let start = Instant::now();
    let method = method_label(req.method());
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map(|p| p.as_str().to_string());
    metrics.in_flight.fetch_add(1, Ordering::Relaxed);
    let guard = InFlight(&metrics.in_flight);
    let res = next.run(req).await;
    drop(guard);
    let route = route.as_deref().unwrap_or(UNMATCHED);
    metrics.observe(
        method,
        route,
        res.status().as_u16(),
        start.elapsed().as_secs_f64(),
    );
    res
}

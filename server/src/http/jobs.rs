//! The job routes (`/v1/jobs`): submit, list, status, artifacts, cancel; the job system
//! itself is [`crate::domain::jobs`].

use crate::domain::jobs::{content_type, estimate_output, new_id, Pace, Refusal, TextureJobs};
use crate::http::extract::{ApiQuery, ArtifactPath, JobId};
use crate::http::file_body::FileBody;
use crate::http::problem::{Kind, Problem};
use crate::http::responses;
use crate::http::state::AppState;
use crate::http::submit_query::{parse_submit, sanitise_name};
use crate::http::upload_body::{receive, too_large};
use crate::serve::ClientAddr;
use axum::body::Body;
use axum::extract::{DefaultBodyLimit, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Extension;
use serde::Serialize;
use std::sync::Arc;
use std::time::Instant;
use uplift_api::jobs::SubmitQueryParams;
use uplift_api::{
    ArtifactLink, JobList, JobState, JobStatus, JobTimings, ListQuery, SubmitQuery, Submitted,
};
use uplift_jobs::{Artifact, JobRecord, Removal, StoreError};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

/// `/v1/jobs…`, with their own body limit (`--max-upload-bytes`); the app adds no request
/// timeout to them (uploads, downloads).
pub fn router(max_upload_bytes: usize) -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(submit, list))
        .routes(routes!(status, cancel))
        .routes(routes!(artifact))
        .layer(DefaultBodyLimit::max(max_upload_bytes))
}

/// The job service (its routes are mounted only with `--jobs`, so it is there).
fn jobs_of(st: &AppState) -> Result<&Arc<TextureJobs>, Problem> {
    st.jobs
        .as_ref()
        .ok_or_else(|| Problem::new(Kind::Internal, "job route mounted without the job API"))
}

fn db_error(e: StoreError) -> Problem {
    Problem::new(Kind::Internal, format!("job database: {e}"))
}

/// The record of job `id`, or `unknown-job`.
async fn record(jobs: &TextureJobs, id: &str) -> Result<JobRecord, Problem> {
    jobs.store
        .get(id)
        .await
        .map_err(db_error)?
        .ok_or_else(|| unknown_job(id))
}

fn unknown_job(id: &str) -> Problem {
    let shown: String = id.chars().take(80).collect();
    Problem::new(Kind::UnknownJob, format!("no job {shown:?}"))
}

fn status_of(jobs: &TextureJobs, r: JobRecord) -> JobStatus {
    let url = format!("/v1/jobs/{}", r.id);
    // Running here: the pipeline's last report; on another replica: its last heartbeat.
    let beat = match r.state {
        JobState::Running => Some(jobs.live_progress(&r.id).unwrap_or_else(|| r.beat.clone())),
        _ => None,
    };
    let progress = match (r.state, &beat) {
        (JobState::Done, _) => 1.0,
        (_, Some(b)) => b.fraction,
        _ => r.progress,
    };
    let (stage, stage_fraction, eta_s) = match beat {
        Some(b) => (b.stage, b.stage_fraction, b.eta_s),
        None => (None, None, None),
    };
    let report: Option<serde_json::Value> = r
        .report
        .as_deref()
        .and_then(|s| serde_json::from_str(s).ok());
    let stages = report.as_ref().and_then(|v| v.get("timings").cloned());
    let report = report.map(|mut v| {
        if let Some(o) = v.as_object_mut() {
            o.remove("timings");
            o.remove("outputs");
            o.remove("input");
        }
        v
    });
    JobStatus {
        artifacts: r
            .artifacts
            .iter()
            .map(|a: &Artifact| ArtifactLink {
                name: a.name.clone(),
                bytes: a.bytes,
                content_type: a.content_type.clone(),
                url: format!("{url}/artifacts/{}", a.name),
            })
            .collect(),
        id: r.id,
        url,
        state: r.state,
        progress,
        stage,
        stage_fraction,
        eta_s,
        model: r.model,
        name: r.name,
        input_bytes: r.input_bytes,
        attempts: r.attempts,
        timings: JobTimings {
            created_ms: r.created_ms,
            started_ms: r.started_ms,
            finished_ms: r.finished_ms,
            stages,
        },
        error: r.error,
        report,
    }
}

/// The problem of a submission refused for storage: 507, with Retry-After when finishing jobs
/// or retention may make room.
fn storage_problem(r: Refusal) -> Problem {
    match r {
        Refusal::Unknown(e) => Problem::new(Kind::Internal, e),
        r if r.is_transient() => Problem::new(Kind::InsufficientStorage, r.to_string())
            .with_header(header::RETRY_AFTER, "30"),
        r => Problem::new(Kind::InsufficientStorage, r.to_string()),
    }
}

fn json_response(status: StatusCode, v: &impl Serialize) -> Response {
    let body = serde_json::to_vec(v).unwrap_or_default();
    (
        status,
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/json"),
        )],
        body,
    )
        .into_response()
}

/// Submits a texture (the raw request body) as a job.
#[utoipa::path(post, path = "/v1/jobs", tag = "jobs", security((), ("bearer" = [])),
    params(SubmitQueryParams),
    request_body(content = Vec<u8>, content_type = "application/octet-stream",
        description = "The texture file: PNG 8/16-bit, TIFF, JPEG or OpenEXR"),
    responses(
        (status = 202, description = "Queued; `Location` is the job's URL", body = Submitted),
        responses::MalformedSubmitQuery,
        responses::Unauthorized,
        responses::UnknownModel,
        responses::UploadTooLarge,
        responses::EncodedUpload,
        responses::InvalidSubmission,
        responses::BusyUploads,
        responses::SlowUpload,
        responses::InsufficientStorage,
    ))]
pub async fn submit(
    State(st): State<AppState>,
    client: Option<Extension<ClientAddr>>,
    query: Result<ApiQuery<SubmitQuery>, Problem>,
    body: Body,
) -> Result<Response, Problem> {
    let jobs = jobs_of(&st)?.clone();
    let ApiQuery(q) = query?;
    let params = parse_submit(&q, jobs.limits.max_job_pixels)?;
    let model = q.model.clone().unwrap_or_else(|| "default".into());
    if let Ok(reg) = st.models.registry() {
        if reg.get(&model).is_none() {
            return Err(reg.unknown(&model).into());
        }
    }
    let max = jobs.limits.max_upload_bytes as u64;
    if http_body::Body::size_hint(&body).lower() > max {
        return Err(too_large(max));
    }
    let _slot = jobs.upload_slots.clone().try_acquire_owned().map_err(|_| {
        Problem::new(
            Kind::Overloaded,
            "too many uploads in flight (--max-concurrent-uploads); retry shortly",
        )
        .with_header(header::RETRY_AFTER, "1")
    })?;
    // Then the client's share of them (a request served in-process, with no connection, has
    // none).
    let _client_slot = match client {
        Some(Extension(ClientAddr(ip))) => {
            Some(jobs.client_slots.try_take(ip).ok_or_else(|| {
                Problem::new(
                    Kind::Overloaded,
                    format!(
                        "this client already has {} uploads in flight (--max-uploads-per-client); \
                     retry when one ends",
                        jobs.client_slots.max()
                    ),
                )
                .with_header(header::RETRY_AFTER, "1")
            })?)
        }
        None => None,
    };
    let name = sanitise_name(q.name.as_deref());
    let params_json = serde_json::to_string(&params)
        .map_err(|e| Problem::new(Kind::Internal, format!("cannot encode the parameters: {e}")))?;
    let id = new_id();
    let sink = jobs.upload_sink(&id);
    let pace = Pace::start(jobs.limits.upload_pace, Instant::now());
    let len = tokio::time::timeout(jobs.limits.upload_timeout, receive(body, sink, max, pace))
        .await
        .map_err(|_| {
            Problem::new(
                Kind::SlowUpload,
                "the upload took longer than the server's --upload-timeout-ms",
            )
        })??;
    // With a quota or a free-space margin: the output estimated and checked, held until the
    // insert so this replica's next check counts it.
    let (estimate, admitted) = if jobs.limits.retention.checks_submissions() {
        let estimate = estimate_output(&jobs, &st.models, &model, &params, &id, &name)
            .await
            .unwrap_or_else(|why| {
                tracing::info!(job = %id, %why, "no output estimate; checked as 0 bytes");
                0
            });
        match jobs.admit(estimate).await {
            Ok(a) => (estimate, Some(a)),
            Err(refusal) => {
                let _ = std::fs::remove_file(jobs.upload_path(&id));
                tracing::info!(job = %id, estimate, reason = %refusal, "submission refused");
                return Err(storage_problem(refusal));
            }
        }
    } else {
        (0, None)
    };
    let stored = jobs
        .store
        .insert_estimated(&id, &model, &name, &params_json, len, estimate)
        .await;
    drop(admitted);
    if let Err(e) = stored {
        let _ = std::fs::remove_file(jobs.upload_path(&id));
        return Err(db_error(e));
    }
    jobs.enqueue();
    let url = format!("/v1/jobs/{id}");
    tracing::info!(job = %id, bytes = len, "job queued");
    let mut res = json_response(
        StatusCode::ACCEPTED,
        &Submitted {
            id,
            url: url.clone(),
            state: JobState::Queued,
        },
    );
    if let Ok(v) = HeaderValue::from_str(&url) {
        res.headers_mut().insert(header::LOCATION, v);
    }
    Ok(res)
}

/// Lists jobs, newest first, a page at a time.
#[utoipa::path(get, path = "/v1/jobs", tag = "jobs", security((), ("bearer" = [])),
    params(ListQuery),
    responses(
        (status = 200, description = "A page of jobs", body = JobList),
        responses::MalformedListQuery,
        responses::Unauthorized,
        responses::InvalidPage,
    ))]
pub async fn list(
    State(st): State<AppState>,
    query: Result<ApiQuery<ListQuery>, Problem>,
) -> Result<Response, Problem> {
    let jobs = jobs_of(&st)?.clone();
    let ApiQuery(q) = query?;
    let page = q.page.unwrap_or(1);
    let per_page = q.per_page.unwrap_or(20);
    if page == 0 {
        return Err(Problem::invalid("page starts at 1"));
    }
    if page > i64::MAX as u64 {
        return Err(Problem::invalid(format!(
            "page = {page} is beyond the largest page, {}",
            i64::MAX
        )));
    }
    if !(1..=100).contains(&per_page) {
        return Err(Problem::invalid(format!(
            "per_page = {per_page} is not in 1..=100"
        )));
    }
    // A page past every job is empty; the offset must not wrap (SQLite takes an i64).
    let offset = (page - 1).saturating_mul(per_page).min(i64::MAX as u64);
    let (rows, total) = jobs.store.list(offset, per_page).await.map_err(db_error)?;
    let list = JobList {
        jobs: rows.into_iter().map(|r| status_of(&jobs, r)).collect(),
        page,
        per_page,
        total,
    };
    Ok(json_response(StatusCode::OK, &list))
}

/// One job's state, progress, timings, error and artifacts.
#[utoipa::path(get, path = "/v1/jobs/{id}", tag = "jobs", security((), ("bearer" = [])),
    params(("id" = String, Path, description = "Job id")),
    responses(
        (status = 200, description = "The job", body = JobStatus),
        responses::Unauthorized,
        responses::UnknownJob,
    ))]
pub async fn status(
    State(st): State<AppState>,
    id: Result<JobId, Problem>,
) -> Result<Response, Problem> {
    let jobs = jobs_of(&st)?.clone();
    let JobId(id) = id?;
    let rec = record(&jobs, &id).await?;
    Ok(json_response(StatusCode::OK, &status_of(&jobs, rec)))
}

/// Downloads one artifact of a finished job (names from the job's artifact list only).
#[utoipa::path(get, path = "/v1/jobs/{id}/artifacts/{name}", tag = "jobs", security((), ("bearer" = [])),
    params(("id" = String, Path, description = "Job id"), ("name" = String, Path, description = "Artifact name from the job's list")),
    responses(
        (status = 200, description = "The file", content(
            (Vec<u8> = "image/x-exr"), (Vec<u8> = "image/png"))),
        responses::Unauthorized,
        responses::UnknownArtifact,
        responses::JobNotDone,
    ))]
pub async fn artifact(
    State(st): State<AppState>,
    path: Result<ArtifactPath, Problem>,
) -> Result<Response, Problem> {
    let jobs = jobs_of(&st)?.clone();
    let ArtifactPath(id, name) = path?;
    let rec = record(&jobs, &id).await?;
    if rec.state != JobState::Done {
        return Err(Problem::new(
            Kind::JobState,
            format!(
                "job {id} is {}; artifacts exist once it is done",
                rec.state.as_str()
            ),
        ));
    }
    let Some(a) = rec.artifacts.iter().find(|a| a.name == name) else {
        let known: Vec<&str> = rec.artifacts.iter().map(|a| a.name.as_str()).collect();
        let shown: String = name.chars().take(80).collect();
        return Err(Problem::new(
            Kind::UnknownArtifact,
            format!(
                "job {id} has no artifact {shown:?}; it has: {}",
                known.join(", ")
            ),
        ));
    };
    let path = jobs.artifact_dir(&rec).join(&a.name);
    let file = tokio::fs::File::open(&path).await.map_err(|e| {
        Problem::new(
            Kind::Internal,
            format!(
                "artifact {} is missing from the data directory: {e}",
                a.name
            ),
        )
    })?;
    let len = file.metadata().await.map(|m| m.len()).unwrap_or(a.bytes);
    let mut res = Response::new(Body::new(FileBody::new(file.into_std().await, len)));
    let h = res.headers_mut();
    h.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static(content_type(&a.name)),
    );
    h.insert(header::CONTENT_LENGTH, HeaderValue::from(len));
    if let Ok(v) = HeaderValue::from_str(&format!("attachment; filename=\"{}\"", a.name)) {
        h.insert(header::CONTENT_DISPOSITION, v);
    }
    Ok(res)
}

/// Cancels a queued or running job; removes a finished one (done, failed or cancelled) with
/// its artifacts.
#[utoipa::path(delete, path = "/v1/jobs/{id}", tag = "jobs", security((), ("bearer" = [])),
    params(("id" = String, Path, description = "Job id")),
    responses(
        (status = 200, description = "Cancelled: the job was queued or running, and is now \
            `cancelled` (a running one stops at its next check); its state. A second `DELETE` \
            removes it", body = JobStatus),
        (status = 204, description = "Removed: the job had finished (done, failed or cancelled); \
            its record and artifacts are gone and its id is unknown from now on"),
        responses::Unauthorized,
        responses::UnknownJob,
    ))]
pub async fn cancel(
    State(st): State<AppState>,
    id: Result<JobId, Problem>,
) -> Result<Response, Problem> {
    let jobs = jobs_of(&st)?.clone();
    let JobId(id) = id?;
    let was = jobs
        .store
        .cancel(&id)
        .await
        .map_err(db_error)?
        .ok_or_else(|| unknown_job(&id))?;
    if was.is_finished() {
        return match jobs.delete_finished(&id).await.map_err(db_error)? {
            Removal::Removed(rec) => {
                tracing::info!(job = %id, was = rec.state.as_str(), "job removed");
                Ok(StatusCode::NO_CONTENT.into_response())
            }
            // Removed at once by another request or a retention sweep.
            Removal::Unknown => Err(unknown_job(&id)),
            // Finished jobs stay finished; this is never met.
            Removal::Unfinished(state) => Err(Problem::new(
                Kind::JobState,
                format!("job {id} is {} again; retry", state.as_str()),
            )),
        };
    }
    jobs.cancel(&id, was);
    tracing::info!(job = %id, was = was.as_str(), "job cancelled");
    let rec = record(&jobs, &id).await?;
    Ok(json_response(StatusCode::OK, &status_of(&jobs, rec)))
}

//! A submission's output estimate, for the storage check: the CLI's `--dry-run` estimate
//! ([`uplift_texture::estimate`], the pipeline run on sampled strips and scaled), on the
//! received upload, with the job's own options.

use super::params::JobParams;
use super::texture_jobs::TextureJobs;
use crate::domain::models::ModelSource;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Estimated bytes of the artifacts job `id` (upload received, named `name`) will write with
/// `params` and model `model`; `Err` says why there is no estimate (an upload the pipeline
/// cannot read, which the job itself then fails on as before).
pub(crate) async fn estimate_output(
    jobs: &TextureJobs,
    models: &ModelSource,
    model: &str,
    params: &JobParams,
    id: &str,
    name: &str,
) -> Result<u64, String> {
    let served = models.get(model).map_err(|e| e.to_string())?;
    let opts = params.options(jobs.limits.max_job_pixels)?;
    let upload = jobs.upload_path(id);
    let name = name.to_string();
    let served = Arc::clone(&served);
    tokio::task::spawn_blocking(move || {
        let bytes = std::fs::read(&upload).map_err(|e| format!("cannot read the upload: {e}"))?;
        let never = AtomicBool::new(false);
        uplift_texture::estimate(&served.model, &bytes, &name, &opts, &never)
            .map(|e| e.total_bytes())
            .map_err(|e| e.to_string())
    })
    .await
    .map_err(|e| format!("the estimate crashed (a bug): {e}"))?
}

//! Batch texture jobs (`/v1/jobs`): submission parameters, states, status documents, pages.

use serde::{Deserialize, Serialize};
use uplift_spectral::colour::Encoding;
use utoipa::{IntoParams, ToSchema};

/// Where a job stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum JobState {
    /// Waiting for a worker.
    Queued,
    /// Being processed.
    Running,
    /// Finished; the artifacts are ready.
    Done,
    /// Stopped with an error (see `error`).
    Failed,
    /// Cancelled by `DELETE`.
    Cancelled,
}

impl JobState {
    /// The stored (and serialised) name.
    pub fn as_str(self) -> &'static str {
        match self {
            JobState::Queued => "queued",
            JobState::Running => "running",
            JobState::Done => "done",
            JobState::Failed => "failed",
            JobState::Cancelled => "cancelled",
        }
    }

    /// The state named `s` (as [`JobState::as_str`] writes it); unknown names read as failed.
    pub fn from_name(s: &str) -> JobState {
        match s {
            "queued" => JobState::Queued,
            "running" => JobState::Running,
            "done" => JobState::Done,
            "cancelled" => JobState::Cancelled,
            _ => JobState::Failed,
        }
    }

    /// True once the job will not change any more.
    pub fn is_finished(self) -> bool {
        matches!(
            self,
            JobState::Done | JobState::Failed | JobState::Cancelled
        )
    }
}

/// Compression of a job's spectral EXR (README: size against time for each).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum ExrCompressionName {
    /// PIZ (wavelet + Huffman).
    Piz,
    /// ZIP over blocks of 16 scan lines (the default).
    Zip,
    /// ZIP per scan line.
    Zips,
    /// Run-length.
    Rle,
    /// Uncompressed.
    None,
}

impl ExrCompressionName {
    /// Name as written in requests.
    pub fn name(self) -> &'static str {
        match self {
            ExrCompressionName::Piz => "piz",
            ExrCompressionName::Zip => "zip",
            ExrCompressionName::Zips => "zips",
            ExrCompressionName::Rle => "rle",
            ExrCompressionName::None => "none",
        }
    }
}

/// Query parameters of `POST /v1/jobs`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct SubmitQuery {
    /// Model id (default `default`).
    pub model: Option<String>,
    /// Input encoding, `srgb` or `linear` (default: PNG, TIFF, JPEG sRGB; OpenEXR linear).
    #[param(inline)]
    pub encoding: Option<Encoding>,
    /// Outputs wanted, comma-separated from `exr`, `previews`, `heatmap` (default `exr,previews`).
    #[param(example = "exr,previews,heatmap")]
    pub outputs: Option<String>,
    /// Bands of the spectral EXR as `start:end:step` nm (default `380:780:5`).
    #[param(example = "380:780:5")]
    pub wavelengths: Option<String>,
    /// f16 channels (default true) or f32 (false).
    pub half: Option<bool>,
    /// Preview illuminants, comma-separated (default `D65,FL11,A`).
    #[param(example = "D65,FL11,A")]
    pub previews: Option<String>,
    /// Heat-map illuminant (default `FL11` when `outputs` has `heatmap`).
    #[param(min_length = 1, example = "FL11")]
    pub heatmap: Option<String>,
    /// Compression of the spectral EXR (default `zip`, as `uplift texture`).
    #[param(inline)]
    pub compression: Option<ExrCompressionName>,
    /// A tiled spectral EXR (64² tiles) with mip levels, instead of scan lines (default false).
    pub tiled: Option<bool>,
    /// Original file name (format hint and output names), e.g. `wood.png`.
    pub name: Option<String>,
}

crate::patterns::documented!(
    /// [`SubmitQuery`] as documented: `outputs`, `wavelengths`, `previews` and `heatmap` with
    /// their patterns.
    SubmitQueryParams for SubmitQuery {
        "outputs" => crate::patterns::outputs,
        "wavelengths" => crate::patterns::grid,
        "previews" => crate::patterns::illuminant_list,
        "heatmap" => crate::patterns::illuminant,
    }
);

/// Query parameters of `GET /v1/jobs`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct ListQuery {
    /// Page, from 1 (default 1), at most 2⁶³ − 1 (an `int64`).
    #[param(minimum = 1, maximum = 9_223_372_036_854_775_807_i64)]
    pub page: Option<u64>,
    /// Jobs per page, 1..=100 (default 20).
    #[param(minimum = 1, maximum = 100)]
    pub per_page: Option<u64>,
}

/// `202` answer of `POST /v1/jobs`.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct Submitted {
    /// Job id.
    pub id: String,
    /// Its status URL (also in `Location`).
    pub url: String,
    /// `queued`.
    pub state: JobState,
}

/// An artifact with its download URL.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct ArtifactLink {
    /// File name.
    pub name: String,
    /// Size in bytes.
    pub bytes: u64,
    /// Media type.
    pub content_type: String,
    /// Download URL.
    pub url: String,
}

/// Times of a job, Unix milliseconds, and the pipeline's stage times.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct JobTimings {
    /// Submission.
    pub created_ms: i64,
    /// Start of the last attempt.
    pub started_ms: Option<i64>,
    /// End.
    pub finished_ms: Option<i64>,
    /// Seconds per stage (`decode_s`, `distinct_s`, `uplift_s`, `encode_s`), once done.
    #[schema(value_type = Option<Object>)]
    pub stages: Option<serde_json::Value>,
}

/// `GET /v1/jobs/{id}`: a job's state.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct JobStatus {
    /// Job id.
    pub id: String,
    /// This URL.
    pub url: String,
    /// `queued`, `running`, `done`, `failed` or `cancelled`.
    pub state: JobState,
    /// Fraction of the whole job done, 0..1 (1 once done).
    pub progress: f64,
    /// Pipeline stage while running (`decode`, `distinct`, `uplift`, `encode`), when the
    /// replica answering runs the job.
    pub stage: Option<String>,
    /// Fraction of `stage` done, 0..1, with `stage`.
    #[serde(default)]
    pub stage_fraction: Option<f64>,
    /// Estimated seconds left, extrapolated from the time taken so far, with `stage` (absent
    /// until 1% is done).
    #[serde(default)]
    pub eta_s: Option<f64>,
    /// Model id.
    pub model: String,
    /// File name of the upload.
    pub name: String,
    /// Upload size in bytes.
    pub input_bytes: u64,
    /// Times the job was started (more than 1 after a restart).
    pub attempts: i64,
    /// Timings.
    pub timings: JobTimings,
    /// Why it failed.
    pub error: Option<String>,
    /// Artifacts, once done.
    pub artifacts: Vec<ArtifactLink>,
    /// Texture figures once done: width, height, distinct colours, constrained texels…
    #[schema(value_type = Option<Object>)]
    pub report: Option<serde_json::Value>,
}

/// `GET /v1/jobs`: a page of jobs, newest first.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct JobList {
    /// The jobs on this page.
    pub jobs: Vec<JobStatus>,
    /// Page number, from 1.
    pub page: u64,
    /// Jobs per page.
    pub per_page: u64,
    /// Jobs in all.
    pub total: u64,
}

//! The problem responses of the OpenAPI document, stated once: each is a type the handlers'
//! `#[utoipa::path(responses(...))]` name (`responses::Unauthorized`), answering with an RFC 9457
//! `application/problem+json` body of schema `ProblemBody`.

use std::collections::BTreeMap;
use utoipa::openapi::{ContentBuilder, Ref, RefOr, Response, ResponseBuilder};

/// One status answered with a problem document described by `description`.
fn problem(status: u16, description: &str) -> BTreeMap<String, RefOr<Response>> {
    let content = ContentBuilder::new()
        .schema(Some(Ref::from_schema_name("ProblemBody")))
        .build();
    let response = ResponseBuilder::new()
        .description(description)
        .content("application/problem+json", content)
        .build();
    BTreeMap::from([(status.to_string(), RefOr::T(response))])
}

/// Declares each problem response: a unit type whose `IntoResponses` is [`problem`].
macro_rules! problems {
    ($($(#[$doc:meta])* $name:ident = $status:literal, $description:expr;)*) => {$(
        $(#[$doc])*
        pub struct $name;

        impl utoipa::IntoResponses for $name {
            fn responses() -> BTreeMap<String, RefOr<Response>> {
                problem($status, $description)
            }
        }
    )*};
}

problems! {
    /// 401 on every route that needs the token.
    Unauthorized = 401, "Token required (`unauthorized`)";
    /// 404 on the routes naming a model.
    UnknownModel = 404, "No such model (`unknown-model`)";
    /// 404 on the routes naming an emission model.
    UnknownLight = 404, "No such emission model (`unknown-model`)";
    /// 422 of the light spectrum GET.
    InvalidRadiance = 422, "A value is wrong (`invalid-value`): rgb not 3 numbers, a radiance that is zero, negative, NaN \
        or infinite, or a bad wavelength grid";
    /// 422 of the light spectrum POST.
    InvalidRadiances = 422, "A value is wrong (`invalid-value`): a radiance that is zero or negative (`detail` names it, \
        e.g. `rgb[2]: radiance RGB (0, 0, 0) is zero`), an unknown field, or a bad wavelength grid";
    /// 503 on the light routes (they need no model loaded).
    BusyLights = 503, "Too many requests in flight (`overloaded`) or timed out (`timeout`)";
    /// 404 on the routes naming a job.
    UnknownJob = 404, "No such job (`unknown-job`)";
    /// 404 on an artifact's route.
    UnknownArtifact = 404, "No such job (`unknown-job`) or artifact (`unknown-artifact`)";
    /// 406 on the uplift routes.
    NotAcceptable = 406, "Accept allows neither JSON nor binary (`not-acceptable`)";
    /// 503 on the /v1 routes other than the uplift POST.
    Busy = 503, "Models still loading (`not-ready`), too many requests in flight (`overloaded`) or timed out (`timeout`)";
    /// 503 of `/readyz`.
    NotReady = 503, "Models still loading (`not-ready`) or shutting down (`shutting-down`)";
    /// 400 of the uplift POST.
    MalformedJson = 400, "The body is not JSON (`malformed-json`)";
    /// 413 of the uplift POST.
    BodyTooLarge = 413, "Body over --max-body-bytes (`body-too-large`) or more colours than --max-colours (`too-many-colours`)";
    /// 415 of the uplift POST.
    UnsupportedMediaType = 415, "Content-Type is not JSON (`unsupported-media-type`)";
    /// 422 of the uplift POST.
    InvalidColours = 422, "A value is wrong (`invalid-value`): a colour without 3 numbers, a non-number, a value outside \
        [0, 1] (or 0..=255 for srgb8), an unknown field or encoding, a bad wavelength grid. `detail` names the element, \
        e.g. `rgb[3][1] = 1.2 lies outside [0, 1]`";
    /// 503 of the uplift POST.
    BusyUplift = 503, "Models still loading (`not-ready`), too many requests in flight (`overloaded`, with Retry-After) \
        or slower than --timeout-ms (`timeout`)";
    /// 400 of the uplift GET.
    MalformedUpliftQuery = 400, "Unknown, repeated or missing query parameter (`malformed-query`)";
    /// 413 of the uplift GET.
    TooManySamples = 413, "The grid asks for more samples than --max-colours × 81 (`too-many-colours`)";
    /// 422 of the uplift GET.
    InvalidColour = 422, "A value is wrong (`invalid-value`), e.g. `rgb[1] = 1.2 lies outside [0, 1]`";
    /// 422 of the mismatch query.
    InvalidMismatch = 422, "A value is wrong (`invalid-value`): the colour (e.g. `rgb[1] = 1.2 lies outside [0, 1]`), an \
        unknown illuminant, directions outside 4..=2000, or a colour no reflectance in [0, 1] has";
    /// 422 of the compare query.
    InvalidComparison = 422, "A value is wrong (`invalid-value`): the colour (e.g. `rgb[1] = 1.2 lies outside [0, 1]`), an \
        unknown or empty illuminant name, more than 8 lights, or a colour outside a scene model's region";
    /// 400 of a job submission.
    MalformedSubmitQuery = 400, "Unknown or malformed query parameter (`malformed-query`)";
    /// 413 of a job submission.
    UploadTooLarge = 413, "Upload larger than --max-upload-bytes (`body-too-large`)";
    /// 422 of a job submission.
    InvalidSubmission = 422, "A parameter value is wrong (`invalid-value`), or the body is empty";
    /// 503 of a job submission.
    BusyUploads = 503, "Too many uploads at once, or from this client (`overloaded`, --max-concurrent-uploads, --max-uploads-per-client)";
    /// 415 of a job submission.
    EncodedUpload = 415, "The upload came with a Content-Encoding other than identity (`unsupported-media-type`): \
        send the file as it is";
    /// 408 of a job submission.
    SlowUpload = 408, "The upload came slower than --min-upload-rate or took longer than --upload-timeout-ms (`upload-too-slow`)";
    /// 400 of the job list.
    MalformedListQuery = 400, "Malformed query (`malformed-query`)";
    /// 422 of the job list.
    InvalidPage = 422, "page or per_page out of range (`invalid-value`)";
    /// 409 of an artifact's download.
    JobNotDone = 409, "The job has not finished successfully (`job-state`)";
    /// 507 of a job submission.
    InsufficientStorage = 507, "The job's estimated output (the dry run's estimate) does not fit: larger than \
        --max-artifact-bytes, more than the quota queued and running jobs leave (with Retry-After), or more than the \
        data directory's free space less --min-free-bytes (with Retry-After) (`insufficient-storage`). Checked only \
        when one of those flags is given";
}

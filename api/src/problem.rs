//! Errors on the wire: RFC 9457 problem documents.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Media type of problem documents.
pub const PROBLEM_JSON: &str = "application/problem+json";

/// Prefix of every problem `type`: `urn:uplift:problem:<slug>`.
pub const PROBLEM_TYPE_PREFIX: &str = "urn:uplift:problem:";

/// An RFC 9457 problem document, as returned with `Content-Type: application/problem+json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[schema(example = json!({
    "type": "urn:uplift:problem:invalid-value",
    "title": "Invalid value in the request",
    "status": 422,
    "detail": "rgb[3][1] = 1.2 lies outside [0, 1]",
    "instance": "/v1/models/default/uplift",
    "request_id": "5f0c3a1e-000001"
}))]
pub struct ProblemBody {
    /// URI naming the kind of problem: `urn:uplift:problem:<slug>`.
    pub r#type: String,
    /// Summary of the kind of problem.
    pub title: String,
    /// HTTP status code.
    pub status: u16,
    /// What exactly was wrong (which element, which value, which limit).
    pub detail: String,
    /// The request path.
    pub instance: String,
    /// The request id (as echoed in `X-Request-Id`).
    pub request_id: String,
}

impl ProblemBody {
    /// The slug of `type` (`unknown-job`, `invalid-value`, …).
    pub fn slug(&self) -> &str {
        self.r#type.rsplit(':').next().unwrap_or(&self.r#type)
    }
}

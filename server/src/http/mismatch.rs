//! The mismatch route: how far a colour can move under a second light.

use crate::domain::mismatch::mismatch;
use crate::http::extract::{ApiQuery, ModelId};
use crate::http::problem::Problem;
use crate::http::responses;
use crate::http::state::AppState;
use axum::extract::State;
use axum::Json;
use uplift_api::mismatch::{MismatchQuery, MismatchQueryParams, MismatchResponse};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

/// `/v1/models/{id}/mismatch`.
pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new().routes(routes!(mismatch_get))
}

/// The metamer mismatch region of one colour under a second light: its boundary (each point with
/// the reflectance reaching it), its extent in CIELAB, and where this model's and the sigmoid
/// baseline's answers lie in it.
#[utoipa::path(get, path = "/v1/models/{id}/mismatch", tag = "uplift", security((), ("bearer" = [])),
    params(("id" = String, Path, description = "Model id (file stem; `default` names the default model)"), MismatchQueryParams),
    responses(
        (status = 200, description = "The region and the two answers", body = MismatchResponse),
        responses::MalformedUpliftQuery,
        responses::Unauthorized,
        responses::UnknownModel,
        responses::InvalidMismatch,
        responses::Busy,
    ))]
pub async fn mismatch_get(
    State(st): State<AppState>,
    ModelId(id): ModelId,
    query: Result<ApiQuery<MismatchQuery>, Problem>,
) -> Result<Json<MismatchResponse>, Problem> {
    let served = st.models.get(&id)?;
    let ApiQuery(q) = query?;
    Ok(Json(
        mismatch(&st.compute, served, q, &st.limits.uplift).await?,
    ))
}

//! The compare route: one colour by the model, the sigmoid baseline and a nearby constraint,
//! under several lights (what the page's explorer plots).

use crate::domain::compare::compare;
use crate::http::extract::{ApiQuery, ModelId};
use crate::http::problem::Problem;
use crate::http::responses;
use crate::http::state::AppState;
use axum::extract::State;
use axum::Json;
use uplift_api::compare::{CompareQuery, CompareQueryParams, CompareResponse};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

/// `/v1/models/{id}/compare`.
pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new().routes(routes!(compare_get))
}

/// One colour's spectrum from this model, from the sigmoid baseline and, when the colour lies in
/// a constraint's neighbourhood (its leaf, or within its support radius), the constraint's stored
/// spectrum; under each light asked for, every method's CIELAB and display sRGB, and the
/// CIEDE2000 difference of each pair.
#[utoipa::path(get, path = "/v1/models/{id}/compare", tag = "uplift", security((), ("bearer" = [])),
    params(("id" = String, Path, description = "Model id (file stem; `default` names the default model)"), CompareQueryParams),
    responses(
        (status = 200, description = "The spectra, and the colours under each light", body = CompareResponse),
        responses::MalformedUpliftQuery,
        responses::Unauthorized,
        responses::UnknownModel,
        responses::InvalidComparison,
        responses::Busy,
    ))]
pub async fn compare_get(
    State(st): State<AppState>,
    ModelId(id): ModelId,
    query: Result<ApiQuery<CompareQuery>, Problem>,
) -> Result<Json<CompareResponse>, Problem> {
    let served = st.models.get(&id)?;
    let ApiQuery(q) = query?;
    Ok(Json(
        compare(&st.compute, served, q, &st.limits.uplift).await?,
    ))
}

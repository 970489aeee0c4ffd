//! The model routes: the listing and one model's detail (both precomputed at load).

use crate::http::extract::ModelId;
use crate::http::json_bytes;
use crate::http::problem::Problem;
use crate::http::responses;
use crate::http::state::AppState;
use axum::extract::State;
use axum::response::Response;
use uplift_api::{ModelDetail, ModelList};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

/// `/v1/models` and `/v1/models/{id}`.
pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(list_models))
        .routes(routes!(get_model))
}

/// Every model served.
#[utoipa::path(get, path = "/v1/models", tag = "models", security((), ("bearer" = [])),
    responses(
        (status = 200, description = "The models, default first", body = ModelList),
        responses::Unauthorized,
        responses::Busy,
    ))]
pub async fn list_models(State(st): State<AppState>) -> Result<Response, Problem> {
    Ok(json_bytes(st.models.registry()?.list_json.clone()))
}

/// One model: parameters, sizes, fit report, constraint names.
#[utoipa::path(get, path = "/v1/models/{id}", tag = "models", security((), ("bearer" = [])),
    params(("id" = String, Path, description = "Model id (file stem; `default` names the default model)")),
    responses(
        (status = 200, description = "The model", body = ModelDetail),
        responses::Unauthorized,
        responses::UnknownModel,
        responses::Busy,
    ))]
pub async fn get_model(
    State(st): State<AppState>,
    ModelId(id): ModelId,
) -> Result<Response, Problem> {
    let m = st.models.get(&id)?;
    Ok(json_bytes(m.detail_json.clone()))
}

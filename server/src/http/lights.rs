//! The light routes: emission models listed and described, and their spectrum queries (one
//! radiance in the query string, or a batch in a JSON body, computed on the pool).

use crate::domain::lights::{parse_body, parse_query, spectra};
use crate::domain::uplift::UpliftError;
use crate::http::extract::{require_json, ApiQuery, ModelId, QueryBody};
use crate::http::json_bytes;
use crate::http::problem::Problem;
use crate::http::responses;
use crate::http::state::AppState;
use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::Response;
use axum::Json;
use uplift_api::lights::LightQueryParams;
use uplift_api::{LightInfo, LightList, LightQuery, LightRequest, LightResponse};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

/// `/v1/lights`, `/v1/lights/{id}` and `/v1/lights/{id}/spectrum` (`GET`, `POST`).
pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(list_lights))
        .routes(routes!(get_light))
        .routes(routes!(spectrum_get, spectrum_post))
}

/// Every emission model served (`--emission-model`; empty when none is).
#[utoipa::path(get, path = "/v1/lights", tag = "lights", security((), ("bearer" = [])),
    responses(
        (status = 200, description = "The emission models, in the order given", body = LightList),
        responses::Unauthorized,
        responses::BusyLights,
    ))]
pub async fn list_lights(State(st): State<AppState>) -> Response {
    json_bytes(st.lights.list_json.clone())
}

/// One emission model: its primaries, lamps and size.
#[utoipa::path(get, path = "/v1/lights/{id}", tag = "lights", security((), ("bearer" = [])),
    params(("id" = String, Path, description = "Emission model id (file stem)")),
    responses(
        (status = 200, description = "The emission model", body = LightInfo),
        responses::Unauthorized,
        responses::UnknownLight,
        responses::BusyLights,
    ))]
pub async fn get_light(
    State(st): State<AppState>,
    ModelId(id): ModelId,
) -> Result<Response, Problem> {
    Ok(json_bytes(st.lights.get(&id)?.info_json.clone()))
}

/// The emission spectrum of one linear RGB radiance given in the query string.
#[utoipa::path(get, path = "/v1/lights/{id}/spectrum", tag = "lights", security((), ("bearer" = [])),
    params(("id" = String, Path, description = "Emission model id (file stem)"), LightQueryParams),
    responses(
        (status = 200, description = "The spectrum (one row)", body = LightResponse),
        responses::MalformedUpliftQuery,
        responses::Unauthorized,
        responses::UnknownLight,
        responses::TooManySamples,
        responses::InvalidRadiance,
        responses::BusyLights,
    ))]
pub async fn spectrum_get(
    State(st): State<AppState>,
    ModelId(id): ModelId,
    query: Result<ApiQuery<LightQuery>, Problem>,
) -> Result<Json<LightResponse>, Problem> {
    let light = st.lights.get(&id)?;
    let ApiQuery(q) = query?;
    let batch = parse_query(&q, &st.limits.uplift)?;
    Ok(Json(spectra(&light, &batch, false)?))
}

/// The emission spectra of a batch of linear RGB radiances.
#[utoipa::path(post, path = "/v1/lights/{id}/spectrum", tag = "lights", security((), ("bearer" = [])),
    params(("id" = String, Path, description = "Emission model id (file stem)")),
    request_body(content = LightRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "One spectrum per radiance", body = LightResponse),
        responses::MalformedJson,
        responses::Unauthorized,
        responses::UnknownLight,
        responses::BodyTooLarge,
        responses::UnsupportedMediaType,
        responses::InvalidRadiances,
        responses::BusyLights,
    ))]
pub async fn spectrum_post(
    State(st): State<AppState>,
    ModelId(id): ModelId,
    headers: HeaderMap,
    body: Result<QueryBody, Problem>,
) -> Result<Json<LightResponse>, Problem> {
    let light = st.lights.get(&id)?;
    require_json(&headers)?;
    let QueryBody(body) = body?;
    let batch = parse_body(&body, &st.limits.uplift)?;
    let answer = st
        .compute
        .run(move |_| -> Result<LightResponse, UpliftError> { spectra(&light, &batch, true) })
        .await?;
    Ok(Json(answer))
}

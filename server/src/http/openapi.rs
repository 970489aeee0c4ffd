//! The OpenAPI 3.1 document's frame; utoipa fills in the paths and schemas from the handlers'
//! annotations and the `api` types as the routers are merged, so it follows the code.

use crate::http::problem::Kind;
use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::{Modify, OpenApi};

/// The document's description: what the service does, its conventions, the problem kinds.
fn description() -> String {
    format!(
        "RGB → reflectance spectrum uplifting with constrained adaptive-octree models.\n\n\
         Spectra are reflectances sampled on 380–780 nm at 5 nm (81 values) unless `wavelengths` asks \
         for another grid inside that range (linear interpolation). The `/v1/lights` routes answer emission \
         spectra instead (unbounded, from linear RGB radiance; servers started with `--emission-model`).\n\n\
         Limits (configurable): body size (`--max-body-bytes`, 413), colours per request (`--max-colours`, 413), \
         requests in flight on /v1 (`--max-concurrent`, 503 `overloaded` with `Retry-After`), time per /v1 \
         request (`--timeout-ms`, 503 `timeout`).\n\n\
         When the server is started with `UPLIFT_TOKEN` set, every route except /healthz and /readyz needs \
         `Authorization: Bearer <token>` (else 401). Every response carries `X-Request-Id` (the caller's, or a \
         generated one).\n\n\
         Query-string patterns describe plain decimals (`0.25`, `380`); the server also reads \
         exponent forms (`2.5e-1`). Illuminant names match without regard to case or separators \
         (`fl-11` is `F11`).\n\n\
         Errors are RFC 9457 `application/problem+json` documents (schema `ProblemBody`) whose `detail` names the \
         element at fault. Their `type`s:\n\n{}",
        problem_kinds_markdown()
    )
}

struct Extras;

impl Modify for Extras {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(
                HttpBuilder::new()
                    .scheme(HttpAuthScheme::Bearer)
                    .description(Some("Required when the server runs with UPLIFT_TOKEN set"))
                    .build(),
            ),
        );
        openapi.info.description = Some(description());
    }
}

/// The document's frame: title, description, tags, the bearer scheme. The paths and schemas
/// come from the routers as the app merges them, so no list of handlers is kept here.
#[derive(OpenApi)]
#[openapi(
    info(title = "uplift-server", description = "Spectral uplifting service"),
    modifiers(&Extras),
    // The schema of every problem response (`crate::http::responses`).
    components(schemas(uplift_api::ProblemBody)),
    tags(
        (name = "health", description = "Liveness and readiness (never need a token)"),
        (name = "operations", description = "Metrics and this document"),
        (name = "models", description = "The models served"),
        (name = "uplift", description = "RGB → spectrum queries"),
        (name = "lights", description = "Emission models: linear RGB radiance → emission spectra"),
        (name = "jobs", description = "Batch texture jobs: spectral EXR, re-lit previews, ΔE2000 heat maps"),
    )
)]
pub struct ApiDoc;

/// Kinds of problem, as listed in the OpenAPI description.
pub fn problem_kinds_markdown() -> String {
    Kind::ALL
        .iter()
        .map(|k| {
            format!(
                "- `{}` ({}): {}",
                k.type_uri(),
                k.status().as_u16(),
                k.title()
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

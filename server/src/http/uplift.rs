//! The uplift routes: pick the model, negotiate the format, hand the query to
//! [`crate::domain::uplift::answer`], and write the answer with its headers.

use crate::domain::models::ServedModel;
use crate::domain::uplift::{answer, grid_header, parse_query, Format, Input, Output, UpliftBatch};
use crate::http::extract::{require_json, ApiQuery, ModelId, QueryBody};
use crate::http::problem::{Kind, Problem};
use crate::http::responses;
use crate::http::state::AppState;
use axum::body::{Body, Bytes};
use axum::extract::State;
use axum::http::{header, HeaderMap, HeaderName, HeaderValue};
use axum::response::Response;
use uplift_api::uplift;
use uplift_api::uplift::UpliftQueryParams;
use uplift_api::{UpliftQuery, UpliftRequest, UpliftResponse};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

/// `/v1/models/{id}/uplift`, `GET` and `POST`.
pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new().routes(routes!(uplift_get, uplift_post))
}

/// An HTTP body of ready chunks with an exact length (so `Content-Length` is set and each chunk
/// is written as is).
pub struct ChunkBody {
    chunks: std::collections::VecDeque<Bytes>,
    remaining: u64,
}

impl ChunkBody {
    /// A body of these chunks.
    pub fn new(chunks: Vec<Bytes>) -> ChunkBody {
        let remaining = chunks.iter().map(|c| c.len() as u64).sum();
        ChunkBody {
            chunks: chunks.into_iter().filter(|c| !c.is_empty()).collect(),
            remaining,
        }
    }
}

impl http_body::Body for ChunkBody {
    type Data = Bytes;
    type Error = std::convert::Infallible;

    fn poll_frame(
        mut self: std::pin::Pin<&mut Self>,
        _cx: &mut std::task::Context<'_>,
    ) -> std::task::Poll<Option<Result<http_body::Frame<Bytes>, Self::Error>>> {
        let next = self.chunks.pop_front();
        if let Some(b) = &next {
            self.remaining -= b.len() as u64;
        }
        std::task::Poll::Ready(next.map(|b| Ok(http_body::Frame::data(b))))
    }

    fn is_end_stream(&self) -> bool {
        self.chunks.is_empty()
    }

    fn size_hint(&self) -> http_body::SizeHint {
        http_body::SizeHint::with_exact(self.remaining)
    }
}

/// Picks JSON or binary output from `Accept` (JSON unless binary is preferred).
pub fn negotiate(headers: &HeaderMap) -> Result<Format, Problem> {
    let mut best: Option<(f32, u8, Format)> = None;
    let mut any = false;
    for v in headers.get_all(header::ACCEPT) {
        let Ok(text) = v.to_str() else { continue };
        for range in text.split(',') {
            let mut parts = range.split(';');
            let media = parts.next().unwrap_or("").trim().to_ascii_lowercase();
            if media.is_empty() {
                continue;
            }
            any = true;
            let q = parts
                .filter_map(|p| {
                    p.trim()
                        .strip_prefix("q=")
                        .and_then(|q| q.trim().parse::<f32>().ok())
                })
                .next()
                .unwrap_or(1.0);
            // (quality, specificity, format): explicit types beat wildcards at equal quality.
            let cand = match media.as_str() {
                "application/json" => (q, 2, Format::Json),
                "application/octet-stream" => (q, 2, Format::Binary),
                "application/*" | "*/*" => (q, 1, Format::Json),
                _ => continue,
            };
            let better = match best {
                None => true,
                Some(b) => (cand.0, cand.1) > (b.0, b.1),
            };
            if cand.0 > 0.0 && better {
                best = Some(cand);
            }
        }
    }
    match best {
        Some((_, _, f)) => Ok(f),
        None if !any => Ok(Format::Json),
        None => Err(Problem::new(
            Kind::NotAcceptable,
            "Accept allows neither application/json nor application/octet-stream, the two forms of an uplift answer",
        )),
    }
}

fn respond(served: &ServedModel, batch: &UpliftBatch, out: Output, format: Format) -> Response {
    served.count(out.rows);
    let mut res = Response::new(Body::new(ChunkBody::new(out.chunks)));
    let h = res.headers_mut();
    let model = HeaderValue::from_str(&served.id).unwrap_or(HeaderValue::from_static("?"));
    match format {
        Format::Json => {
            h.insert(
                header::CONTENT_TYPE,
                HeaderValue::from_static("application/json"),
            );
        }
        Format::Binary => {
            h.insert(
                header::CONTENT_TYPE,
                HeaderValue::from_static("application/octet-stream"),
            );
            h.insert(
                HeaderName::from_static(uplift::X_SPECTRUM_ROWS),
                HeaderValue::from(out.rows),
            );
            h.insert(
                HeaderName::from_static(uplift::X_SPECTRUM_SAMPLES),
                HeaderValue::from(out.samples),
            );
            if let Ok(v) = HeaderValue::from_str(&grid_header(&batch.grid)) {
                h.insert(HeaderName::from_static(uplift::X_WAVELENGTHS), v);
            }
            h.insert(
                HeaderName::from_static(uplift::X_CONSTRAINT_HITS),
                HeaderValue::from(out.hits),
            );
            h.insert(
                HeaderName::from_static(uplift::X_UNMODELLED_ROWS),
                HeaderValue::from(out.unmodelled),
            );
        }
    }
    h.insert(HeaderName::from_static(uplift::X_MODEL), model);
    res
}

/// Uplifts a batch of colours.
#[utoipa::path(post, path = "/v1/models/{id}/uplift", tag = "uplift", security((), ("bearer" = [])),
    params(("id" = String, Path, description = "Model id (file stem; `default` names the default model)")),
    request_body(content = UpliftRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "One spectrum per colour. With `Accept: application/octet-stream` the body is \
            the spectra as little-endian f32, row-major (`X-Spectrum-Rows` rows of `X-Spectrum-Samples` values at \
            `X-Wavelengths`; `X-Constraint-Hits` rows fell in a constraint's voxel).",
            headers(
                ("X-Model" = String, description = "Model id that answered"),
                ("X-Spectrum-Rows" = u64, description = "Binary only: rows (colours)"),
                ("X-Spectrum-Samples" = u64, description = "Binary only: f32 values per row"),
                ("X-Wavelengths" = String, description = "Binary only: grid as start:end:step, nm"),
                ("X-Constraint-Hits" = u64, description = "Binary only: rows that fell in a constraint's voxel"),
                ("X-Request-Id" = String, description = "The request id"),
            ),
            content((UpliftResponse = "application/json"), (Vec<u8> = "application/octet-stream"))),
        responses::MalformedJson,
        responses::Unauthorized,
        responses::UnknownModel,
        responses::NotAcceptable,
        responses::BodyTooLarge,
        responses::UnsupportedMediaType,
        responses::InvalidColours,
        responses::BusyUplift,
    ))]
pub async fn uplift_post(
    State(st): State<AppState>,
    ModelId(id): ModelId,
    headers: HeaderMap,
    body: Result<QueryBody, Problem>,
) -> Result<Response, Problem> {
    let served = st.models.get(&id)?;
    let format = negotiate(&headers)?;
    require_json(&headers)?;
    let QueryBody(body) = body?;
    let input = Input::Body(body, st.limits.uplift);
    let (batch, out) = answer(&st.compute, served.clone(), input, format).await?;
    Ok(respond(&served, &batch, out, format))
}

/// Uplifts one colour given in the query string, for browsers and curl.
#[utoipa::path(get, path = "/v1/models/{id}/uplift", tag = "uplift", security((), ("bearer" = [])),
    params(("id" = String, Path, description = "Model id (file stem; `default` names the default model)"), UpliftQueryParams),
    responses(
        (status = 200, description = "The spectrum (same shapes as the POST form, with one row)",
            content((UpliftResponse = "application/json"), (Vec<u8> = "application/octet-stream"))),
        responses::MalformedUpliftQuery,
        responses::Unauthorized,
        responses::UnknownModel,
        responses::NotAcceptable,
        responses::TooManySamples,
        responses::InvalidColour,
        responses::Busy,
    ))]
pub async fn uplift_get(
    State(st): State<AppState>,
    ModelId(id): ModelId,
    headers: HeaderMap,
    query: Result<ApiQuery<UpliftQuery>, Problem>,
) -> Result<Response, Problem> {
    let served = st.models.get(&id)?;
    let format = negotiate(&headers)?;
    let ApiQuery(q) = query?;
    let batch = parse_query(q, &st.limits.uplift)?;
    let (batch, out) = answer(&st.compute, served.clone(), Input::Checked(batch), format).await?;
    Ok(respond(&served, &batch, out, format))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn accept(v: &str) -> Result<Format, Kind> {
        let mut h = HeaderMap::new();
        h.insert(header::ACCEPT, HeaderValue::from_str(v).expect("header"));
        negotiate(&h).map_err(|p| p.kind)
    }

    #[test]
    fn accept_negotiation() {
        assert_eq!(negotiate(&HeaderMap::new()).ok(), Some(Format::Json));
        assert_eq!(accept("application/octet-stream"), Ok(Format::Binary));
        assert_eq!(accept("application/json"), Ok(Format::Json));
        assert_eq!(accept("*/*"), Ok(Format::Json));
        assert_eq!(
            accept("text/html, application/xhtml+xml, */*;q=0.8"),
            Ok(Format::Json)
        );
        assert_eq!(
            accept("application/octet-stream, */*;q=0.1"),
            Ok(Format::Binary)
        );
        assert_eq!(accept("*/*, application/octet-stream"), Ok(Format::Binary));
        assert_eq!(
            accept("application/json;q=0.4, application/octet-stream;q=0.9"),
            Ok(Format::Binary)
        );
        assert_eq!(
            accept("application/octet-stream;q=0"),
            Err(Kind::NotAcceptable)
        );
        assert_eq!(accept("image/png"), Err(Kind::NotAcceptable));
    }
}

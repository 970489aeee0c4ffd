"""Schemathesis hooks of the contract stage (.ci/run, SCHEMATHESIS_HOOKS): the rules the
service enforces that span fields or depend on a model, which no JSON Schema of the OpenAPI
document can state. Each filter drops the *positive* cases (those generated to be valid) that
break one such rule, so `positive_data_acceptance` checks the rest; negative cases are kept as
generated. Every other rule (ranges, enums, patterns, sizes) is in the document itself.
"""

import schemathesis
from schemathesis import GenerationMode

# Radiances above this are dropped from the light routes' positive cases (see `_radiance_fits`).
RADIANCE_MARGIN = 1e300


def _number(text):
    """A query-string number as the server reads it (Rust's f64 parser after trimming), or None."""
    try:
        return float(text.strip())
    except (AttributeError, ValueError):
        return None


def _numbers(text, sep):
    parts = text.split(sep) if isinstance(text, str) else []
    values = [_number(p) for p in parts]
    return None if None in values else values


def _grid_ordered(grid):
    """Server rule (WavelengthGrid::new): start <= end. Two fields compared; a schema bounds each
    field alone (380-780), not one against the other."""
    if grid is None:
        return True
    if isinstance(grid, str):
        values = _numbers(grid, ":")
        return values is None or len(values) != 3 or values[0] <= values[1]
    if isinstance(grid, dict) and isinstance(grid.get("start"), (int, float)):
        end = grid.get("end")
        return not isinstance(end, (int, float)) or grid["start"] <= end
    return True


def _colour_matches_encoding(query):
    """Server rule (UpliftBatch check, `RgbForm::admits`): with `encoding=srgb8` each channel of
    `rgb` is an integer 0..=255, otherwise a fraction in [0, 1]. The rule ties two query
    parameters together; a parameter's schema (its pattern) can only allow either form."""
    values = _numbers(query.get("rgb"), ",")
    if values is None or len(values) != 3:
        return True
    if query.get("encoding") == "srgb8":
        return all(v == int(v) and 0 <= v <= 255 for v in values)
    return all(0 <= v <= 1 for v in values)


def _radiance_fits(values):
    """Server rule (domain::lights::spectra): a radiance whose emission spectrum or luminance
    overflows f64 is refused. Where that happens depends on the emission model's spectra (about
    1e306 for the stage's lamps model), so no schema bound is exact; positive cases keep to a
    margin below it."""
    return all(not isinstance(v, (int, float)) or abs(v) <= RADIANCE_MARGIN for v in values)


def _job_writes_something(query):
    """Server rules (submit_query::parse_submit, texture plan): `heatmap` may be given only when
    `outputs` includes heatmap; and the outputs asked for must write something (previews alone
    with an empty `previews` list writes nothing). Both tie parameters together."""
    outputs = [o.strip().lower() for o in query.get("outputs", "exr,previews").split(",")]
    if "heatmap" in query and "heatmap" not in outputs:
        return False
    previews = query.get("previews", "D65,FL11,A")
    named = [p for p in previews.split(",") if p.strip()]
    return "exr" in outputs or "heatmap" in outputs or ("previews" in outputs and bool(named))


def _positive(case):
    meta = getattr(case, "meta", None)
    return meta is None or meta.generation.mode == GenerationMode.POSITIVE


@schemathesis.hook
def filter_case(context, case):
    """Drops positive cases that break a rule across fields (each filter names its rule)."""
    if not _positive(case):
        return True
    op = case.operation
    path, method = op.path, op.method.upper()
    query = case.query if isinstance(case.query, dict) else {}
    body = case.body if isinstance(case.body, dict) else {}
    if path in ("/v1/models/{id}/uplift", "/v1/models/{id}/compare", "/v1/models/{id}/mismatch"):
        if method == "GET" and not _colour_matches_encoding(query):
            return False
    if path in ("/v1/models/{id}/uplift", "/v1/lights/{id}/spectrum", "/v1/jobs"):
        # In the query string (GET, and the job submission) or the JSON body (POST).
        if not _grid_ordered(query.get("wavelengths")) or not _grid_ordered(
            body.get("wavelengths")
        ):
            return False
    if path == "/v1/lights/{id}/spectrum":
        if method == "GET":
            values = _numbers(query.get("rgb"), ",") or []
        else:
            rgb = body.get("rgb")
            values = (
                [v for c in rgb for v in c]
                if isinstance(rgb, list) and all(isinstance(c, list) for c in rgb)
                else []
            )
        if not _radiance_fits(values):
            return False
    if path == "/v1/jobs" and method == "POST" and not _job_writes_something(query):
        return False
    return True

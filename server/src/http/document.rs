//! The OpenAPI document as served: utoipa's, finished with what depends on this server's
//! configuration (whether the bearer token is required, `--max-colours`) and the one keyword
//! utoipa's schema types cannot carry (`contains`), so it states what this server enforces.

use serde_json::{json, Value};

/// What the served document depends on.
#[derive(Clone, Copy, Debug)]
pub struct Served {
    /// The server runs with `UPLIFT_TOKEN` set: every route but the health checks needs it.
    pub token: bool,
    /// Most colours (or radiances) per request (`--max-colours`).
    pub max_colours: usize,
}

/// The document `doc` (utoipa's JSON) finished for a server run as `served`.
pub fn finish(mut doc: Value, served: Served) -> Value {
    if served.token {
        require_token(&mut doc);
    }
    let schemas = &mut doc["components"]["schemas"];
    let max = json!(served.max_colours);
    if let Some(shapes) = schemas["UpliftRequest"]["oneOf"].as_array_mut() {
        for shape in shapes {
            set(&mut shape["properties"]["rgb"], "maxItems", max.clone());
        }
    }
    let radiances = &mut schemas["LightRequest"]["properties"]["rgb"];
    set(radiances, "maxItems", max);
    // Each value ≥ 0 (the items' minimum) and not all 0: one value above 0.
    set(
        &mut radiances["items"],
        "contains",
        json!({"type": "number", "exclusiveMinimum": 0}),
    );
    doc
}

/// Sets `key` of `schema` when `schema` is an object (a schema renamed away is left alone; the
/// tests read the keys back).
fn set(schema: &mut Value, key: &str, value: Value) {
    if let Some(o) = schema.as_object_mut() {
        o.insert(key.to_string(), value);
    }
}

/// Every operation whose security offers "no token" (`{}`) as an alternative loses it: with a
/// token set, only the health checks go without (they state no security at all).
fn require_token(doc: &mut Value) {
    let Some(paths) = doc["paths"].as_object_mut() else {
        return;
    };
    for op in paths.values_mut().filter_map(Value::as_object_mut) {
        for op in op.values_mut() {
            if let Some(alternatives) = op.get_mut("security").and_then(Value::as_array_mut) {
                alternatives.retain(|r| r.as_object().is_some_and(|r| !r.is_empty()));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc() -> Value {
        json!({
            "paths": {
                "/healthz": {"get": {}},
                "/v1/models": {"get": {"security": [{}, {"bearer": []}]}}
            },
            "components": {"schemas": {
                "UpliftRequest": {"oneOf": [{"properties": {"rgb": {}}}, {"properties": {"rgb": {}}}]},
                "LightRequest": {"properties": {"rgb": {"items": {"items": {}}}}}
            }}
        })
    }

    #[test]
    fn a_token_makes_the_bearer_scheme_required() {
        let open = finish(
            doc(),
            Served {
                token: false,
                max_colours: 7,
            },
        );
        assert_eq!(
            open["paths"]["/v1/models"]["get"]["security"],
            json!([{}, {"bearer": []}])
        );
        let closed = finish(
            doc(),
            Served {
                token: true,
                max_colours: 7,
            },
        );
        assert_eq!(
            closed["paths"]["/v1/models"]["get"]["security"],
            json!([{"bearer": []}])
        );
        assert!(closed["paths"]["/healthz"]["get"].get("security").is_none());
    }

    #[test]
    fn colour_arrays_carry_the_limit_and_radiances_a_nonzero_value() {
        let d = finish(
            doc(),
            Served {
                token: false,
                max_colours: 7,
            },
        );
        let s = &d["components"]["schemas"];
        for i in 0..2 {
            assert_eq!(
                s["UpliftRequest"]["oneOf"][i]["properties"]["rgb"]["maxItems"],
                7
            );
        }
        let rgb = &s["LightRequest"]["properties"]["rgb"];
        assert_eq!(rgb["maxItems"], 7);
        assert_eq!(rgb["items"]["contains"]["exclusiveMinimum"], 0);
    }
}

//! The requests the service fuzzing sends: query strings, headers, JSON bodies and the tokens
//! spliced into them, job submissions and uploads (proptest strategies, and the encoding they
//! share).

use proptest::prelude::*;
use serde_json::{json, Map, Value};
use uplift_tests::images::{fix_png_crcs, mutate, mutations, samples, Mutation};

/// Percent-encodes everything but the unreserved characters (and, when `loose`, `,` and `:`,
/// which clients leave as they are).
pub(super) fn encode(s: &str, loose: bool) -> String {
    let mut out = String::new();
    for b in s.bytes() {
        if b.is_ascii_alphanumeric()
            || matches!(b, b'-' | b'.' | b'_' | b'~')
            || (loose && matches!(b, b',' | b':'))
        {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

/// Number-like text, as a channel of `rgb=` or anywhere a number is read.
pub(super) fn number_text() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => (0.0f64..=1.0).prop_map(|v| v.to_string()),
        2 => (0u32..=300).prop_map(|v| v.to_string()),
        1 => any::<f64>().prop_map(|v| v.to_string()),
        2 => prop::sample::select(vec![
            "", " ", "0", "1", "-0", "1.0", "1e-3", "1e400", "-1e-400", "NaN", "nan", "inf",
            "-inf", "+0.5", ".5", "5.", "0x10", "0.5 ", "１", "1_0", "255", "256", "254.5",
        ])
        .prop_map(String::from),
        1 => "[0-9.eE+\\- ]{0,12}",
    ]
}

/// `start:end:step` text, mostly close to valid.
fn grid_text() -> impl Strategy<Value = String> {
    prop_oneof![
        2 => Just("380:780:5".to_string()),
        4 => (380u32..=600, 0u32..=180, prop::sample::select(vec![0.5, 1.0, 2.5, 5.0, 10.0, 20.0]))
            .prop_map(|(a, d, c)| format!("{a}:{}:{c}", a + d)),
        2 => (370.0f64..790.0, 370.0f64..790.0, -2.0f64..60.0)
            .prop_map(|(a, b, c)| format!("{a}:{b}:{c}")),
        1 => (380u32..=780, 380u32..=780, prop::sample::select(vec![0.001, 0.01, 0.1, 1.0, 400.0]))
            .prop_map(|(a, b, c)| format!("{a}:{b}:{c}")),
        1 => "[0-9.eE+\\-:]{0,30}",
        1 => any::<String>(),
    ]
}

fn encoding_text() -> impl Strategy<Value = String> {
    prop_oneof![
        6 => prop::sample::select(vec!["srgb", "linear", "srgb8"]).prop_map(String::from),
        1 => prop::sample::select(vec!["SRGB", "", "null", "rgb", "srgb ", "linear\0"])
            .prop_map(String::from),
        1 => "[a-z0-9]{0,8}",
    ]
}

/// `r,g,b` text: fractions, 8-bit integers, or anything number-like.
fn rgb_text() -> impl Strategy<Value = String> {
    prop_oneof![
        6 => (0.0f64..=1.0, 0.0f64..=1.0, 0.0f64..=1.0).prop_map(|(r, g, b)| format!("{r},{g},{b}")),
        2 => any::<[u8; 3]>().prop_map(|[r, g, b]| format!("{r},{g},{b}")),
        2 => prop::collection::vec(number_text(), 0..5).prop_map(|v| v.join(",")),
    ]
}

/// A query string of the uplift `GET`: `rgb` (rarely missing), maybe `encoding` and
/// `wavelengths`, sometimes repeated, unknown or raw parameters, in any order.
pub(super) fn uplift_query() -> impl Strategy<Value = String> {
    let extra = prop_oneof![
        2 => rgb_text().prop_map(|v| ("rgb".to_string(), v)),
        1 => encoding_text().prop_map(|e| ("encoding".to_string(), e)),
        1 => grid_text().prop_map(|g| ("wavelengths".to_string(), g)),
        2 => ("[a-z_]{0,8}", any::<String>()),
    ];
    let raw = prop_oneof![
        Just(String::new()),
        Just("rgb".to_string()),
        Just("=".to_string()),
        "[a-z0-9=&%+,:;.]{0,12}",
    ];
    (
        prop::option::weighted(0.97, rgb_text()),
        prop::option::weighted(0.5, encoding_text()),
        prop::option::weighted(0.4, grid_text()),
        prop::option::weighted(0.1, prop::collection::vec(extra, 1..3)),
        prop::option::weighted(0.05, raw),
        any::<bool>(),
        any::<prop::sample::Index>(),
    )
        .prop_map(|(rgb, enc, grid, extra, raw, loose, rotate)| {
            let mut params: Vec<(String, String)> = vec![];
            params.extend(rgb.map(|v| ("rgb".to_string(), v)));
            params.extend(enc.map(|v| ("encoding".to_string(), v)));
            params.extend(grid.map(|v| ("wavelengths".to_string(), v)));
            params.extend(extra.unwrap_or_default());
            let mut pieces: Vec<String> = params
                .iter()
                .map(|(k, v)| format!("{}={}", encode(k, false), encode(v, loose)))
                .collect();
            if !pieces.is_empty() {
                let n = rotate.index(pieces.len());
                pieces.rotate_left(n);
            }
            pieces.extend(raw);
            pieces.join("&")
        })
}

pub(super) fn model_id() -> impl Strategy<Value = String> {
    prop_oneof![
        16 => Just("tiny".to_string()),
        2 => prop::sample::select(vec!["default", "nope", "tiny%00", "%FF", "ti%6Ey", "TINY", "..", "tiny.uplift"])
            .prop_map(String::from),
        1 => "[a-zA-Z0-9._~-]{0,10}",
    ]
}

pub(super) fn accept() -> impl Strategy<Value = Option<String>> {
    prop::option::weighted(
        0.5,
        prop_oneof![
            12 => prop::sample::select(vec![
                "application/json",
                "application/octet-stream",
                "*/*",
                "application/*",
                "application/json;q=0.2, application/octet-stream",
                "text/html, */*;q=0.1",
            ])
            .prop_map(String::from),
            2 => prop::sample::select(vec![
                "application/json",
                "application/octet-stream",
                "*/*",
                "application/*",
                "application/octet-stream;q=0",
                "image/png",
                "application/json;q=0.2, application/octet-stream",
                "text/html, */*;q=0.1",
                "",
            ])
            .prop_map(String::from),
            1 => "[ -~]{0,24}",
        ],
    )
}

pub(super) fn content_type() -> impl Strategy<Value = Option<String>> {
    prop::option::weighted(
        0.85,
        prop_oneof![
            16 => Just("application/json".to_string()),
            2 => prop::sample::select(vec![
                "application/json; charset=utf-8",
                "APPLICATION/JSON",
                "application/problem+json",
                "application/x+json",
                "text/plain",
                "application/octet-stream",
                "multipart/form-data; boundary=x",
                "",
            ])
            .prop_map(String::from),
            1 => "[ -~]{0,24}",
        ],
    )
}

pub(super) fn headers_of<'a>(
    accept: &'a Option<String>,
    ct: &'a Option<String>,
) -> Vec<(&'a str, &'a str)> {
    let mut h = vec![];
    if let Some(a) = accept {
        h.push(("accept", a.as_str()));
    }
    if let Some(c) = ct {
        h.push(("content-type", c.as_str()));
    }
    h
}

/// A JSON number (or not quite) for a channel.
fn json_channel() -> impl Strategy<Value = Value> {
    prop_oneof![
        10 => (0.0f64..=1.0).prop_map(Value::from),
        4 => (0u64..=300).prop_map(Value::from),
        1 => (-3i64..=3).prop_map(Value::from),
        1 => any::<f64>().prop_filter_map("finite", |v| serde_json::Number::from_f64(v).map(Value::Number)),
        1 => Just(Value::Null),
        1 => "[a-z0-9.]{0,4}".prop_map(Value::from),
        1 => any::<bool>().prop_map(Value::from),
        1 => Just(json!([0.5])),
    ]
}

fn json_colour() -> impl Strategy<Value = Value> {
    prop_oneof![
        12 => (0.0f64..=1.0, 0.0f64..=1.0, 0.0f64..=1.0).prop_map(|(r, g, b)| json!([r, g, b])),
        4 => any::<[u8; 3]>().prop_map(|c| json!(c)),
        4 => prop::collection::vec(json_channel(), 3..=3).prop_map(Value::Array),
        2 => prop::collection::vec(json_channel(), 0..6).prop_map(Value::Array),
        1 => json_channel(),
    ]
}

/// `rgb`: a few colours, sometimes many (past `--max-colours`, or a body past
/// `--max-body-bytes`), sometimes not an array.
fn json_rgb() -> impl Strategy<Value = Value> {
    prop_oneof![
        10 => prop::collection::vec(json_colour(), 0..8).prop_map(Value::Array),
        1 => (json_colour(), 1usize..1200).prop_map(|(c, n)| Value::Array(vec![c; n])),
        1 => prop_oneof![Just(Value::Null), Just(json!({})), Just(json!("0.5,0.5,0.5")), Just(json!(0.5))],
    ]
}

fn json_wavelengths() -> impl Strategy<Value = Value> {
    let n = || {
        prop_oneof![
            4 => (370.0f64..790.0).prop_map(Value::from),
            2 => prop::sample::select(vec![0.001, 0.5, 1.0, 5.0, 10.0, 400.0, 0.0, -5.0]).prop_map(Value::from),
            1 => json_channel(),
        ]
    };
    prop_oneof![
        2 => (n(), n(), n()).prop_map(|(s, e, st)| json!({"start": s, "end": e, "step": st})),
        6 => (380u32..=500, 500u32..=780, prop::sample::select(vec![1.0, 2.5, 5.0, 10.0]))
            .prop_map(|(s, e, st)| json!({"start": s, "end": e, "step": st})),
        1 => Just(json!({"start": 380, "end": 780})),
        1 => Just(json!({"start": 380, "end": 780, "step": 5, "unit": "nm"})),
        1 => Just(Value::Null),
        1 => Just(json!("380:780:5")),
    ]
}

/// A JSON uplift body: `rgb`, maybe `encoding` and `wavelengths`, maybe an unknown field; and
/// the number of colours a valid answer has.
pub(super) fn json_body() -> impl Strategy<Value = (Value, Option<usize>)> {
    let any_encoding = prop_oneof![
        6 => encoding_text().prop_map(Value::from),
        1 => json_channel(),
    ];
    let fraction =
        || (0.0f64..=1.0, 0.0f64..=1.0, 0.0f64..=1.0).prop_map(|(r, g, b)| json!([r, g, b]));
    // Colours and an encoding that agree (mostly), or anything.
    let colours = prop_oneof![
        4 => (
            prop::collection::vec(fraction(), 0..8),
            prop::option::weighted(0.5, prop::sample::select(vec!["srgb", "linear"])),
        )
            .prop_map(|(c, e)| (Value::Array(c), e.map(Value::from))),
        2 => prop::collection::vec(any::<[u8; 3]>().prop_map(|c| json!(c)), 0..8)
            .prop_map(|c| (Value::Array(c), Some(Value::from("srgb8")))),
        3 => (json_rgb(), prop::option::weighted(0.4, any_encoding)),
    ];
    (
        colours,
        prop::option::weighted(0.4, json_wavelengths()),
        prop::option::weighted(0.05, ("[a-z]{1,6}", json_channel())),
    )
        .prop_map(|((rgb, enc), wl, extra)| {
            let rows = rgb.as_array().map(|a| a.len());
            let mut m = Map::new();
            m.insert("rgb".into(), rgb);
            if let Some(e) = enc {
                m.insert("encoding".into(), e);
            }
            if let Some(w) = wl {
                m.insert("wavelengths".into(), w);
            }
            if let Some((k, v)) = extra {
                m.insert(k, v);
            }
            (Value::Object(m), rows)
        })
}

/// JSON tokens spliced into bodies: numbers serde_json refuses or rounds, deep nesting.
pub(super) fn splice_token() -> impl Strategy<Value = Mutation> {
    (
        any::<usize>(),
        prop::sample::select(vec![
            "1e999",
            "-0",
            "NaN",
            "1e-400",
            "00",
            "1.",
            "\"\\ud800\"",
            "[[[[[[[[[[[[",
            "]]",
            "}",
            "{",
            ",",
            "null",
            "\u{feff}",
            "\"rgb\":",
            "123456789012345678901234567890",
        ]),
    )
        .prop_map(|(i, t)| Mutation::Insert(i, t.as_bytes().to_vec()))
}

/// A job submission's query string.
pub(super) fn submit_query() -> impl Strategy<Value = String> {
    let list = |words: Vec<&'static str>| {
        prop::collection::vec(
            prop_oneof![4 => prop::sample::select(words), 1 => Just("x")],
            0..4,
        )
        .prop_map(|v| v.join(","))
    };
    let param = prop_oneof![
        4 => model_id().prop_map(|m| ("model".to_string(), m)),
        2 => encoding_text().prop_map(|e| ("encoding".to_string(), e)),
        3 => list(vec!["exr", "previews", "heatmap", "EXR", ""]).prop_map(|o| ("outputs".to_string(), o)),
        2 => grid_text().prop_map(|g| ("wavelengths".to_string(), g)),
        1 => prop::sample::select(vec!["true", "false", "1", "yes", ""]).prop_map(|h| ("half".to_string(), h.to_string())),
        2 => list(vec!["D65", "FL11", "A", "F2", "d65", "E", "none"]).prop_map(|p| ("previews".to_string(), p)),
        1 => prop::sample::select(vec!["FL11", "D65", "A", "nope", ""]).prop_map(|h| ("heatmap".to_string(), h.to_string())),
        3 => prop_oneof![
            prop::sample::select(vec!["a.png", "../../etc/passwd", "x.jpg", "y.tif", "z.exr", ".hidden", "/", "a\\b.png", "noext"]).prop_map(String::from),
            any::<String>(),
        ].prop_map(|n| ("name".to_string(), n)),
        1 => ("[a-z_]{0,8}", "[ -~]{0,8}"),
    ];
    prop::collection::vec(param, 0..6).prop_map(|ps| {
        ps.iter()
            .map(|(k, v)| format!("{}={}", encode(k, false), encode(v, true)))
            .collect::<Vec<_>>()
            .join("&")
    })
}

/// An upload: a sample texture damaged (PNG checksums mostly recomputed), random bytes, or
/// nothing.
pub(super) fn upload_body() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        8 => (0..samples().len(), mutations(4), any::<bool>()).prop_map(|(i, m, fix)| {
            let mut b = mutate(&samples()[i].bytes, &m);
            if fix {
                fix_png_crcs(&mut b);
            }
            b
        }),
        1 => prop::collection::vec(any::<u8>(), 0..300),
        1 => Just(vec![]),
    ]
}

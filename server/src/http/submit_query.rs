//! The query of a job submission (`POST /v1/jobs`): checked and turned into the stored
//! [`JobParams`], and the client's file name made safe.

use crate::domain::jobs::JobParams;
use crate::http::problem::Problem;
use uplift_api::SubmitQuery;

fn list_of(s: &Option<String>, default: &[&str]) -> Vec<String> {
    match s {
        None => default.iter().map(|x| x.to_string()).collect(),
        Some(s) => s
            .split(',')
            .map(|x| x.trim())
            .filter(|x| !x.is_empty())
            .map(String::from)
            .collect(),
    }
}

/// Keeps the last path component of a client-given file name, with safe characters only.
pub fn sanitise_name(name: Option<&str>) -> String {
    let raw = name.unwrap_or("texture");
    let last = raw.rsplit(['/', '\\']).next().unwrap_or("");
    let clean: String = last
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_') {
                c
            } else {
                '_'
            }
        })
        .take(120)
        .collect();
    let clean = clean.trim_start_matches('.').to_string();
    if clean.is_empty() {
        "texture".into()
    } else {
        clean
    }
}

/// Checks the submit query and turns it into stored parameters.
pub fn parse_submit(q: &SubmitQuery, max_pixels: u64) -> Result<JobParams, Problem> {
    let outputs = list_of(&q.outputs, &["exr", "previews"]);
    let mut exr = false;
    let mut previews = false;
    let mut heat = false;
    for o in &outputs {
        match o.to_ascii_lowercase().as_str() {
            "exr" => exr = true,
            "previews" => previews = true,
            "heatmap" => heat = true,
            other => {
                return Err(Problem::invalid(format!(
                    "outputs: unknown output {other:?}; use exr, previews, heatmap"
                )))
            }
        }
    }
    let wavelengths = match &q.wavelengths {
        None => [380.0, 780.0, 5.0],
        Some(w) => uplift_spectral::spectrum::WavelengthGrid::parse_numbers(w).map_err(|_| {
            Problem::invalid(format!(
                "wavelengths must be start:end:step in nm, e.g. 380:780:5; got {:?}",
                w.chars().take(40).collect::<String>()
            ))
        })?,
    };
    let params = JobParams {
        encoding: q.encoding.map(|e| e.name().to_string()),
        wavelengths,
        half: q.half.unwrap_or(true),
        exr,
        previews: if previews {
            list_of(&q.previews, &uplift_texture::DEFAULT_PREVIEWS)
        } else {
            vec![]
        },
        heatmap: if heat {
            Some(q.heatmap.clone().unwrap_or_else(|| "FL11".into()))
        } else {
            None
        },
        compression: q.compression.map(|c| c.name().to_string()),
        tiled: q.tiled.unwrap_or(false),
    };
    if q.heatmap.is_some() && !heat {
        return Err(Problem::invalid(
            "heatmap names an illuminant but outputs does not include heatmap",
        ));
    }
    params.options(max_pixels).map_err(Problem::invalid)?;
    Ok(params)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::http::problem::Kind;

    #[test]
    fn names_are_sanitised() {
        assert_eq!(sanitise_name(Some("../../etc/passwd")), "passwd");
        assert_eq!(
            sanitise_name(Some("C:\\tex\\wood grain.png")),
            "wood_grain.png"
        );
        assert_eq!(sanitise_name(Some("..")), "texture");
        assert_eq!(sanitise_name(None), "texture");
    }

    #[test]
    fn submit_parameters() {
        let q = SubmitQuery {
            outputs: Some("exr,previews,heatmap".into()),
            wavelengths: Some("400:700:10".into()),
            half: Some(false),
            previews: Some("D65,A".into()),
            ..Default::default()
        };
        let p = parse_submit(&q, 1 << 20).expect("valid");
        assert_eq!(p.wavelengths, [400.0, 700.0, 10.0]);
        assert_eq!(p.previews, vec!["D65", "A"]);
        assert_eq!(p.heatmap.as_deref(), Some("FL11"));
        assert!(p.exr && !p.half);
        let bad = |q: SubmitQuery| parse_submit(&q, 1 << 20).map_err(|p| p.kind).err();
        assert_eq!(
            bad(SubmitQuery {
                outputs: Some("jpeg".into()),
                ..Default::default()
            }),
            Some(Kind::InvalidValue)
        );
        assert_eq!(
            bad(SubmitQuery {
                wavelengths: Some("1:2".into()),
                ..Default::default()
            }),
            Some(Kind::InvalidValue)
        );
        assert_eq!(
            bad(SubmitQuery {
                previews: Some("NOPE".into()),
                ..Default::default()
            }),
            Some(Kind::InvalidValue)
        );
    }
}

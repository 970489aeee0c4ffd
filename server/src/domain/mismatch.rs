//! The mismatch query: the metamer mismatch region of one colour under a second light, computed
//! on the pool (a few hundred small linear programs), in the wire form.

use crate::domain::compute::Compute;
use crate::domain::models::ServedModel;
use crate::domain::uplift::{parse_colour, UpliftError, UpliftLimits};
use std::sync::Arc;
use uplift_api::mismatch::{BoundaryPoint, Extent, MismatchQuery, MismatchResponse, Placed};
use uplift_appearance::DEFAULT_DIRECTIONS;
use uplift_model::model;
use uplift_spectral::colour::Illuminant;

/// Checks the query, then computes the region of `served`'s model on the pool.
pub async fn mismatch(
    compute: &Compute,
    served: Arc<ServedModel>,
    q: MismatchQuery,
    limits: &UpliftLimits,
) -> Result<MismatchResponse, UpliftError> {
    let light = Illuminant::by_name(&q.illuminant)
        .map_err(|e| UpliftError::Invalid(format!("illuminant: {e}")))?;
    let input = parse_colour(q.rgb, q.encoding, limits)?;
    let directions = q.directions.unwrap_or(DEFAULT_DIRECTIONS);
    compute
        .run(move |_| {
            let r = served
                .model
                .mismatch(input, &light, directions)
                .map_err(|e| UpliftError::Invalid(e.to_string()))?;
            Ok(wire(&served.id, r))
        })
        .await
}

fn placed(p: model::Placed) -> Placed {
    Placed {
        xyz: p.xyz,
        lab: p.lab.into(),
        inside: p.inside,
        margin: p.margin,
    }
}

/// The model's report in the wire form.
fn wire(id: &str, r: model::MismatchReport) -> MismatchResponse {
    MismatchResponse {
        model: id.to_string(),
        illuminant: r.illuminant,
        rgb_linear: r.rgb_linear,
        directions: r.directions,
        boundary: r
            .boundary
            .into_iter()
            .map(|p| BoundaryPoint {
                direction: p.direction,
                xyz: p.xyz,
                lab: p.lab.into(),
                reflectance: p.reflectance,
            })
            .collect(),
        extent: Extent {
            l: r.extent.l,
            a: r.extent.a,
            b: r.extent.b,
        },
        answer: placed(r.answer),
        sigmoid: placed(r.sigmoid),
    }
}

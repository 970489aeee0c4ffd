//! Pictures the commands draw: the mismatch region's a*b* projection with its L* range.

use plotters::prelude::*;
use std::path::Path;
use uplift_model::model::MismatchReport;

/// The convex hull of points, counter-clockwise (Andrew's monotone chain).
fn hull(mut p: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    p.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(2 * p.len());
    for pass in [false, true] {
        let start = out.len();
        let iter: Box<dyn Iterator<Item = &(f64, f64)>> = if pass {
            Box::new(p.iter().rev())
        } else {
            Box::new(p.iter())
        };
        for &q in iter {
            while out.len() >= start + 2 && cross(out[out.len() - 2], out[out.len() - 1], q) <= 0.0
            {
                out.pop();
            }
            out.push(q);
        }
        out.pop();
    }
    out
}

/// Draws the region's a*b* projection (left) and L* range (right), with the model's answer
/// (blue) and the sigmoid's (red), as SVG at `path`.
pub fn plot_mismatch(r: &MismatchReport, path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::new(path, (760, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(600);
    let ab: Vec<(f64, f64)> = r.boundary.iter().map(|p| (p.lab.a, p.lab.b)).collect();
    let outline = hull(ab);
    let e = r.extent;
    let pad = |lo: f64, hi: f64| {
        let m = 0.1 * (hi - lo).max(1.0);
        (lo - m)..(hi + m)
    };
    let (ax, bx) = (
        pad(
            e.a[0].min(r.answer.lab.a).min(r.sigmoid.lab.a),
            e.a[1].max(r.answer.lab.a).max(r.sigmoid.lab.a),
        ),
        pad(
            e.b[0].min(r.answer.lab.b).min(r.sigmoid.lab.b),
            e.b[1].max(r.answer.lab.b).max(r.sigmoid.lab.b),
        ),
    );
    let title = format!(
        "mismatch region under {}: linear RGB ({:.3}, {:.3}, {:.3})",
        r.illuminant, r.rgb_linear[0], r.rgb_linear[1], r.rgb_linear[2]
    );
    let mut chart = ChartBuilder::on(&left)
        .caption(title, ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(ax, bx)?;
    chart.configure_mesh().x_desc("a*").y_desc("b*").draw()?;
    let mut closed = outline.clone();
    if let Some(&first) = outline.first() {
        closed.push(first);
    }
    chart.draw_series(std::iter::once(Polygon::new(
        closed.clone(),
        RGBColor(200, 200, 200).mix(0.5),
    )))?;
    chart.draw_series(LineSeries::new(closed, BLACK.stroke_width(1)))?;
    let marks = [
        (r.answer, RGBColor(0, 90, 200), "model"),
        (r.sigmoid, RGBColor(210, 40, 30), "sigmoid"),
    ];
    for (p, colour, name) in marks {
        chart
            .draw_series(std::iter::once(Circle::new(
                (p.lab.a, p.lab.b),
                5,
                colour.filled(),
            )))?
            .label(name)
            .legend(move |(x, y)| Circle::new((x, y), 5, colour.filled()));
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE.mix(0.8))
        .draw()?;
    let mut lchart = ChartBuilder::on(&right)
        .caption("L*", ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(40)
        .build_cartesian_2d(
            0.0..1.0,
            pad(
                e.l[0].min(r.answer.lab.l).min(r.sigmoid.lab.l),
                e.l[1].max(r.answer.lab.l).max(r.sigmoid.lab.l),
            ),
        )?;
    lchart
        .configure_mesh()
        .disable_x_mesh()
        .disable_x_axis()
        .draw()?;
    lchart.draw_series(std::iter::once(Rectangle::new(
        [(0.35, e.l[0]), (0.65, e.l[1])],
        RGBColor(200, 200, 200).filled(),
    )))?;
    for (p, colour, _) in marks {
        lchart.draw_series(std::iter::once(Circle::new(
            (0.5, p.lab.l),
            5,
            colour.filled(),
        )))?;
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::hull;

    #[test]
    fn the_hull_of_a_square_with_a_middle_point_is_the_square() {
        let h = hull(vec![
            (0.0, 0.0),
            (1.0, 0.0),
            (1.0, 1.0),
            (0.0, 1.0),
            (0.5, 0.5),
        ]);
        assert_eq!(h.len(), 4);
        assert!(!h.contains(&(0.5, 0.5)));
    }
}

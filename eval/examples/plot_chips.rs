//! Draws measured Munsell chips beside their uplifts (this model and the sigmoid table) into
//! `docs/chips.svg`, with the FL11 colour difference of each uplift in the legend.
//!
//! `cargo run --release -p uplift-eval --example plot_chips`

use plotters::prelude::*;
use uplift_formats::{builtin, merge};
use uplift_model::model::{FitConfig, Model};
use uplift_sigmoid::SigmoidTable;
use uplift_spectral::colour::{delta_e76, Colorimeter, Gamut, Illuminant, RgbSpace};
use uplift_spectral::spectrum::{wavelength, N_SAMPLES};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (chips, report) = builtin("munsell")?;
    let (chips, _) = merge(vec![(chips, report)]);
    let model = Model::fit(&FitConfig::default(), &chips, &|_, _, _| {})?;
    let space = RgbSpace::new(Gamut::Srgb);
    let table = SigmoidTable::fit(&space, 64);
    let fl11 = Colorimeter::new(&Illuminant::by_name("FL11")?);
    let names = ["5R4/14", "10GY6/8", "7.5PB3/6", "10Y8/12"];

    let root = SVGBackend::new("docs/chips.svg", (1200, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((2, 2));
    for (panel, name) in panels.iter().zip(names) {
        let chip = chips
            .iter()
            .find(|c| c.name == name)
            .ok_or("chip not in the atlas")?;
        let rgb = space.rgb(&chip.reflectance).to_array();
        let (mut ours, mut sig) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
        model.uplift(rgb, &mut ours);
        table.eval_into(rgb, &mut sig);
        let m = fl11.lab(&chip.reflectance);
        let de_ours = delta_e76(m, fl11.lab_f32(&ours));
        let de_sig = delta_e76(m, fl11.lab_f32(&sig));
        let mut chart = ChartBuilder::on(panel)
            .caption(format!("Munsell {name}"), ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(380f64..780f64, 0f64..1f64)?;
        chart
            .configure_mesh()
            .x_desc("wavelength (nm)")
            .y_desc("reflectance")
            .draw()?;
        let series = |v: &dyn Fn(usize) -> f64| {
            (0..N_SAMPLES)
                .map(|i| (wavelength(i), v(i)))
                .collect::<Vec<_>>()
        };
        chart
            .draw_series(LineSeries::new(
                series(&|i| chip.reflectance[i]),
                RGBColor(170, 170, 170).stroke_width(7),
            ))?
            .label("measured")
            .legend(|(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 20, y)],
                    RGBColor(170, 170, 170).stroke_width(7),
                )
            });
        chart
            .draw_series(LineSeries::new(
                series(&|i| ours[i] as f64),
                RGBColor(0, 110, 200).stroke_width(2),
            ))?
            .label(format!("octree (FL11 ΔE76 {de_ours:.3})"))
            .legend(|(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 20, y)],
                    RGBColor(0, 110, 200).stroke_width(2),
                )
            });
        chart
            .draw_series(LineSeries::new(
                series(&|i| sig[i] as f64),
                RGBColor(220, 60, 30).stroke_width(2),
            ))?
            .label(format!("sigmoid 64³ (FL11 ΔE76 {de_sig:.2})"))
            .legend(|(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 20, y)],
                    RGBColor(220, 60, 30).stroke_width(2),
                )
            });
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    println!("wrote docs/chips.svg");
    Ok(())
}

//! Figures behind two design decisions, printed as Markdown tables:
//!
//! 1. how many moment coefficients the measured Munsell chips need (mirrored, unwarped, 5 nm),
//!    judged under FL11 alone (the thesis) and under every shipped illuminant;
//! 2. why the tree's coordinates are linear RGB: the D65 round trip of trilinear interpolation of
//!    fitted vertex spectra in linear against sRGB-encoded coordinates.
//!
//! `cargo run --release -p uplift-eval --example figures`

use glam::DVec3;
use rayon::prelude::*;
use uplift_eval::{random_rgb, Stats};
use uplift_formats::builtin;
use uplift_model::base_grid::{fit_coefficients, FitOptions, CENTRE_PRIOR};
use uplift_model::moments::{coefficients, reconstruct};
use uplift_model::represent::judges;
use uplift_spectral::colour::{
    delta_e2000, delta_e76, srgb_decode, srgb_encode, Colorimeter, Gamut, Illuminant, RgbSpace,
};
use uplift_spectral::spectrum::{Samples, N_SAMPLES};

fn main() {
    let (chips, _) = builtin("munsell").expect("atlas");
    let fl11 = Colorimeter::new(&Illuminant::by_name("FL11").expect("FL11"));
    let all = judges();
    println!(
        "## Moment coefficients needed by the {} Munsell chips\n",
        chips.len()
    );
    println!("| coefficients | FL11 ΔE76 avg | FL11 max | worst illuminant avg | worst max | worst illuminant |");
    println!("|---:|---:|---:|---:|---:|---|");
    for count in [4, 6, 8, 11, 16, 21, 26, 31, 36, 41] {
        let rows: Vec<(f64, f64, &str)> = chips
            .par_iter()
            .map(|c| {
                let Ok(rec) = reconstruct(&coefficients(&c.reflectance, count)) else {
                    return (f64::NAN, f64::NAN, "-");
                };
                let f = delta_e76(fl11.lab(&c.reflectance), fl11.lab(&rec));
                let (w, ill) = all
                    .iter()
                    .map(|j| (delta_e76(j.lab(&c.reflectance), j.lab(&rec)), j.illuminant))
                    .fold((0.0, "-"), |a, b| if b.0 > a.0 { b } else { a });
                (f, w, ill)
            })
            .collect();
        let ok: Vec<&(f64, f64, &str)> = rows.iter().filter(|r| r.0.is_finite()).collect();
        let fl = Stats::of(ok.iter().map(|r| r.0).collect());
        let worst = Stats::of(ok.iter().map(|r| r.1).collect());
        let mut by_ill = std::collections::BTreeMap::new();
        for r in &ok {
            *by_ill.entry(r.2).or_insert(0) += 1;
        }
        let top = by_ill
            .iter()
            .max_by_key(|e| e.1)
            .map(|e| format!("{} ({} chips)", e.0, e.1))
            .unwrap_or_default();
        let failed = rows.len() - ok.len();
        let note = if failed > 0 {
            format!(", {failed} not bounded")
        } else {
            String::new()
        };
        println!(
            "| {count} | {:.3} | {:.3} | {:.3} | {:.3} | {top}{note} |",
            fl.avg, fl.max, worst.avg, worst.max
        );
    }

    println!(
        "\n## Tree coordinates: linear against sRGB-encoded (32 cells per axis, D65 round trip)\n"
    );
    let space = RgbSpace::new(Gamut::Srgb);
    let n = 32.0;
    let opts = FitOptions::default();
    let corner_spectrum = |target: DVec3| -> Samples {
        if target == DVec3::ZERO {
            return [0.0; N_SAMPLES];
        }
        if target == DVec3::ONE {
            return [1.0; N_SAMPLES];
        }
        // Continuation from mid grey, as the outward grid fit does, so far corners converge too.
        let grey = DVec3::splat(0.5);
        let mut c = CENTRE_PRIOR.to_vec();
        for k in 1..=8 {
            c = fit_coefficients(&space, grey + (target - grey) * (k as f64 / 8.0), &c, &opts)
                .coeffs;
        }
        reconstruct(&c).unwrap_or([0.5; N_SAMPLES])
    };
    println!("| coordinates | CIEDE2000 avg | p99 | max |");
    println!("|---|---:|---:|---:|");
    for (label, encoded) in [("linear RGB", false), ("sRGB-encoded", true)] {
        let pts = random_rgb(2000, 11);
        let errors: Vec<f64> = pts
            .par_iter()
            .map(|&rgb| {
                let x = DVec3::from_array(rgb);
                let u = if encoded {
                    DVec3::from_array(rgb.map(srgb_encode))
                } else {
                    x
                };
                let cell = (u * n).floor().min(DVec3::splat(n - 1.0));
                let t = u * n - cell;
                let mut s = [0.0; N_SAMPLES];
                for c in 0..8 {
                    let o =
                        DVec3::new((c & 1) as f64, ((c >> 1) & 1) as f64, ((c >> 2) & 1) as f64);
                    let w = (0..3)
                        .map(|a| if o[a] == 1.0 { t[a] } else { 1.0 - t[a] })
                        .product::<f64>();
                    let corner = (cell + o) / n;
                    let target = if encoded {
                        DVec3::from_array(corner.to_array().map(srgb_decode))
                    } else {
                        corner
                    };
                    let cs = corner_spectrum(target);
                    for i in 0..N_SAMPLES {
                        s[i] += w * cs[i];
                    }
                }
                delta_e2000(space.lab_of_rgb(x), space.light.lab(&s))
            })
            .collect();
        let st = Stats::of(errors);
        println!(
            "| {label} | {:.2e} | {:.2e} | {:.2e} |",
            st.avg, st.p99, st.max
        );
    }
}

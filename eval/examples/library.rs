//! A studio-sized swatch library: 20,000 synthetic smooth reflectances
//! ([`uplift_eval::synthetic_library`], fixed seed) fitted as constraints, then measured like
//! the Munsell atlas: fit time, file and cache sizes, reproduction at the exact RGB and at RGB
//! moved by 1e-5 (round-off between colorimetries), and the 8-bit robustness figures (FL11 ΔE76).
//!
//! `/usr/bin/time -v cargo run --release -p uplift-eval --example library [-- COUNT [FIELD]]`, with
//! FIELD `auto` (the default: direct for a library this size), `cached` or `direct`; `-- 20000
//! auto lib20k.csv` also writes the library as a CSV file for `uplift fit --constraints`.

use std::time::Instant;
use uplift_eval::{
    continuity, in_gamut_targets, nearest_distances, reproduction, robustness, synthetic_library,
    Target,
};
use uplift_model::model::{FieldKind, FitConfig, Model};
use uplift_spectral::colour::{Colorimeter, Illuminant};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // As the `uplift` binary does: freed large blocks go back to the system.
    uplift_model::model::memory::return_large_frees();
    let count: usize = match std::env::args().nth(1) {
        Some(a) => a.parse()?,
        None => 20_000,
    };
    let field = match std::env::args().nth(2) {
        None => FieldKind::Auto,
        Some(f) => {
            FieldKind::parse(&f).ok_or_else(|| format!("field {f:?}: use {}", FieldKind::NAMES))?
        }
    };
    let library = synthetic_library(count, 2026);
    if let Some(path) = std::env::args().nth(3) {
        let mut csv = String::from("name");
        for i in 0..uplift_spectral::spectrum::N_SAMPLES {
            csv += &format!(",{}", uplift_spectral::spectrum::wavelength(i));
        }
        for c in &library {
            csv += &format!("\n{}", c.name);
            for v in c.reflectance {
                csv += &format!(",{v}");
            }
        }
        csv.push('\n');
        std::fs::write(&path, csv)?;
        println!("wrote {path}");
    }
    let t = Instant::now();
    let config = FitConfig {
        field,
        ..FitConfig::default()
    };
    let model = Model::fit(&config, &library, &|_, _, _| {})?;
    let fit_s = t.elapsed().as_secs_f64();
    let file_bytes = model.to_bytes()?.len();
    // The process's peak so far: the fit and its file, before the measurements below add theirs.
    let fit_peak = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
            line.split_whitespace().nth(1)?.parse::<f64>().ok()
        })
        .map(|kb| format!("{:.2} GB ({kb} kB)", kb / 1e6))
        .unwrap_or_else(|| "unknown".into());
    let space = model.space();
    let r = &model.data().report;
    let s = model.summary();
    println!(
        "{count} given, {} kept, {} merged, {} metamers, {} rejected; {} field; fit {fit_s:.1} s, peak RSS {fit_peak} with the file encoded; file {file_bytes} bytes; {} vertices, built for queries {:.1} MB",
        r.constraints_kept,
        r.merged.len(),
        r.metamers.len(),
        r.rejected.len(),
        model.field_kind().name(),
        s.vertices,
        model.cache_bytes() as f64 / 1e6
    );
    // A checksum of the answers (FNV-1a over the f32 bits at 20,000 random colours), so a change
    // that should keep the field can be checked to keep it.
    let mut sum: u64 = 0xcbf2_9ce4_8422_2325;
    for rgb in uplift_eval::random_rgb(20_000, 99) {
        let mut s = [0f32; uplift_spectral::spectrum::N_SAMPLES];
        model.uplift(rgb, &mut s);
        for v in s {
            sum = (sum ^ v.to_bits() as u64).wrapping_mul(0x100_0000_01b3);
        }
    }
    println!("answers checksum {sum:016x}");
    let kept: std::collections::HashSet<&str> = model
        .constraints()
        .iter()
        .map(|k| k.name.as_str())
        .collect();
    let targets = in_gamut_targets(
        space,
        library.iter().filter(|c| kept.contains(c.name.as_str())),
    );
    let nearest = nearest_distances(&targets);
    let fl11 = Colorimeter::new(&Illuminant::by_name("FL11")?);
    let f37 = Colorimeter::new(&Illuminant::by_name("F3.7")?);
    let led = Colorimeter::new(&Illuminant::by_name("LED-RGB1")?);
    for judge in [&fl11, &f37, &led] {
        let e = &reproduction(&model, &targets, std::slice::from_ref(judge))[0];
        println!(
            "{}: exact RGB ΔE76 avg {:.4} p99 {:.4} max {:.4} ({} > 1); 8-bit through srgb8 max {:.3} ({} > 1)",
            e.illuminant,
            e.delta_e76.avg,
            e.delta_e76.p99,
            e.delta_e76.max,
            e.delta_e76.above_1,
            e.delta_e76_8bit.max,
            e.delta_e76_8bit.above_1
        );
        // Round-off between colorimetries: the RGB moved by 1e-5.
        let moved: Vec<Target> = targets.iter().map(|t| t.moved(1e-5)).collect();
        let m = &reproduction(&model, &moved, std::slice::from_ref(judge))[0];
        // Those whose nearest other swatch is farther than twice the move (else the moved RGB
        // can lie nearer that swatch).
        let apart: Vec<Target> = moved
            .iter()
            .zip(&nearest)
            .filter(|(_, &d)| d > 2.0 * 1e-5 * 3f64.sqrt())
            .map(|(t, _)| *t)
            .collect();
        let a = &reproduction(&model, &apart, std::slice::from_ref(judge))[0];
        println!(
            "{}: RGB moved by 1e-5, ΔE76 max {:.4} ({} > 1, worst {}); the {} of {} farther than twice the move from any other, max {:.4}",
            m.illuminant, m.delta_e76.max, m.delta_e76.above_1, m.worst, apart.len(), moved.len(), a.delta_e76.max
        );
        let rb = robustness(&model, space, &targets, judge, 3);
        for n in [&rb.texel_decoded, &rb.texel_srgb8] {
            let (v, o, near) = (&n.vs_measured, &n.vs_own_family, &n.vs_own_family_nearer);
            println!(
                "{}: {}: against the swatch avg {:.3} max {:.3} ({} > 1); against own family p99 {:.3} max {:.3}; within half the nearest-neighbour distance ({} of {}) max {:.3}",
                judge.illuminant, n.query, v.avg, v.max, v.above_1, o.p99, o.max, near.count, o.count, near.max
            );
        }
        let c = continuity(&model, judge, 300, 1.0 / 1024.0, 7);
        println!(
            "{}: continuity, CIEDE2000 between queries 1/1024 apart on 300 random lines, max {:.3} p99 {:.3}",
            judge.illuminant, c.delta_e2000.max, c.delta_e2000.p99
        );
    }
    Ok(())
}

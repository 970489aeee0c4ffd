//! The emission side of `fit`, `query` and `texture`: models of lights (`uplift fit --emission`),
//! RGB radiance → emission spectra, and HDR environment maps → emissive spectral EXR.

use crate::failure::Failure;
use anyhow::{anyhow, Context};
use std::io::{BufRead, BufWriter, Write};
use std::path::{Path, PathBuf};
use uplift_emission::{lamps_named, EmissionModel, Kind, Lamp};
use uplift_formats::{read_path_as, Extrapolate, Quantity, Reading};
use uplift_spectral::colour::{Encoding, Gamut};
use uplift_spectral::spectrum::{sample_at_f64, WavelengthGrid};
use uplift_texture::{emission_texture, EmissionTextureOptions, ExrCompression};

/// The emission model at `path`, or `None` when the file is not one (a reflectance model).
pub fn load_if_emission(path: Option<&Path>) -> Result<Option<EmissionModel>, Failure> {
    let Some(path) = path else { return Ok(None) };
    let mut head = [0u8; 8];
    let read = std::fs::File::open(path).and_then(|mut f| std::io::Read::read(&mut f, &mut head));
    if !read.is_ok_and(|n| n == 8) || !uplift_emission::file::is_emission_model(&head) {
        return Ok(None);
    }
    EmissionModel::load(path)
        .with_context(|| format!("cannot load emission model {}", path.display()))
        .map(Some)
        .map_err(Failure::input)
}

/// `uplift fit --emission`: the lamps named by `lamps` (`all`, `none`, or names) and those read
/// from `files`, fitted in `gamut` and saved to `out`.
pub fn fit(
    out: &Path,
    gamut: Gamut,
    lamps: &str,
    files: &[PathBuf],
    extrapolate: Extrapolate,
) -> Result<(), Failure> {
    let mut chosen: Vec<Lamp> = lamps_named(lamps).map_err(Failure::input)?;
    let how = Reading {
        extrapolate,
        quantity: Quantity::Emission,
    };
    for f in files {
        let (entries, report) = read_path_as(f, how).map_err(Failure::input)?;
        eprintln!("{}", report.summary());
        for s in &report.skipped {
            eprintln!("  skipped {}: {}", s.entry, s.reason);
        }
        for e in entries {
            chosen.push(Lamp::new(&e.name, &e.source, e.reflectance).map_err(Failure::input)?);
        }
    }
    let model = EmissionModel::fit(gamut, &chosen).map_err(Failure::input)?;
    let bytes = model
        .save(out)
        .with_context(|| format!("cannot write {}", out.display()))?;
    let count = |k: Kind| model.vertices().iter().filter(|v| v.kind == k).count();
    eprintln!(
        "emission model ({}): {} lamps, {} ring, {} blackbody, {} daylight and {} smooth vertices, {} triangles; file {} bytes ({})",
        gamut.name(), count(Kind::Lamp), count(Kind::Ring), count(Kind::Planck),
        count(Kind::Daylight), count(Kind::Smooth), model.triangles().len(), bytes, out.display()
    );
    Ok(())
}

/// `uplift query` on an emission model: `r g b` lines of linear radiance → CSV spectra.
pub fn query(
    model: &EmissionModel,
    encoding: Option<&str>,
    grid: &WavelengthGrid,
    header: bool,
    annotate: bool,
) -> Result<(), Failure> {
    if let Some(e) = encoding {
        if Encoding::parse_for(e, model.gamut()).ok() != Some(Encoding::Linear) {
            return Err(Failure::input(anyhow!(
                "--encoding {e:?}: an emission model takes linear radiance ({}, unbounded); use linear",
                model.gamut().name()
            )));
        }
    }
    let wavelengths = grid.wavelengths();
    let mut out = BufWriter::new(std::io::stdout().lock());
    if header {
        let mut names: Vec<String> = wavelengths.iter().map(|l| format!("{l}")).collect();
        if annotate {
            names.extend(["luminance".into(), "blend".into()]);
        }
        writeln!(out, "{}", names.join(","))?;
    }
    for (i, line) in std::io::stdin().lock().lines().enumerate() {
        let n = i + 1;
        let line = line.map_err(|e| Failure::input(anyhow!("line {n}: cannot read: {e}")))?;
        match answer(model, &wavelengths, &line, annotate) {
            Ok(Some(text)) => writeln!(out, "{text}")?,
            Ok(None) => {}
            Err(m) => {
                out.flush()?;
                return Err(Failure::input(anyhow!("line {n}: {m}")));
            }
        }
    }
    out.flush()?;
    Ok(())
}

/// One `r g b` line → its CSV spectrum (`None` for blank and `#` lines).
fn answer(
    model: &EmissionModel,
    wavelengths: &[f64],
    line: &str,
    annotate: bool,
) -> Result<Option<String>, String> {
    let Some(rgb) = crate::cmd::rgb_line::parse(line)? else {
        return Ok(None);
    };
    let blend = model.blend(rgb).map_err(|e| e.to_string())?;
    let s = model.spectrum_of(&blend);
    let mut buf = ryu::Buffer::new();
    let mut text = String::with_capacity(12 * wavelengths.len());
    for (k, l) in wavelengths.iter().enumerate() {
        if k > 0 {
            text.push(',');
        }
        text.push_str(buf.format(sample_at_f64(&s, *l)));
    }
    if annotate {
        text.push(',');
        text.push_str(buf.format(model.space().luminance(glam::DVec3::from(rgb))));
        let parts: Vec<String> = (0..3)
            .filter(|&k| blend.weights[k] > 1e-9)
            .map(|k| {
                let v = &model.vertices()[blend.vertices[k] as usize];
                format!("{}:{:.6}", v.name, blend.weights[k])
            })
            .collect();
        text.push(',');
        text.push_str(&parts.join(";"));
    }
    Ok(Some(text))
}

/// `uplift texture` on an emission model: each HDR OpenEXR → `<stem>.spectral.exr` in `out_dir`
/// with emissive `S0.` bands.
pub fn texture(
    model: &EmissionModel,
    inputs: &[PathBuf],
    out_dir: &Path,
    opts: &EmissionTextureOptions,
    json: bool,
) -> Result<(), Failure> {
    std::fs::create_dir_all(out_dir)
        .with_context(|| format!("cannot create {}", out_dir.display()))?;
    let mut reports = vec![];
    let mut failure: Option<Failure> = None;
    for input in inputs {
        let name = input.display().to_string();
        let stem = input
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "texture".into());
        let dest = out_dir.join(format!("{stem}.spectral.exr"));
        let run = std::fs::read(input)
            .map_err(|e| Failure::input(anyhow!("cannot read {name}: {e}")))
            .and_then(|bytes| {
                emission_texture(model, &bytes, &name, &dest, opts).map_err(|e| {
                    let input = e.is_input_error();
                    let f = Failure::from(e);
                    if input {
                        Failure { code: 2, ..f }
                    } else {
                        f
                    }
                })
            });
        match run {
            Ok(r) => {
                if !json {
                    println!(
                        "{name}: {}×{} → {} (emissive S0 bands, float); max radiance {:.6e}; {} black pixel(s) as zero spectra; {} at a lamp's own spectrum",
                        r.width, r.height, dest.display(), r.max_radiance, r.black_pixels, r.lamp_pixels
                    );
                }
                reports.push(serde_json::json!({ "input": name, "output": dest, "report": r }));
            }
            Err(f) => {
                eprintln!("uplift: error: {:#}", f.error);
                failure.get_or_insert(f);
            }
        }
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&reports)?);
    }
    match failure {
        Some(f) => Err(f),
        None => Ok(()),
    }
}

/// Options of the texture command that apply to an emission model, from its arguments.
pub fn texture_options(
    wavelengths: &str,
    compression: &str,
    max_pixels: u64,
    no_sync: bool,
) -> Result<EmissionTextureOptions, Failure> {
    Ok(EmissionTextureOptions {
        grid: WavelengthGrid::parse(wavelengths).map_err(Failure::input)?,
        compression: ExrCompression::parse(compression).ok_or_else(|| {
            Failure::input(anyhow!(
                "unknown compression {compression:?}: use piz, zip, zips, rle or none"
            ))
        })?,
        max_pixels,
        durable: !no_sync,
    })
}

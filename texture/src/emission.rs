//! HDR environment maps through an emission model: a linear OpenEXR's RGB radiance → a spectral
//! OpenEXR with the layout's emissive `S0.<λ>nm` bands (float samples: radiance exceeds what
//! half floats hold).
//!
//! Every pixel is checked before anything is written: NaN, infinite or negative radiance, or a
//! chromaticity outside the model's domain, is refused naming the pixel. Black pixels (all three
//! channels 0) have no chromaticity; they become zero spectra, counted in the report.

use crate::decode::{decode_limited, InputFormat};
use crate::error::TextureError;
use crate::output::{io_error, write_output};
use rayon::prelude::*;
use serde::Serialize;
use std::io::{BufWriter, Write};
use std::path::Path;
use uplift_emission::EmissionModel;
use uplift_exr::{write_spectral_exr, ExrCompression, ExrSpec, SpectraData, SpectraTable, Strip};
use uplift_spectral::spectrum::{Resampler, WavelengthGrid, N_SAMPLES};

/// What an emission texture run did.
#[derive(Clone, Debug, Serialize)]
pub struct EmissionTextureReport {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Black pixels, written as zero spectra.
    pub black_pixels: u64,
    /// The largest channel value of the input.
    pub max_radiance: f64,
    /// Pixels whose spectrum is a lamp's own (the blend's lamp weight is 1 to 1e-9).
    pub lamp_pixels: u64,
}

/// How an emission texture is written.
#[derive(Clone, Debug)]
pub struct EmissionTextureOptions {
    /// Bands of the spectral EXR.
    pub grid: WavelengthGrid,
    /// Compression of its blocks.
    pub compression: ExrCompression,
    /// Largest input accepted, pixels.
    pub max_pixels: u64,
    /// Sync the output before and after its rename.
    pub durable: bool,
}

/// Uplifts the HDR OpenEXR `bytes` (named `name` in messages) with `model` into `dest`.
pub fn emission_texture(
    model: &EmissionModel,
    bytes: &[u8],
    name: &str,
    dest: &Path,
    opts: &EmissionTextureOptions,
) -> Result<EmissionTextureReport, TextureError> {
    let (grid, durable) = (&opts.grid, opts.durable);
    let image = decode_limited(bytes, name, opts.max_pixels)?;
    if image.format != InputFormat::Exr {
        return Err(TextureError::Unsupported {
            name: name.to_string(),
            message: "an emission model uplifts linear HDR OpenEXR images only".into(),
        });
    }
    let (w, h) = (image.width as usize, image.height as usize);
    let rgb: Vec<[f32; 3]> = (0..w * h)
        .map(|p| std::array::from_fn(|c| image.rgb.unit(3 * p + c)))
        .collect();
    // Check every pixel first: the writer's spectrum callback cannot fail.
    let checked: Result<Vec<(bool, bool)>, TextureError> = rgb
        .par_iter()
        .enumerate()
        .map(|(p, px)| {
            if px.iter().all(|v| *v == 0.0) {
                return Ok((true, false));
            }
            let v = px.map(f64::from);
            let blend = model.blend(v).map_err(|e| TextureError::Decode {
                name: name.to_string(),
                message: format!("pixel ({}, {}): {e}", p % w, p / w),
            })?;
            let lamp = blend.weights.iter().zip(blend.vertices).any(|(wt, v)| {
                *wt > 1.0 - 1e-9 && model.vertices()[v as usize].kind == uplift_emission::Kind::Lamp
            });
            Ok((false, lamp))
        })
        .collect();
    let checked = checked?;
    let max_radiance = rgb
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(f64::from(*v)));
    let spectrum = |c: u32, out: &mut [f32; N_SAMPLES]| {
        let px = rgb[c as usize];
        *out = match model.spectrum(px.map(f64::from)) {
            Ok(s) => s.map(|v| v as f32),
            Err(_) => [0.0; N_SAMPLES], // black (the others were checked above)
        };
    };
    let gamut = model.gamut();
    let white = model
        .space()
        .xy(glam::DVec3::ONE)
        .unwrap_or([0.3127, 0.329]);
    let p = gamut.primaries();
    let spectra = SpectraTable {
        resampler: Resampler::new(grid),
        data: SpectraData::OnTheFly,
    };
    let wavelengths = grid.wavelengths();
    let spec = ExrSpec {
        width: w,
        height: h,
        rgb: &rgb,
        alpha: false,
        spectra: &spectra,
        wavelengths: &wavelengths,
        half: false,
        compression: opts.compression,
        tiled: false,
        emissive: true,
        chromaticities: [p[0], p[1], p[2], white],
        uplift: &spectrum,
    };
    let block = spec.block_lines();
    let rows = block * (65_536 / (w.max(1) * block)).max(1);
    let index: Vec<u32> = (0..(w * h) as u32).collect();
    let strips = (0..h).step_by(rows).map(|y0| {
        let n = rows.min(h - y0);
        Strip {
            y0,
            rows: n,
            index: &index[y0 * w..(y0 + n) * w],
            alpha: None,
        }
    });
    write_output(dest, durable, |f| {
        let mut bw = BufWriter::new(f);
        write_spectral_exr(&mut bw, dest, &spec, strips, &|_| {}, &|| false)?;
        bw.flush().map_err(|e| io_error(dest, e))?;
        bw.into_inner().map_err(|e| io_error(dest, e.into_error()))
    })?;
    Ok(EmissionTextureReport {
        width: image.width,
        height: image.height,
        black_pixels: checked.iter().filter(|c| c.0).count() as u64,
        max_radiance,
        lamp_pixels: checked.iter().filter(|c| c.1).count() as u64,
    })
}

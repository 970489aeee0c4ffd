//! The reader of the spectral OpenEXR: the bands of a file in this layout, per texel.

use crate::error::ExrError;
use crate::layout::{parse_band_channel, parse_emissive_channel};
use std::path::Path;

/// A spectral image as read back: width, height, band wavelengths (nm), one spectrum per texel
/// (row-major).
pub type SpectralTexels = (u32, u32, Vec<f64>, Vec<Vec<f32>>);

/// Reads a spectral OpenEXR written in this layout: `(width, height, wavelengths in nm, one
/// spectrum per texel in row-major order)`, of the full-resolution level. Bands are the
/// `T.<λ>nm` channels (the earlier `M00.<λ>nm` spelling is accepted too) or, in an image
/// without them, the emissive `S0.<λ>nm` channels, sorted by wavelength; other channels are
/// ignored. Malformed data is an error, never a panic.
pub fn read_spectral_exr(path: &Path) -> Result<SpectralTexels, ExrError> {
    use exr::prelude::*;
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| ExrError::Io {
        path: path.to_path_buf(),
        source: e,
    })?;
    let decode_err = |m: String| ExrError::Decode {
        name: name.clone(),
        message: m,
    };
    let read = std::panic::catch_unwind(|| {
        read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_buffered(std::io::Cursor::new(&bytes))
    });
    let image = match read {
        Ok(Ok(i)) => i,
        Ok(Err(e)) => return Err(decode_err(e.to_string())),
        Err(_) => {
            return Err(decode_err(
                "OpenEXR decoder failed on malformed data".into(),
            ))
        }
    };
    let layer = image.layer_data;
    let (w, h) = (layer.size.width(), layer.size.height());
    let bands_of = |parse: fn(&str) -> Option<f64>| -> Vec<(f64, &FlatSamples)> {
        let list = layer.channel_data.list.iter();
        list.filter_map(|c| parse(&c.name.to_string()).map(|l| (l, &c.sample_data)))
            .collect()
    };
    let mut bands = bands_of(parse_band_channel);
    if bands.is_empty() {
        bands = bands_of(parse_emissive_channel);
    }
    if bands.is_empty() {
        return Err(ExrError::Unsupported {
            name,
            message: "no spectral channels (T.<λ>nm or S0.<λ>nm) in this OpenEXR".into(),
        });
    }
    bands.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n = w * h;
    let mut spectra = vec![Vec::with_capacity(bands.len()); n];
    for (_, samples) in &bands {
        for (p, s) in spectra.iter_mut().enumerate() {
            let v = match samples {
                FlatSamples::F16(v) => v.get(p).map(|x| x.to_f32()),
                FlatSamples::F32(v) => v.get(p).copied(),
                FlatSamples::U32(v) => v.get(p).map(|&x| x as f32),
            };
            s.push(v.ok_or_else(|| decode_err("channel shorter than the image".into()))?);
        }
    }
    let wl = bands.iter().map(|b| b.0).collect();
    let to_u32 = |v: usize| u32::try_from(v).map_err(|_| decode_err("image too large".into()));
    Ok((to_u32(w)?, to_u32(h)?, wl, spectra))
}

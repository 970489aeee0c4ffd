//! The stages after decoding, as [`process_decoded`] runs them: check the image, find its distinct
//! colours, uplift each distinct colour (`uplift_colours`), count texels (`tally`), and write
//! the spectral EXR (`write_spectral`) and the PNG layers (`write_layer`), each atomically.

use crate::decode::{self, DecodedImage};
use crate::distinct::{self, Colours, Palette};
use crate::exr_out::{self, SpectraData, SpectraTable};
use crate::options::{output_names, plan, Plan, TextureOptions};
use crate::preview::{heat_colour, HEAT_SCALE, HEAT_SCALE_MAX};
use crate::report::{HeatmapReport, TextureError, TextureReport, Timings};
use crate::{check_cancel, sub};
use octree::atomic::write_atomic_with;
use octree::colour::{delta_e2000, Colorimeter, Encoding, Lab};
use octree::model::{Hit, Model};
use octree::sigmoid::SigmoidTable;
use octree::spectrum::N_SAMPLES;
use rayon::prelude::*;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// Largest spectral table kept in memory; beyond it spectra are computed per pixel while the
/// EXR is written (slower, bounded memory: only for textures with tens of millions of colours).
pub const SPECTRA_BUDGET_BYTES: usize = 1 << 30;

#[cfg(test)]
thread_local! {
    /// Tests lower the budget to exercise the per-pixel path.
    pub(crate) static TEST_BUDGET: std::cell::Cell<Option<usize>> = const { std::cell::Cell::new(None) };
}

fn spectra_budget() -> usize {
    #[cfg(test)]
    if let Some(b) = TEST_BUDGET.with(|b| b.get()) {
        return b;
    }
    SPECTRA_BUDGET_BYTES
}

/// Distinct colours uplifted per parallel work item.
const CHUNK: usize = 4096;

/// A `progress` callback shared by all stages.
type Progress<'a> = &'a (dyn Fn(&str, f64) + Sync);

/// Per distinct colour: what the outputs need besides the spectrum.
#[derive(Clone, Copy, Default)]
struct Derived {
    /// Linear RGB (clamped) for the EXR's R, G, B.
    rgb: [f32; 3],
    /// Bit 0: constrained; bit 1: clamped.
    flags: u8,
    /// ΔE2000 against the sigmoid under the heat-map illuminant.
    heat: f32,
}

const CONSTRAINED: u8 = 1;
const CLAMPED: u8 = 2;

/// The model and the distinct colours, read with one encoding: a colour's spectrum on demand.
struct Source<'a> {
    model: &'a Model,
    colours: &'a Colours,
    encoding: Encoding,
}

impl Source<'_> {
    /// Uplifts distinct colour `i` into `out`; its hit, linear RGB and whether it was clamped.
    /// 8-bit sRGB colours go through [`Model::uplift_srgb8`] (constraint snapping).
    fn spectrum(&self, i: usize, out: &mut [f32; N_SAMPLES]) -> (Hit, [f64; 3], bool) {
        let (lin, clamped) = self.colours.linear(i, self.encoding);
        let hit = match (self.colours, self.encoding) {
            (Colours::U8(c), Encoding::Srgb) => self.model.uplift_srgb8(c[i], out),
            _ => self.model.uplift(lin, out),
        };
        (hit, lin, clamped)
    }
}

/// What the uplift stage produced per distinct colour.
struct Uplifted {
    derived: Vec<Derived>,
    /// `layers` sRGB colours per distinct colour: the previews, then the heat map.
    looks: Vec<[u8; 3]>,
    /// The resampled spectra (or none, to be computed while the EXR is written).
    data: SpectraData,
}

/// The heat map's inputs: the sigmoid baseline and the illuminant's colorimeter.
struct Heat {
    sigmoid: SigmoidTable,
    judge: Colorimeter,
}

impl Heat {
    /// ΔE2000 between the model's spectrum `s` and the sigmoid's for linear RGB `lin`.
    fn delta_e(&self, s: &[f32; N_SAMPLES], lin: [f64; 3]) -> f64 {
        let mut sig = [0f32; N_SAMPLES];
        self.sigmoid.eval_into(lin, &mut sig);
        let lab_of = |v: &[f32; N_SAMPLES]| -> Lab { self.judge.lab(&v.map(|x| x as f64)) };
        delta_e2000(lab_of(s), lab_of(&sig))
    }
}

/// Texel counts over the whole image.
#[derive(Clone, Copy, Default)]
struct Tally {
    constrained: u64,
    clamped: u64,
    heat_sum: f64,
    heat_max: f64,
}

/// Runs distinct → uplift → encode on a decoded image; `name` is used in messages and reports,
/// `stem` for the output file names (empty → `texture`). The report's decode time is 0.
#[allow(clippy::too_many_arguments)]
pub fn process_decoded(
    model: &Model,
    image: &DecodedImage,
    name: &str,
    stem: &str,
    out_dir: &Path,
    opts: &TextureOptions,
    progress: &(dyn Fn(&str, f64) + Sync),
    cancel: &AtomicBool,
) -> Result<TextureReport, TextureError> {
    let plan = plan(opts)?;
    let stem = if stem.is_empty() { "texture" } else { stem };
    // Workers report from several threads: forward only non-decreasing fractions, one at a time.
    let last = std::sync::Mutex::new(f64::NEG_INFINITY);
    let monotone = |stage: &str, f: f64| {
        if let Ok(mut l) = last.lock() {
            if f >= *l {
                *l = f;
                progress(stage, f);
            }
        }
    };
    let progress: Progress = &monotone;
    let n_pixels = check_image(image, name, opts)?;
    let encoding = opts.encoding.unwrap_or(image.encoding);
    let mut timings = Timings::default();

    let t = Instant::now();
    progress("distinct", 0.1);
    let palette = distinct::distinct(&image.rgb, &sub(progress, "distinct", 0.1, 0.2), cancel)?;
    timings.distinct_s = t.elapsed().as_secs_f64();
    check_cancel(cancel)?;

    let t = Instant::now();
    progress("uplift", 0.2);
    let source = Source {
        model,
        colours: &palette.colours,
        encoding,
    };
    let heat = match &plan.heat {
        Some(ill) => {
            let sigmoid = SigmoidTable::fit(model.space(), opts.heatmap_res);
            check_cancel(cancel)?;
            Some(Heat {
                sigmoid,
                judge: Colorimeter::new(ill),
            })
        }
        None => None,
    };
    let up = uplift_colours(&source, heat.as_ref(), &plan, opts, progress, cancel)?;
    let tally = tally(&palette.index, &up.derived);
    timings.uplift_s = t.elapsed().as_secs_f64();
    check_cancel(cancel)?;

    let t = Instant::now();
    progress("encode", 0.5);
    std::fs::create_dir_all(out_dir).map_err(|e| TextureError::Io {
        path: out_dir.to_path_buf(),
        source: e,
    })?;
    let layers = layer_count(&plan);
    let (exr_share, png_share) = encode_shares(opts.spectral_exr, layers);
    let mut outputs = vec![];
    let rgb: Vec<[f32; 3]> = up.derived.iter().map(|d| d.rgb).collect();
    if opts.spectral_exr {
        let path = out_dir.join(format!("{stem}.spectral.exr"));
        let table = SpectraTable {
            grid: plan.grid,
            data: up.data,
        };
        let f = sub(progress, "encode", 0.5, 0.5 + 0.5 * exr_share);
        let spectra = Spectra {
            source: &source,
            table: &table,
            rgb: &rgb,
        };
        write_spectral(&path, image, &palette, &spectra, opts, &f, cancel)?;
        outputs.push(path);
    }
    let names = output_names(&plan, false, stem);
    for (layer, file_name) in names.iter().enumerate() {
        check_cancel(cancel)?;
        let path = out_dir.join(file_name);
        write_layer(
            &path,
            image,
            &palette,
            &up.looks,
            layers,
            layer,
            opts.durable,
        )?;
        outputs.push(path);
        let start = 0.5 + 0.5 * (exr_share + png_share * (layer + 1) as f64);
        progress("encode", start.min(1.0));
    }
    timings.encode_s = t.elapsed().as_secs_f64();
    progress("encode", 1.0);

    let heatmap = plan.heat.as_ref().map(|h| HeatmapReport {
        illuminant: h.name.to_string(),
        sigmoid_res: opts.heatmap_res,
        mean: tally.heat_sum / n_pixels.max(1) as f64,
        max: tally.heat_max,
        scale: HEAT_SCALE.to_string(),
        scale_max: HEAT_SCALE_MAX,
    });
    Ok(TextureReport {
        input: name.to_string(),
        format: image.format,
        bits: image.rgb.bits(),
        encoding,
        width: image.width,
        height: image.height,
        pixels: image.pixels(),
        alpha: image.alpha.is_some(),
        distinct_colours: palette.colours.len(),
        constrained_texels: tally.constrained,
        clamped_texels: tally.clamped,
        outputs,
        heatmap,
        timings,
    })
}

/// Checks the size against the limit and the sample counts against the size; the pixel count.
fn check_image(
    image: &DecodedImage,
    name: &str,
    opts: &TextureOptions,
) -> Result<usize, TextureError> {
    decode::check_size(name, image.width, image.height, opts.max_pixels)?;
    let n_pixels = image.pixels() as usize;
    if image.rgb.len() != 3 * n_pixels || image.alpha.as_ref().is_some_and(|a| a.len() != n_pixels)
    {
        return Err(TextureError::Decode {
            name: name.into(),
            message: "sample count does not match the size".into(),
        });
    }
    Ok(n_pixels)
}

/// PNG layers: one per preview illuminant, and the heat map.
fn layer_count(plan: &Plan) -> usize {
    plan.previews.len() + plan.heat.is_some() as usize
}

/// Shares of the encode stage's progress: the EXR's, and each PNG's.
fn encode_shares(spectral_exr: bool, pngs: usize) -> (f64, f64) {
    let exr_share = match (spectral_exr, pngs) {
        (false, _) => 0.0,
        (true, 0) => 1.0,
        (true, _) => 0.8,
    };
    let png_share = if pngs == 0 {
        0.0
    } else {
        (1.0 - exr_share) / pngs as f64
    };
    (exr_share, png_share)
}

/// The uplift stage: every distinct colour in parallel chunks, into its [`Derived`] values, its
/// layer colours and (within the memory budget) its spectrum resampled to the output grid.
fn uplift_colours(
    source: &Source,
    heat: Option<&Heat>,
    plan: &Plan,
    opts: &TextureOptions,
    progress: Progress,
    cancel: &AtomicBool,
) -> Result<Uplifted, TextureError> {
    let n = source.colours.len();
    let bands = plan.grid.len();
    let store = opts.spectral_exr
        && n.saturating_mul(bands)
            .saturating_mul(if opts.half { 2 } else { 4 })
            <= spectra_budget();
    let layers = layer_count(plan);
    let mut derived = vec![Derived::default(); n];
    let mut looks = vec![[0u8; 3]; n * layers.max(1)];
    let mut data = match (store, opts.half) {
        (true, true) => SpectraData::F16(vec![0u16; n * bands]),
        (true, false) => SpectraData::F32(vec![0f32; n * bands]),
        (false, _) => SpectraData::OnTheFly,
    };
    let chunks = n.div_ceil(CHUNK);
    let done = AtomicUsize::new(0);
    let up = sub(progress, "uplift", 0.2, 0.5);
    let rows: Vec<Rows> = match &mut data {
        SpectraData::F16(v) => v.chunks_mut(CHUNK * bands).map(Rows::F16).collect(),
        SpectraData::F32(v) => v.chunks_mut(CHUNK * bands).map(Rows::F32).collect(),
        SpectraData::OnTheFly => (0..chunks).map(|_| Rows::None).collect(),
    };
    derived
        .par_chunks_mut(CHUNK)
        .zip(looks.par_chunks_mut(CHUNK * layers.max(1)))
        .zip(rows.into_par_iter())
        .enumerate()
        .for_each(|(ci, ((der, look), mut rows))| {
            if cancel.load(Ordering::Relaxed) {
                return;
            }
            let mut s = [0f32; N_SAMPLES];
            let mut res: Vec<f32> = Vec::with_capacity(bands);
            for (j, d) in der.iter_mut().enumerate() {
                let (hit, lin, clamped) = source.spectrum(ci * CHUNK + j, &mut s);
                d.rgb = lin.map(|v| v as f32);
                d.flags =
                    (hit.constraint.is_some() as u8 * CONSTRAINED) | (clamped as u8 * CLAMPED);
                let look = &mut look[j * layers..(j + 1) * layers];
                for (slot, r) in look.iter_mut().zip(&plan.previews) {
                    *slot = r.srgb8(&s);
                }
                if let Some(heat) = heat {
                    let de = heat.delta_e(&s, lin);
                    d.heat = de as f32;
                    look[layers - 1] = heat_colour(de);
                }
                rows.store(j, bands, plan, &s, &mut res);
            }
            let k = done.fetch_add(1, Ordering::Relaxed) + 1;
            up(k as f64 / chunks.max(1) as f64);
        });
    check_cancel(cancel)?;
    Ok(Uplifted {
        derived,
        looks,
        data,
    })
}

/// One chunk's rows of the spectral table, when it is kept.
enum Rows<'a> {
    F16(&'a mut [u16]),
    F32(&'a mut [f32]),
    None,
}

impl Rows<'_> {
    /// Stores spectrum `s`, resampled to the output grid, as row `j` (`res` is scratch space).
    fn store(
        &mut self,
        j: usize,
        bands: usize,
        plan: &Plan,
        s: &[f32; N_SAMPLES],
        res: &mut Vec<f32>,
    ) {
        let row = j * bands..(j + 1) * bands;
        match self {
            Rows::None => {}
            Rows::F16(out) => {
                res.clear();
                plan.grid.resample_into(s, res);
                for (o, &v) in out[row].iter_mut().zip(res.iter()) {
                    *o = exr::prelude::f16::from_f32(v).to_bits();
                }
            }
            Rows::F32(out) => {
                res.clear();
                plan.grid.resample_into(s, res);
                out[row].copy_from_slice(res);
            }
        }
    }
}

/// Counts constrained and clamped texels and sums the heat map over the pixel index.
fn tally(index: &[u32], derived: &[Derived]) -> Tally {
    index
        .par_chunks(1 << 16)
        .map(|ch| {
            let mut acc = Tally::default();
            for &i in ch {
                let d = &derived[i as usize];
                acc.constrained += (d.flags & CONSTRAINED != 0) as u64;
                acc.clamped += (d.flags & CLAMPED != 0) as u64;
                acc.heat_sum += d.heat as f64;
                acc.heat_max = acc.heat_max.max(d.heat as f64);
            }
            acc
        })
        .reduce(Tally::default, |a, b| Tally {
            constrained: a.constrained + b.constrained,
            clamped: a.clamped + b.clamped,
            heat_sum: a.heat_sum + b.heat_sum,
            heat_max: a.heat_max.max(b.heat_max),
        })
}

/// What the spectral EXR is written from: the table (or the source, per pixel) and the RGB.
struct Spectra<'a> {
    source: &'a Source<'a>,
    table: &'a SpectraTable,
    rgb: &'a [[f32; 3]],
}

/// Writes the spectral EXR to `path`, atomically.
fn write_spectral(
    path: &Path,
    image: &DecodedImage,
    palette: &Palette,
    spectra: &Spectra,
    opts: &TextureOptions,
    progress: &(dyn Fn(f64) + Sync),
    cancel: &AtomicBool,
) -> Result<(), TextureError> {
    let space = spectra.source.model.space();
    let white = space.light.white();
    let sum = white.x + white.y + white.z;
    let p = space.gamut.primaries();
    let uplift = |c: u32, out: &mut [f32; N_SAMPLES]| {
        spectra.source.spectrum(c as usize, out);
    };
    let input = exr_out::ExrInput {
        width: image.width as usize,
        height: image.height as usize,
        index: &palette.index,
        rgb: spectra.rgb,
        alpha: image.alpha.as_ref(),
        spectra: spectra.table,
        wavelengths: &spectra.table.grid.wavelengths(),
        half: opts.half,
        compression: opts.compression,
        chromaticities: [p[0], p[1], p[2], [white.x / sum, white.y / sum]],
        uplift: &uplift,
    };
    write_output(path, opts.durable, |file| {
        let mut bw = BufWriter::with_capacity(1 << 20, file);
        exr_out::write_spectral_exr(&mut bw, &input, path, progress, cancel)?;
        bw.flush().map_err(|e| io_error(path, e))?;
        bw.into_inner().map_err(|e| io_error(path, e.into_error()))
    })
}

/// Writes PNG layer `layer` of `layers` (a preview or the heat map) to `path`, atomically.
fn write_layer(
    path: &Path,
    image: &DecodedImage,
    palette: &Palette,
    looks: &[[u8; 3]],
    layers: usize,
    layer: usize,
    durable: bool,
) -> Result<(), TextureError> {
    let w = image.width as usize;
    let h = image.height as usize;
    let ch = if image.alpha.is_some() { 4 } else { 3 };
    let mut buf = vec![0u8; w * h * ch];
    buf.par_chunks_mut(w * ch).enumerate().for_each(|(y, row)| {
        for (x, px) in row.chunks_exact_mut(ch).enumerate() {
            let p = y * w + x;
            let c = palette.index[p] as usize;
            px[..3].copy_from_slice(&looks[c * layers + layer]);
            if let Some(a) = &image.alpha {
                px[3] = a.to_u8(p);
            }
        }
    });
    write_output(path, durable, |file| {
        write_png(file, path, &buf, image.width, image.height, ch)
    })
}

fn io_error(path: &Path, source: std::io::Error) -> TextureError {
    TextureError::Io {
        path: PathBuf::from(path),
        source,
    }
}

/// Writes an output with [`write_atomic_with`] (with `durable`, synced before and after the
/// rename), with I/O errors as [`TextureError::Io`].
pub fn write_output(
    dest: &Path,
    durable: bool,
    write: impl FnOnce(File) -> Result<File, TextureError>,
) -> Result<(), TextureError> {
    write_atomic_with(dest, durable, write, io_error)
}

fn write_png(
    file: File,
    path: &Path,
    buf: &[u8],
    w: u32,
    h: u32,
    ch: usize,
) -> Result<File, TextureError> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder;
    let mut bw = BufWriter::with_capacity(1 << 20, file);
    let colour = if ch == 4 {
        image::ExtendedColorType::Rgba8
    } else {
        image::ExtendedColorType::Rgb8
    };
    PngEncoder::new_with_quality(&mut bw, CompressionType::Fast, FilterType::Adaptive)
        .write_image(buf, w, h, colour)
        .map_err(|e| match e {
            image::ImageError::IoError(io) => io_error(path, io),
            other => TextureError::Encode {
                path: path.to_path_buf(),
                message: other.to_string(),
            },
        })?;
    bw.into_inner().map_err(|e| io_error(path, e.into_error()))
}

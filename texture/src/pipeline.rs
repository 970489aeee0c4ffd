//! The stages after decoding, as [`process_decoded`] runs them: check the image, find its distinct
//! colours, uplift each distinct colour (`uplift_colours`), count texels (`tally`), and write
//! the spectral EXR (`write_spectral`) and the PNG layers (`write_layer`), each atomically.

use crate::decode::{self, DecodedImage};
use crate::distinct::{Colours, TableBuilder};
use crate::encode::{self, Layer, Looks, Outputs};
use crate::error::{check_cancel, TextureError};
use crate::options::{output_names, plan, Plan, TextureOptions};
pub use crate::output::write_output;
use crate::preview::{heat_colour, srgb8_all, HEAT_SCALE, HEAT_SCALE_MAX};
use crate::progress::{compression_cost, ExrWork, Monotone, Progress, Stage, Work};
use crate::report::{HeatmapReport, TextureReport, Timings};
use crate::strips::Pixels;
use half::slice::{HalfBitsSliceExt, HalfFloatSliceExt};
use rayon::prelude::*;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;
use uplift_exr::{ExrSpec, SpectraData, SpectraTable};
use uplift_model::model::{Hit, Model};
use uplift_sigmoid::SigmoidTable;
use uplift_spectral::colour::{delta_e2000, Colorimeter, Encoding, Lab};
use uplift_spectral::spectrum::N_SAMPLES;

/// Largest spectral table kept in memory; beyond it each strip's distinct colours are computed
/// once while the EXR is written, into a table of the strip's own (bounded memory: for
/// textures with millions of colours, such as photographic noise at 4096² and 8192²).
pub const SPECTRA_BUDGET_BYTES: usize = 640 << 20;

/// Pixels per strip of the distinct-colour pass.
const DISTINCT_STRIP_PIXELS: usize = 1 << 20;

#[cfg(test)]
thread_local! {
    /// Tests lower the budget to exercise the per-strip tables.
    pub(crate) static TEST_BUDGET: std::cell::Cell<Option<usize>> = const { std::cell::Cell::new(None) };
}

fn spectra_budget() -> usize {
    #[cfg(test)]
    if let Some(b) = TEST_BUDGET.with(|b| b.get()) {
        return b;
    }
    SPECTRA_BUDGET_BYTES
}

/// Whether the spectra of `colours` colours on `bands` bands fit the table's memory budget.
fn fits_budget(colours: usize, bands: usize, half: bool) -> bool {
    colours
        .saturating_mul(bands)
        .saturating_mul(if half { 2 } else { 4 })
        <= spectra_budget()
}

/// Distinct colours uplifted per parallel work item.
const CHUNK: usize = 4096;

/// Per distinct colour: what the outputs need besides the spectrum.
#[derive(Clone, Copy, Default)]
struct Derived {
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

    /// Uplifts distinct colour `i` into `out`, as [`Source::spectrum`] does, without the linear
    /// RGB when the lookup does not need it (8-bit sRGB: no `powf` per texel while encoding).
    fn spectrum_only(&self, i: usize, out: &mut [f32; N_SAMPLES]) {
        match (self.colours, self.encoding) {
            (Colours::U8(c), Encoding::Srgb) => {
                self.model.uplift_srgb8(c[i], out);
            }
            _ => {
                self.spectrum(i, out);
            }
        }
    }
}

/// What the uplift stage produced per distinct colour.
struct Uplifted {
    derived: Vec<Derived>,
    /// Linear RGB (clamped) per distinct colour, for the EXR's R, G, B.
    rgb: Vec<[f32; 3]>,
    /// `layers` sRGB colours per distinct colour: the previews, then the heat map.
    looks: Vec<[u8; 3]>,
    /// The resampled spectra (or none, to be computed strip by strip while the EXR is written).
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

impl Tally {
    fn add(&mut self, o: &Tally) {
        self.constrained += o.constrained;
        self.clamped += o.clamped;
        self.heat_sum += o.heat_sum;
        self.heat_max = self.heat_max.max(o.heat_max);
    }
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
    progress: &dyn Progress,
    cancel: &AtomicBool,
) -> Result<TextureReport, TextureError> {
    check_image(image, name, opts)?;
    let monotone = Monotone::new(progress);
    process_pixels(
        model,
        &Pixels::Whole(image),
        name,
        stem,
        out_dir,
        opts,
        &monotone,
        cancel,
    )
}

/// Runs distinct → uplift → encode on a source of strips (the image's size already checked).
#[allow(clippy::too_many_arguments)]
pub(crate) fn process_pixels(
    model: &Model,
    pixels: &Pixels,
    name: &str,
    stem: &str,
    out_dir: &Path,
    opts: &TextureOptions,
    progress: &Monotone,
    cancel: &AtomicBool,
) -> Result<TextureReport, TextureError> {
    let plan = plan(opts)?;
    let stem = if stem.is_empty() { "texture" } else { stem };
    let info = pixels.info();
    let encoding = opts.encoding.unwrap_or(info.encoding);
    let (w, h) = (info.width as usize, info.height as usize);
    let n_pixels = w * h;
    let mut timings = Timings::default();
    let mut work = Work {
        pixels: n_pixels as u64,
        colours: None,
        decoded_whole: matches!(pixels, Pixels::Whole(_)),
        layers: layer_count(&plan),
        exr: None,
    };
    let exr_work = |colours: usize| {
        opts.spectral_exr.then(|| {
            let bands = plan.grid.len();
            let bps = if opts.half { 2 } else { 4 };
            ExrWork {
                texel_bytes: (3 + info.alpha as usize + bands) * bps,
                bands,
                s_per_byte: compression_cost(opts.compression),
                strip_spectra: !fits_budget(colours, bands, opts.half),
            }
        })
    };
    work.exr = exr_work(n_pixels);
    progress.plan(&work);

    // The distinct colours, a strip at a time (for a streamed PNG, its first decoding pass).
    let t = Instant::now();
    progress.report(Stage::Distinct, 0.0);
    let mut builder = TableBuilder::default();
    let rows = (DISTINCT_STRIP_PIXELS / w.max(1)).max(1);
    let decode_s = pixels.for_each_strip(rows, |strip| {
        check_cancel(cancel)?;
        builder.add(strip.rgb, cancel)?;
        let done = (strip.y0 + strip.rows) as f64 / h.max(1) as f64;
        progress.report(Stage::Distinct, done);
        Ok(())
    })?;
    let table = builder.finish();
    work.colours = Some(table.colours.len() as u64);
    work.exr = exr_work(table.colours.len());
    progress.plan(&work);
    timings.decode_s = decode_s;
    timings.distinct_s = t.elapsed().as_secs_f64() - decode_s;
    check_cancel(cancel)?;

    let t = Instant::now();
    progress.report(Stage::Uplift, 0.0);
    let source = Source {
        model,
        colours: &table.colours,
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
    timings.uplift_s = t.elapsed().as_secs_f64();
    check_cancel(cancel)?;

    let t = Instant::now();
    progress.report(Stage::Encode, 0.0);
    std::fs::create_dir_all(out_dir).map_err(|e| TextureError::Io {
        path: out_dir.to_path_buf(),
        source: e,
    })?;
    let layers = layer_count(&plan);
    let table_spectra = SpectraTable {
        resampler: plan.resampler.clone(),
        data: up.data,
    };
    let wavelengths = plan.grid.wavelengths();
    let uplift = |c: u32, out: &mut [f32; N_SAMPLES]| source.spectrum_only(c as usize, out);
    let mut paths = vec![];
    let exr = if opts.spectral_exr {
        let path = out_dir.join(format!("{stem}.spectral.exr"));
        paths.push(path.clone());
        let space = model.space();
        let white = space.light.white();
        let sum = white.x + white.y + white.z;
        let p = space.gamut.primaries();
        let spec = ExrSpec {
            width: w,
            height: h,
            rgb: &up.rgb,
            alpha: info.alpha,
            spectra: &table_spectra,
            wavelengths: &wavelengths,
            half: opts.half,
            compression: opts.compression,
            tiled: opts.tiled,
            emissive: false,
            chromaticities: [p[0], p[1], p[2], [white.x / sum, white.y / sum]],
            uplift: &uplift,
        };
        Some((path, spec))
    } else {
        None
    };
    let pngs: Vec<Layer> = output_names(&plan, false, stem)
        .iter()
        .enumerate()
        .map(|(layer, file_name)| Layer {
            path: out_dir.join(file_name),
            layer,
        })
        .collect();
    paths.extend(pngs.iter().map(|l| l.path.clone()));
    let outputs = Outputs {
        exr,
        pngs,
        looks: Looks {
            looks: &up.looks,
            layers,
        },
        durable: opts.durable,
        strip_rows: opts.strip_rows,
    };
    let mut tally = Tally::default();
    let mut count = |index: &[u32]| tally.add(&self::tally(index, &up.derived));
    encode::encode(
        pixels,
        &table,
        &outputs,
        &mut count,
        &progress.of(Stage::Encode),
        cancel,
    )?;
    // A streamed source is decoded again while encoding, overlapped with it: that time is the
    // encode stage's.
    timings.encode_s = t.elapsed().as_secs_f64();
    progress.report(Stage::Encode, 1.0);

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
        format: info.format,
        bits: info.bits,
        encoding,
        width: info.width,
        height: info.height,
        pixels: n_pixels as u64,
        alpha: info.alpha,
        distinct_colours: table.colours.len(),
        constrained_texels: tally.constrained,
        clamped_texels: tally.clamped,
        outputs: paths,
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

/// The uplift stage: every distinct colour in parallel chunks, into its [`Derived`] values, its
/// layer colours and (within the memory budget) its spectrum resampled to the output grid.
fn uplift_colours(
    source: &Source,
    heat: Option<&Heat>,
    plan: &Plan,
    opts: &TextureOptions,
    progress: &Monotone,
    cancel: &AtomicBool,
) -> Result<Uplifted, TextureError> {
    let n = source.colours.len();
    let bands = plan.grid.len();
    let store = opts.spectral_exr && fits_budget(n, bands, opts.half);
    let layers = layer_count(plan);
    let mut derived = vec![Derived::default(); n];
    let mut rgb = vec![[0f32; 3]; n];
    let mut looks = vec![[0u8; 3]; n * layers.max(1)];
    let mut data = match (store, opts.half) {
        (true, true) => SpectraData::F16(vec![0u16; n * bands]),
        (true, false) => SpectraData::F32(vec![0f32; n * bands]),
        (false, _) => SpectraData::OnTheFly,
    };
    let chunks = n.div_ceil(CHUNK);
    let done = AtomicUsize::new(0);
    let up = progress.of(Stage::Uplift);
    let rows: Vec<Rows> = match &mut data {
        SpectraData::F16(v) => v.chunks_mut(CHUNK * bands).map(Rows::F16).collect(),
        SpectraData::F32(v) => v.chunks_mut(CHUNK * bands).map(Rows::F32).collect(),
        SpectraData::OnTheFly => (0..chunks).map(|_| Rows::None).collect(),
    };
    derived
        .par_chunks_mut(CHUNK)
        .zip(rgb.par_chunks_mut(CHUNK))
        .zip(looks.par_chunks_mut(CHUNK * layers.max(1)))
        .zip(rows.into_par_iter())
        .enumerate()
        .for_each(|(ci, (((der, lin_rgb), look), mut rows))| {
            if cancel.load(Ordering::Relaxed) {
                return;
            }
            let mut s = [0f32; N_SAMPLES];
            let mut res = vec![0f32; bands];
            for (j, (d, out_rgb)) in der.iter_mut().zip(lin_rgb.iter_mut()).enumerate() {
                let (hit, lin, clamped) = source.spectrum(ci * CHUNK + j, &mut s);
                *out_rgb = lin.map(|v| v as f32);
                d.flags =
                    (hit.constraint.is_some() as u8 * CONSTRAINED) | (clamped as u8 * CLAMPED);
                let look = &mut look[j * layers..(j + 1) * layers];
                srgb8_all(&plan.previews, &s, look);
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
        rgb,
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
        res: &mut [f32],
    ) {
        let row = j * bands..(j + 1) * bands;
        match self {
            Rows::None => {}
            Rows::F16(out) => {
                plan.resampler.resample(s, res);
                out[row]
                    .reinterpret_cast_mut::<half::f16>()
                    .convert_from_f32_slice(res);
            }
            Rows::F32(out) => plan.resampler.resample(s, &mut out[row]),
        }
    }
}

/// Counts constrained and clamped texels and sums the heat map over (a strip of) the pixel index.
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

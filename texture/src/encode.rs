//! The encode pass: the image is read once more, a strip of rows at a time, and every output is
//! written from each strip as it comes, all at once.
//!
//! - This thread reads a strip ([`Pixels::for_each_strip`]), indexes its pixels in the shared
//!   colour table and hands the strip to every writer (a bounded channel each, so a slow writer
//!   holds the reader back rather than strips piling up).
//! - The spectral EXR's writer ([`uplift_exr::write_spectral_exr`]) generates and compresses the
//!   strip's blocks on every core (rayon) while it writes the previous strip's compressed blocks,
//!   in order.
//! - Each PNG layer (preview, heat map) has its own thread and encoder, fed row by row.
//!
//! Memory is a few strips, whatever the image size. Each output is still written atomically:
//! when anything fails or the run is cancelled, every writer stops and no output is left behind
//! half-written.

use crate::decode::Interleaved;
use crate::distinct::Table;
use crate::error::TextureError;
use crate::output::{io_error, write_output};
use crate::strips::{Pixels, Samples, Strip};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::sync::Arc;
use uplift_durable::DirectWriter;
use uplift_exr::{write_spectral_exr, ExrSpec, StripSource};

/// Raw bytes of spectral EXR data aimed at per strip (it sets the strip height).
const STRIP_BUDGET: usize = 96 << 20;

/// One strip as the writers get it.
pub(crate) struct StripData {
    pub y0: usize,
    pub rows: usize,
    /// Colour index per pixel.
    pub index: Vec<u32>,
    /// Alpha per pixel, if any.
    pub alpha: Option<Interleaved>,
}

/// A strip as the EXR writer reads it: the shared strip and its alpha as fractions of the full
/// scale ([`Interleaved::unit`]).
struct ExrStrip {
    data: Arc<StripData>,
    alpha: Option<Vec<f32>>,
}

impl ExrStrip {
    fn new(data: Arc<StripData>) -> ExrStrip {
        let alpha = data
            .alpha
            .as_ref()
            .map(|a| (0..a.len()).map(|i| a.unit(i)).collect());
        ExrStrip { data, alpha }
    }
}

impl StripSource for ExrStrip {
    fn strip(&self) -> uplift_exr::Strip<'_> {
        uplift_exr::Strip {
            y0: self.data.y0,
            rows: self.data.rows,
            index: &self.data.index,
            alpha: self.alpha.as_deref(),
        }
    }
}

/// A PNG layer to write: the file and which of the per-colour looks it shows.
pub(crate) struct Layer {
    pub path: PathBuf,
    pub layer: usize,
}

/// The per-colour 8-bit looks, `layers` per colour (previews, then the heat map).
pub(crate) struct Looks<'a> {
    pub looks: &'a [[u8; 3]],
    pub layers: usize,
}

/// Everything the encode pass writes.
pub(crate) struct Outputs<'a> {
    /// The spectral EXR, when asked for.
    pub exr: Option<(PathBuf, ExrSpec<'a>)>,
    /// The PNG layers.
    pub pngs: Vec<Layer>,
    pub looks: Looks<'a>,
    /// Flush every output before renaming it into place.
    pub durable: bool,
    /// Strip height; `None` chooses one from the row size.
    pub strip_rows: Option<usize>,
}

/// The strip height: a multiple of the EXR's block height, near [`STRIP_BUDGET`] bytes of
/// samples with at least one block per core, or the one asked for (rounded up to whole blocks).
pub(crate) fn strip_rows(outputs: &Outputs, width: usize, height: usize) -> usize {
    let (lines, row_bytes) = match &outputs.exr {
        Some((_, spec)) => (
            spec.block_lines(),
            width * spec.channels() * spec.bytes_per_sample(),
        ),
        None => (1, width * 4 * 16),
    };
    let rows = match outputs.strip_rows {
        Some(r) => r.max(1).div_ceil(lines) * lines,
        None => {
            let blocks = (STRIP_BUDGET / (lines * row_bytes).max(1))
                .max(rayon::current_num_threads().max(1));
            blocks * lines
        }
    };
    rows.min(height.div_ceil(lines) * lines).max(1)
}

/// Runs the encode pass; `on_strip` sees each strip's colour indices (for the tallies),
/// `progress` the fraction of rows written.
pub(crate) fn encode(
    pixels: &Pixels,
    table: &Table,
    outputs: &Outputs,
    on_strip: &mut dyn FnMut(&[u32]),
    progress: &(dyn Fn(f64) + Sync),
    cancel: &AtomicBool,
) -> Result<(), TextureError> {
    let info = pixels.info();
    let (w, h) = (info.width as usize, info.height as usize);
    let rows = strip_rows(outputs, w, h);
    let writers = outputs.exr.is_some() as usize + outputs.pngs.len();
    // Raised by a writer that stopped, so that the reader and the other writers stop too.
    let failed = AtomicBool::new(false);
    let stop = || failed.load(Ordering::Relaxed) || cancel.load(Ordering::Relaxed);
    let mut senders: Vec<SyncSender<Arc<StripData>>> = Vec::with_capacity(writers);
    let mut receivers: Vec<Receiver<Arc<StripData>>> = Vec::with_capacity(writers);
    for _ in 0..writers {
        let (tx, rx) = sync_channel(1);
        senders.push(tx);
        receivers.push(rx);
    }
    let (read, written) = std::thread::scope(|s| {
        let mut rx = receivers.into_iter();
        let mut handles = vec![];
        let exr = outputs.exr.as_ref().and_then(|e| rx.next().map(|r| (e, r)));
        if let Some(((path, spec), r)) = exr {
            let failed = &failed;
            handles.push(s.spawn(move || {
                let r = write_exr(path, spec, outputs.durable, r, progress, &stop);
                if r.is_err() {
                    failed.store(true, Ordering::Relaxed);
                }
                r
            }));
        }
        for (layer, r) in outputs.pngs.iter().zip(rx) {
            let failed = &failed;
            let looks = &outputs.looks;
            handles.push(s.spawn(move || {
                let r = write_png(layer, looks, (w, h), info.alpha, outputs.durable, r, &stop);
                if r.is_err() {
                    failed.store(true, Ordering::Relaxed);
                }
                r
            }));
        }
        let mut done_rows = 0usize;
        let read = pixels.for_each_strip(rows, |strip: Strip| {
            if stop() {
                return Err(TextureError::Cancelled);
            }
            // On this thread: the rayon pool is busy compressing.
            let mut index = vec![0u32; strip.rows * w];
            table.index(strip.rgb, &mut index);
            on_strip(&index);
            let data = Arc::new(StripData {
                y0: strip.y0,
                rows: strip.rows,
                index,
                alpha: strip.alpha.map(owned),
            });
            for tx in &senders {
                // A writer that went away has failed; its error is the one reported.
                if tx.send(data.clone()).is_err() {
                    return Err(TextureError::Cancelled);
                }
            }
            done_rows += strip.rows;
            if outputs.exr.is_none() {
                progress(done_rows as f64 / h.max(1) as f64);
            }
            Ok(())
        });
        if read.is_err() {
            failed.store(true, Ordering::Relaxed);
        }
        drop(senders);
        let written: Vec<Result<(), TextureError>> = handles
            .into_iter()
            .map(|h| {
                h.join().unwrap_or_else(|_| {
                    Err(TextureError::Encode {
                        path: PathBuf::new(),
                        message: "an output writer crashed".into(),
                    })
                })
            })
            .collect();
        (read, written)
    });
    // The first real failure: the reader's (unless it only saw a writer go), then a writer's.
    if cancel.load(Ordering::Relaxed) {
        return Err(TextureError::Cancelled);
    }
    if let Err(e) = &read {
        if !matches!(e, TextureError::Cancelled) {
            return Err(read.err().unwrap_or(TextureError::Cancelled));
        }
    }
    for r in written {
        if let Err(e) = r {
            if !matches!(e, TextureError::Cancelled) {
                return Err(e);
            }
        }
    }
    if failed.load(Ordering::Relaxed) {
        return Err(TextureError::Cancelled);
    }
    Ok(())
}

fn owned(s: Samples) -> Interleaved {
    match s {
        Samples::U8(v) => Interleaved::U8(v.to_vec()),
        Samples::U16(v) => Interleaved::U16(v.to_vec()),
        Samples::F32(v) => Interleaved::F32(v.to_vec()),
    }
}

/// Writes the spectral EXR from the strips `rx` delivers, atomically.
fn write_exr(
    path: &Path,
    spec: &ExrSpec,
    durable: bool,
    rx: Receiver<Arc<StripData>>,
    progress: &(dyn Fn(f64) + Sync),
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<(), TextureError> {
    write_output(path, durable, |file| {
        let mut bw = DirectWriter::new(&file);
        let strips = rx.iter().map(ExrStrip::new);
        write_spectral_exr(&mut bw, path, spec, strips, progress, stop)?;
        bw.finish().map_err(|e| io_error(path, e))?;
        Ok(file)
    })
}

/// Writes one PNG layer (8-bit RGB, RGBA with alpha) from the strips `rx` delivers, atomically.
#[allow(clippy::too_many_arguments)]
fn write_png(
    layer: &Layer,
    looks: &Looks,
    (width, height): (usize, usize),
    alpha: bool,
    durable: bool,
    rx: Receiver<Arc<StripData>>,
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<(), TextureError> {
    let path = layer.path.as_path();
    let err = |e: png::EncodingError| match e {
        png::EncodingError::IoError(io) => io_error(path, io),
        other => TextureError::Encode {
            path: path.to_path_buf(),
            message: other.to_string(),
        },
    };
    let ch = if alpha { 4 } else { 3 };
    write_output(path, durable, |file| {
        let mut e = png::Encoder::new(&file, width as u32, height as u32);
        e.set_color(if alpha {
            png::ColorType::Rgba
        } else {
            png::ColorType::Rgb
        });
        e.set_depth(png::BitDepth::Eight);
        e.set_compression(png::Compression::Fast);
        e.set_filter(png::Filter::Adaptive);
        let mut writer = e.write_header().map_err(err)?;
        let mut sw = writer.stream_writer_with_size(1 << 20).map_err(err)?;
        let mut rows_done = 0usize;
        let mut buf = vec![];
        for strip in rx.iter() {
            if stop() {
                return Err(TextureError::Cancelled);
            }
            buf.clear();
            buf.resize(strip.rows * width * ch, 0);
            let alpha = strip.alpha.as_ref().map(|a| a.slice(0, a.len()));
            // On this thread: the rayon pool is busy compressing.
            for (p, px) in buf.chunks_exact_mut(ch).enumerate() {
                let c = strip.index[p] as usize;
                px[..3].copy_from_slice(&looks.looks[c * looks.layers + layer.layer]);
                if let Some(a) = alpha {
                    px[3] = a.to_u8(p);
                }
            }
            sw.write_all(&buf).map_err(|e| io_error(path, e))?;
            rows_done += strip.rows;
        }
        if rows_done < height {
            return Err(TextureError::Cancelled);
        }
        sw.finish().map_err(err)?;
        writer.finish().map_err(err)?;
        Ok(file)
    })
}

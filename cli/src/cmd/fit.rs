//! `uplift fit`: fit a model and save it.

use crate::failure::Failure;
use crate::inputs::{load_constraints, Appearance};
use crate::terminal::StageBars;
use anyhow::{anyhow, Context};
use clap::Args;
use serde::Deserialize;
use std::path::Path;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use uplift_appearance::Fallback;
use uplift_formats::honour::source_fits;
use uplift_formats::Extrapolate;
use uplift_model::base_grid::FitOptions;
use uplift_model::model::{
    FieldKind, FileForm, FitConfig, FullModelFigures, Model, OutsidePolicy, Scene, SourceFit,
};
use uplift_spectral::colour::Gamut;
use uplift_spectral::spectrum::N_SAMPLES;
use uplift_texture::{decode, distinct::distinct, Colours};

/// Options of `uplift fit`.
#[derive(Args)]
pub struct FitArgs {
    /// Where to write the model.
    #[arg(long)]
    out: PathBuf,
    /// Depth of the regular base grid (2^depth cells per axis).
    #[arg(long, default_value_t = 5)]
    depth: u32,
    /// RGB primaries of the cube: srgb, p3, rec2020, acescg or aces2065-1 (OCIO names such as
    /// lin_rec709 or ACEScg work too).
    #[arg(long, default_value = "srgb")]
    gamut: String,
    /// Vertex fitting threshold: Euclidean distance in linear RGB.
    #[arg(long, default_value_t = 1e-6)]
    threshold: f64,
    /// Built-in constraint sets (munsell, tcs, ces); repeatable.
    #[arg(long)]
    atlas: Vec<String>,
    /// Constraint files (CSV, ART text, CxF3, CGATS.17 as i1Profiler exports it, ArgyllCMS .ti3
    /// and .sp), told apart by content; repeatable.
    #[arg(long, num_args = 1..)]
    constraints: Vec<PathBuf>,
    /// Spectra short of 380–780 nm (but covering 400–700 nm): `nearest` extends them by repeating
    /// the nearest measured value (CIE 015), noted per file; `none` refuses them.
    #[arg(long, default_value = "nearest")]
    extrapolate: String,
    /// Appearance files (CSV `name,r,g,b,illuminant,L,a,b` or JSON): an RGB and its colours
    /// under other lights, each made the smoothest reflectance meeting them; repeatable.
    #[arg(long, num_args = 1..)]
    appearance: Vec<PathBuf>,
    /// Appearance targets outside their mismatch region: `fail` (name them and stop) or
    /// `nearest` (take the nearest reachable colour, recorded in the report).
    #[arg(long, default_value = "fail")]
    appearance_fallback: String,
    /// Of true metamers, keep these names (else the first in input order).
    #[arg(long)]
    prefer: Vec<String>,
    /// Support radius of each constraint (linear RGB, L∞ from its leaf): its family holds fully to
    /// half of it, then fades into the base; overlapping supports are shared.
    #[arg(long, default_value_t = 1.0 / 16.0)]
    influence: f64,
    /// How the constraint field is held: `cached` on a tree graded around each constraint (the
    /// fastest queries, about 57 kB a constraint when loaded), `direct` evaluated at each query
    /// (a few kB a constraint: for libraries of many thousands of swatches), or `auto` (direct
    /// above 4,000 constraints in a full model).
    #[arg(long, default_value = "auto")]
    field: String,
    /// Sufficient-coefficient threshold: worst ΔE76 over all shipped illuminants.
    #[arg(long, default_value_t = 0.05)]
    coefficient_threshold: f64,
    /// Largest coefficient count tried before storing exact samples.
    #[arg(long, default_value_t = 31)]
    coefficient_cap: usize,
    /// Fit for these textures only (scene model): their distinct colours set the modelled region.
    #[arg(long, num_args = 1..)]
    texture: Vec<PathBuf>,
    /// A scene file (JSON: `textures`, optional `atlases` and `constraints`, paths relative to it).
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Scene models: keep every given constraint, not only those the colours touch.
    #[arg(long)]
    all_constraints: bool,
    /// Scene models: answer outside the region with a sigmoid fit (`sigmoid`) or an error (`error`).
    #[arg(long, default_value = "sigmoid")]
    outside: String,
    /// Scene models: also fit the full model of the same constraints and record its figures.
    #[arg(long)]
    compare_full: bool,
    /// Fit an emission model (lights, HDR radiance) instead: over chromaticity, exact at the
    /// lamps of `--lamps` and the emission spectra of `--constraints` files (see docs/emission.md).
    #[arg(long)]
    emission: bool,
    /// With `--emission`: the built-in lamps to constrain by, `all` (A, D50, D65, F1–F12,
    /// F3.1–F3.15, the LED series), `none`, or names (`F11,LED-B3`).
    #[arg(long, default_value = "all")]
    lamps: String,
    /// Write the fit report as JSON here.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Store the vertex cache in the file too (162 bytes a vertex: 75 MB for Munsell), so each
    /// load copies it instead of building it (about a second): for models loaded often.
    #[arg(long)]
    with_cache: bool,
    /// No progress bars, and no line per skipped or rejected entry (the counts are still printed).
    #[arg(long, short)]
    quiet: bool,
}

/// Runs `uplift fit`.
pub fn run(a: FitArgs) -> Result<(), Failure> {
    let gamut = Gamut::parse(&a.gamut).ok_or_else(|| {
        Failure::input(anyhow!("unknown gamut {:?}: use {}", a.gamut, Gamut::NAMES))
    })?;
    let outside = match a.outside.as_str() {
        "sigmoid" => OutsidePolicy::Sigmoid,
        "error" => OutsidePolicy::Error,
        other => {
            return Err(Failure::input(anyhow!(
                "--outside {other:?}: use sigmoid or error"
            )))
        }
    };
    if a.emission {
        return fit_emission(&a, gamut);
    }
    let field = FieldKind::parse(&a.field).ok_or_else(|| {
        Failure::input(anyhow!("--field {:?}: use {}", a.field, FieldKind::NAMES))
    })?;
    let (mut atlases, mut files, mut textures) =
        (a.atlas.clone(), a.constraints.clone(), a.texture.clone());
    if let Some(path) = &a.scene {
        let scene = SceneFile::read(path)?;
        atlases.extend(scene.atlases);
        files.extend(scene.constraints);
        textures.extend(scene.textures);
    }
    let fallback = Fallback::parse(&a.appearance_fallback).ok_or_else(|| {
        Failure::input(anyhow!(
            "--appearance-fallback {:?}: use fail or nearest",
            a.appearance_fallback
        ))
    })?;
    let appearance = Appearance {
        files: a.appearance.clone(),
        gamut,
        fallback,
    };
    let extrapolate = Extrapolate::parse(&a.extrapolate).ok_or_else(|| {
        Failure::input(anyhow!(
            "--extrapolate {:?}: use {}",
            a.extrapolate,
            Extrapolate::NAMES
        ))
    })?;
    let loaded = load_constraints(&atlases, &files, extrapolate, Some(&appearance), a.quiet)?;
    let (constraints, reports) = (loaded.constraints, loaded.reports);
    let scene_colours = if textures.is_empty() {
        None
    } else {
        Some(gather_colours(&textures, gamut)?)
    };
    let config = FitConfig {
        gamut,
        base_depth: a.depth,
        fit: FitOptions {
            threshold: a.threshold,
            ..Default::default()
        },
        coefficient_threshold: a.coefficient_threshold,
        coefficient_cap: a.coefficient_cap,
        influence: a.influence,
        prefer: a.prefer,
        field,
        ..Default::default()
    };
    let bars = StageBars::new();
    let progress = |s, d, t| {
        if !a.quiet {
            bars.update(s, d, t)
        }
    };
    let model = match &scene_colours {
        None => Model::fit(&config, &constraints, &progress),
        Some((colours, texels8)) => {
            let scene = Scene {
                colours,
                texels8,
                keep_all_constraints: a.all_constraints,
                outside,
            };
            Model::fit_scene(&config, &constraints, &scene, &progress)
        }
    };
    bars.finish();
    let mut model = model.map_err(|e| match e {
        uplift_model::ModelError::Config(_) => Failure::input(e),
        other => Failure::from(other),
    })?;
    model.record_appearance(loaded.appearance);
    // Duplicates the readers merged belong in the model's own record.
    for r in &reports {
        for s in &r.skipped {
            if let Some(kept) = s
                .reason
                .strip_prefix("identical spectrum to ")
                .and_then(|k| k.strip_suffix("; merged"))
            {
                model
                    .report_mut()
                    .merged
                    .push((s.entry.clone(), kept.to_string()));
            }
        }
    }
    model.report_mut().sources = source_fits(&model, &constraints, &reports);
    if a.compare_full && model.data().report.scene.is_some() {
        let full = Model::fit(&config, &constraints, &|_, _, _| {})?;
        let figures = FullModelFigures {
            seconds: full.data().report.seconds,
            file_bytes: full.to_bytes()?.len(),
            nodes: full.tree().node_count(),
            cached_bytes: full.cache_bytes(),
            colours_differing: scene_colours
                .as_ref()
                .map_or(0, |(c, t)| differing_colours(&model, &full, c, t)),
        };
        if let Some(scene) = model.report_mut().scene.as_mut() {
            scene.full_model = Some(figures);
        }
    }
    let form = if a.with_cache {
        FileForm::WithCache
    } else {
        FileForm::Compact
    };
    let bytes = model
        .save_as(&a.out, form)
        .with_context(|| format!("cannot write {}", a.out.display()))?;
    let s = model.summary();
    let r = &s.report;
    eprintln!(
        "fitted {} base points ({} above threshold {:.1e}, worst {:.2e}) in {:.2} s; constraints: {} given, {} kept, {} merged, {} rejected, {} metamers, {} 8-bit collisions",
        r.base_vertices, r.base_failures, config.fit.threshold, r.base_worst_distance, r.seconds,
        r.constraints_given, r.constraints_kept, r.merged.len(), r.rejected.len(), r.metamers.len(), r.rounding_collisions.len()
    );
    if r.base_unreachable > 0 {
        eprintln!(
            "  {} base points lie outside what a reflectance in [0, 1] can reach in {} (farthest {:.3} outside): they are fitted to the nearest reachable colour",
            r.base_unreachable,
            config.gamut.name(),
            r.base_unreachable_worst
        );
    }
    for m in &r.metamers {
        eprintln!(
            "  true metamers: kept {}, dropped {} (rgb distance {:.2e})",
            m.kept, m.dropped, m.distance
        );
    }
    for c in &r.rounding_collisions {
        eprintln!(
            "  8-bit collision at {:?}: {} (honoured: {})",
            c.rgb8,
            c.names.join(", "),
            c.honoured
        );
    }
    for f in &r.sources {
        print_source_fit(f, a.quiet);
    }
    let tables = if a.with_cache {
        "in the file: loads read them"
    } else {
        "built for queries when loaded"
    };
    eprintln!(
        "{} field; tree: {} nodes, {} leaves, {} vertices; file {} bytes ({}), {} MB {tables}",
        model.field_kind().name(),
        s.nodes,
        s.leaves,
        s.vertices,
        bytes,
        a.out.display(),
        s.bytes.cached_spectra / 1_000_000
    );
    if let Some(sc) = &r.scene {
        eprintln!(
            "scene: {} distinct colours; {} of {} base cells modelled ({:.1}%), {} base vertices fitted, {} constraints touched; outside: {}",
            sc.colours, sc.modelled_cells, sc.total_cells, 100.0 * sc.modelled_cells as f64 / sc.total_cells as f64,
            sc.fitted_vertices, sc.constraints_touched, a.outside
        );
        if let Some(f) = &sc.full_model {
            eprintln!(
                "full model of the same constraints: {:.2} s, {} bytes, {} nodes (scene model: {:.2} s, {} bytes: {:.1}× faster, {:.1}× smaller)",
                f.seconds, f.file_bytes, f.nodes, r.seconds, bytes, f.seconds / r.seconds.max(1e-9), f.file_bytes as f64 / bytes as f64
            );
            if f.colours_differing == 0 {
                eprintln!("every scene colour's spectrum is the full model's, bit for bit");
            } else {
                eprintln!(
                    "warning: {} of {} scene colours' spectra differ from the full model's (a fault: please report it)",
                    f.colours_differing, sc.colours
                );
            }
        }
    }
    if let Some(path) = &a.report {
        let mut v = serde_json::to_value(&s)?;
        v["file_bytes"] = bytes.into();
        v["readers"] = serde_json::to_value(&reports)?;
        std::fs::write(path, serde_json::to_string_pretty(&v)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// `uplift fit --emission`: refuses the reflectance-only options, then fits the lamps.
fn fit_emission(a: &FitArgs, gamut: Gamut) -> Result<(), Failure> {
    let reflectance_only = [
        (!a.atlas.is_empty(), "--atlas"),
        (!a.appearance.is_empty(), "--appearance"),
        (!a.texture.is_empty(), "--texture"),
        (a.scene.is_some(), "--scene"),
    ];
    if let Some((_, flag)) = reflectance_only.iter().find(|(given, _)| *given) {
        return Err(Failure::input(anyhow!(
            "{flag} is for reflectance models; an emission model takes --lamps and --constraints (emission spectra)"
        )));
    }
    let extrapolate = Extrapolate::parse(&a.extrapolate).ok_or_else(|| {
        Failure::input(anyhow!(
            "--extrapolate {:?}: use {}",
            a.extrapolate,
            Extrapolate::NAMES
        ))
    })?;
    crate::cmd::emission::fit(&a.out, gamut, &a.lamps, &a.constraints, extrapolate)
}

/// One line per constraint source: kept, merged, rejected, skipped, the worst ΔE76 under FL11
/// of a kept entry, what was extended; then (unless `quiet`) each rejection and why.
fn print_source_fit(f: &SourceFit, quiet: bool) {
    let worst = f.worst_fl11.as_ref().map_or(String::new(), |(name, de)| {
        format!("; worst ΔE76 under FL11 {de:.4} ({name})")
    });
    let extended = match f.measured_nm {
        Some([first, last]) if f.extended > 0 => {
            format!(
                "; {} extended from {first}-{last} nm to 380-780 nm",
                f.extended
            )
        }
        _ => String::new(),
    };
    eprintln!(
        "  {}: {} entr{}: {} kept, {} merged, {} rejected, {} skipped{worst}{extended}",
        f.source,
        f.entries,
        if f.entries == 1 { "y" } else { "ies" },
        f.kept,
        f.merged,
        f.rejected.len(),
        f.skipped
    );
    if !quiet {
        for rej in &f.rejected {
            eprintln!("    rejected {}: {}", rej.name, rej.reason);
        }
    }
}

/// A scene file: the textures a shot uses and, optionally, its constraint sets.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    textures: Vec<PathBuf>,
    #[serde(default)]
    atlases: Vec<String>,
    #[serde(default)]
    constraints: Vec<PathBuf>,
}

impl SceneFile {
    /// Reads a scene file; relative paths are taken from its folder.
    fn read(path: &Path) -> Result<SceneFile, Failure> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read scene {}", path.display()))?;
        let mut scene: SceneFile = serde_json::from_str(&text)
            .with_context(|| format!("scene {} is not a valid scene file", path.display()))
            .map_err(Failure::input)?;
        let base = path.parent().unwrap_or(Path::new("."));
        for p in scene
            .textures
            .iter_mut()
            .chain(scene.constraints.iter_mut())
        {
            if p.is_relative() {
                *p = base.join(&*p);
            }
        }
        Ok(scene)
    }
}

/// A scene's colours: linear RGB (16-bit and float texels) and 8-bit sRGB texels.
type SceneColours = (Vec<[f64; 3]>, Vec<[u8; 3]>);

/// Distinct colours of the textures: linear RGB (16-bit and float) and 8-bit sRGB texels.
fn gather_colours(textures: &[PathBuf], gamut: Gamut) -> Result<SceneColours, Failure> {
    if gamut != Gamut::Srgb {
        return Err(Failure::input(anyhow!(
            "scene models read textures as sRGB primaries; use --gamut srgb"
        )));
    }
    let (mut linear, mut texels8) = (vec![], vec![]);
    let never = AtomicBool::new(false);
    for path in textures {
        let bytes = std::fs::read(path)
            .with_context(|| format!("cannot read texture {}", path.display()))?;
        let image = decode(&bytes, &path.display().to_string()).map_err(Failure::input)?;
        let palette = distinct(&image.rgb, &|_| {}, &never).map_err(|_| anyhow!("cancelled"))?;
        let enc = image.encoding;
        match &palette.colours {
            Colours::U8(v) if enc == uplift_spectral::colour::Encoding::Srgb => texels8.extend(v),
            colours => linear.extend((0..colours.len()).map(|i| colours.linear(i, enc).0)),
        }
    }
    texels8.sort_unstable();
    texels8.dedup();
    Ok((linear, texels8))
}

/// How many of the scene's colours (linear RGB, then 8-bit texels) the scene model answers with
/// a spectrum differing in any bit from the full model's.
fn differing_colours(
    scene: &Model,
    full: &Model,
    colours: &[[f64; 3]],
    texels8: &[[u8; 3]],
) -> usize {
    let (mut a, mut b) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
    let differ = |a: &[f32; N_SAMPLES], b: &[f32; N_SAMPLES]| {
        !a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
    };
    let mut n = 0;
    for c in colours {
        scene.uplift(*c, &mut a);
        full.uplift(*c, &mut b);
        n += differ(&a, &b) as usize;
    }
    for q in texels8 {
        scene.uplift_srgb8(*q, &mut a);
        full.uplift_srgb8(*q, &mut b);
        n += differ(&a, &b) as usize;
    }
    n
}

//! Which models to serve (files, a directory, or the embedded default), loading them, and what
//! the model endpoints say about them. Ids are file stems; no request ever names a path.

use crate::config::Config;
use crate::state::{Registry, Served};
use bytes::Bytes;
use formats::defaults::default_model;
use octree::model::Stage;
use octree::Model;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicU64;
use std::sync::{Arc, Mutex};
use std::time::Instant;
use utoipa::ToSchema;

/// Extension of model files.
pub const MODEL_EXTENSION: &str = "uplift";

/// Id of the embedded default model.
pub const DEFAULT_ID: &str = "default";

/// Why the models cannot be served.
#[derive(Debug, thiserror::Error)]
pub enum ModelSetupError {
    /// A path or directory is unusable.
    #[error("{0}")]
    Config(String),
    /// A model failed to load or fit.
    #[error("{0}")]
    Load(String),
}

/// What to load, decided before binding (fast, so bad paths fail at once).
#[derive(Clone, Debug)]
pub enum ModelPlan {
    /// Model files, with their ids, in the order given (the first is the default).
    Files(Vec<(String, PathBuf)>),
    /// The embedded default model, fitted into (or reused from) this cache directory.
    Default {
        /// Cache directory.
        cache_dir: PathBuf,
    },
}

/// Resolves `--model` and `--models-dir` into ids and paths, checking they exist and ids are unique.
pub fn plan(config: &Config) -> Result<ModelPlan, ModelSetupError> {
    let bad = ModelSetupError::Config;
    let mut files: Vec<PathBuf> = config.models.clone();
    if let Some(dir) = &config.models_dir {
        let entries = std::fs::read_dir(dir)
            .map_err(|e| bad(format!("--models-dir {}: {e}", dir.display())))?;
        let mut found: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file() && is_model_file(p))
            .collect();
        if found.is_empty() {
            return Err(bad(format!(
                "--models-dir {}: no *.{MODEL_EXTENSION} files",
                dir.display()
            )));
        }
        found.sort();
        files.extend(found);
    }
    if files.is_empty() {
        let cache_dir = config
            .cache_dir
            .clone()
            .unwrap_or_else(formats::defaults::cache_dir);
        return Ok(ModelPlan::Default { cache_dir });
    }
    let mut seen = HashSet::new();
    let mut out = Vec::with_capacity(files.len());
    for path in files {
        if !path.is_file() {
            return Err(bad(format!(
                "model file {} does not exist or is not a file",
                path.display()
            )));
        }
        let id = path
            .file_stem()
            .and_then(|s| s.to_str())
            .filter(|s| !s.is_empty())
            .ok_or_else(|| {
                bad(format!(
                    "model file {} has no UTF-8 file stem to use as its id",
                    path.display()
                ))
            })?
            .to_string();
        if !seen.insert(id.clone()) {
            return Err(bad(format!(
                "two model files have the id {id:?} (ids are file stems); rename one"
            )));
        }
        out.push((id, path));
    }
    Ok(ModelPlan::Files(out))
}

/// Logs fitting progress at most once per stage and tenth.
fn progress_logger() -> impl Fn(Stage, usize, usize) + Sync {
    let last: Mutex<Option<(String, usize)>> = Mutex::new(None);
    move |stage, done, total| {
        let tenth = (done * 10).checked_div(total).unwrap_or(10);
        let name = format!("{stage:?}");
        let mut last = last.lock().unwrap_or_else(|e| e.into_inner());
        if last
            .as_ref()
            .is_some_and(|(s, t)| *s == name && *t == tenth)
        {
            return;
        }
        *last = Some((name.clone(), tenth));
        tracing::info!(stage = %name, done, total, "fitting the default model");
    }
}

/// Loads (or fits) every planned model and builds the registry. Blocking; run off the reactor.
pub fn load(plan: &ModelPlan) -> Result<Registry, ModelSetupError> {
    let mut served = Vec::new();
    match plan {
        ModelPlan::Files(files) => {
            for (i, (id, path)) in files.iter().enumerate() {
                let start = Instant::now();
                let model = Model::load(path)
                    .map_err(|e| ModelSetupError::Load(format!("model {id:?}: {e}")))?;
                let file = path.file_name().map(|f| f.to_string_lossy().into_owned());
                tracing::info!(model = %id, file = ?file, ms = start.elapsed().as_millis() as u64, "model loaded");
                served.push(make_served(id.clone(), model, i == 0, file));
            }
        }
        ModelPlan::Default { cache_dir } => {
            let start = Instant::now();
            tracing::info!(cache_dir = %cache_dir.display(), "loading the default model (fitting it on first start)");
            let logger = progress_logger();
            let (model, path, fitted) = default_model(cache_dir, &logger)
                .map_err(|e| ModelSetupError::Load(format!("default model: {e}")))?;
            tracing::info!(
                model = DEFAULT_ID,
                path = %path.display(),
                fitted,
                ms = start.elapsed().as_millis() as u64,
                "{}",
                if fitted { "default model fitted and cached" } else { "default model reused from cache" }
            );
            let file = path.file_name().map(|f| f.to_string_lossy().into_owned());
            served.push(make_served(DEFAULT_ID.to_string(), model, true, file));
        }
    }
    let infos: Vec<&ModelInfo> = served.iter().map(|s| &s.info).collect();
    let list = serde_json::to_vec(&ModelList {
        models: infos.into_iter().cloned().collect(),
    })
    .map_err(|e| ModelSetupError::Load(format!("cannot describe the models: {e}")))?;
    let models: Vec<Arc<Served>> = served.into_iter().map(Arc::new).collect();
    Registry::new(models, Bytes::from(list))
        .ok_or_else(|| ModelSetupError::Load("no models to serve".into()))
}

/// Wraps a loaded model with its precomputed descriptions.
pub fn make_served(id: String, model: Model, is_default: bool, file: Option<String>) -> Served {
    let info = ModelInfo::new(&id, &model, is_default, file);
    let names: Vec<String> = model.constraints().iter().map(|c| c.name.clone()).collect();
    let detail = ModelDetail {
        info: info.clone(),
        constraint_names: names.clone(),
    };
    let detail_json = Bytes::from(serde_json::to_vec(&detail).unwrap_or_default());
    let json_str = |s: &str| serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into());
    Served {
        id_json: json_str(&id),
        constraint_json: names.iter().map(|n| json_str(n)).collect(),
        id,
        model,
        info,
        detail_json,
        colours: AtomicU64::new(0),
        requests: AtomicU64::new(0),
    }
}

/// Sizes of a model by kind, bytes.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct ModelBytes {
    /// Base grid coefficients (f64).
    pub base_coefficients: usize,
    /// Constraint moments or samples.
    pub constraint_spectra: usize,
    /// Tree topology.
    pub tree_shape: usize,
    /// Vertex spectra cached in memory (16-bit fixed point, 81 per vertex).
    pub cached_spectra: usize,
}

/// What `GET /v1/models` says about each model.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct ModelInfo {
    /// Model id, used in URLs.
    pub id: String,
    /// True for the model the id `default` names.
    pub default: bool,
    /// File name the model was loaded from (no directory).
    pub file: Option<String>,
    /// Model file format version.
    pub format_version: u32,
    /// RGB primaries of the cube (`srgb`, `p3`, `rec2020`).
    pub gamut: String,
    /// Cells per axis of the regular base grid.
    pub base_cells: u32,
    /// Constraints honoured.
    pub constraints: usize,
    /// Tree nodes.
    pub nodes: usize,
    /// Tree leaves.
    pub leaves: usize,
    /// Vertices (one cached spectrum each).
    pub vertices: usize,
    /// Leaves per depth.
    pub depth_histogram: Vec<usize>,
    /// Sizes by kind.
    pub bytes: ModelBytes,
    /// Fit settings, as stored in the model.
    #[schema(value_type = Object)]
    pub config: serde_json::Value,
    /// Fit report: base fit quality, constraints kept and rejected, metamers, timings.
    #[schema(value_type = Object)]
    pub report: serde_json::Value,
}

impl ModelInfo {
    /// Describes `model` from its summary.
    pub fn new(id: &str, model: &Model, is_default: bool, file: Option<String>) -> ModelInfo {
        let s = model.summary();
        ModelInfo {
            id: id.to_string(),
            default: is_default,
            file,
            format_version: s.format_version,
            gamut: s.gamut.name().to_string(),
            base_cells: s.base_cells,
            constraints: s.constraints,
            nodes: s.nodes,
            leaves: s.leaves,
            vertices: s.vertices,
            depth_histogram: s.depth_histogram,
            bytes: ModelBytes {
                base_coefficients: s.bytes.base_coefficients,
                constraint_spectra: s.bytes.constraint_spectra,
                tree_shape: s.bytes.tree_shape,
                cached_spectra: s.bytes.cached_spectra,
            },
            config: serde_json::to_value(&s.config).unwrap_or_default(),
            report: serde_json::to_value(&s.report).unwrap_or_default(),
        }
    }
}

/// `GET /v1/models`.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct ModelList {
    /// Every model served, the default first.
    pub models: Vec<ModelInfo>,
}

/// `GET /v1/models/{id}`: the listing entry plus the constraints' names (index = constraint).
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct ModelDetail {
    /// The listing entry.
    #[serde(flatten)]
    pub info: ModelInfo,
    /// Names of the constraints, as `constraints` in uplift responses gives them.
    pub constraint_names: Vec<String>,
}

/// True when `p` looks like a model file by its extension.
pub fn is_model_file(p: &Path) -> bool {
    p.extension().is_some_and(|x| x == MODEL_EXTENSION)
}

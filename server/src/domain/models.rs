//! The model registry: which models to serve (files, a directory, or the embedded default),
//! loading them in the background, what the model endpoints say about them, and the
//! [`ModelSource`] handle through which handlers and jobs find a model. Ids are file stems; no
//! request ever names a path.

use bytes::Bytes;
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;
use uplift_api::{ModelBytes, ModelDetail, ModelInfo, ModelList};
use uplift_durable::cache::load_or_make;
use uplift_formats::defaults::{default_model_file_name, fit_default_model, save_default_model};
use uplift_model::model::Stage;
use uplift_model::Model;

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

/// Which models to serve, as the flags give them (`--model`, `--models-dir`, `--cache-dir`).
#[derive(Clone, Debug, Default)]
pub struct ModelOptions {
    /// Model files, in order (the first is the default).
    pub files: Vec<PathBuf>,
    /// A directory whose every `*.uplift` file is served.
    pub dir: Option<PathBuf>,
    /// Where the default model is fitted and cached when no model is given.
    pub cache_dir: Option<PathBuf>,
}

/// Resolves `--model` and `--models-dir` into ids and paths, checking they exist and ids are unique.
pub fn plan(options: &ModelOptions) -> Result<ModelPlan, ModelSetupError> {
    let bad = ModelSetupError::Config;
    let mut files: Vec<PathBuf> = options.files.clone();
    if let Some(dir) = &options.dir {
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
        let cache_dir = options
            .cache_dir
            .clone()
            .unwrap_or_else(uplift_durable::cache::cache_dir);
        return Ok(ModelPlan::Default { cache_dir });
    }
    Ok(ModelPlan::Files(ids_by_stem(
        &files,
        "model file",
        "model files",
    )?))
}

/// Each of `files` with its id, the file stem: checked to exist, to have a UTF-8 stem, and the
/// ids to be unique. `one` and `many` name the files in errors ("model file", "model files").
pub fn ids_by_stem<P: AsRef<std::path::Path>>(
    files: &[P],
    one: &str,
    many: &str,
) -> Result<Vec<(String, PathBuf)>, ModelSetupError> {
    let bad = ModelSetupError::Config;
    let mut seen = HashSet::new();
    let mut out = Vec::with_capacity(files.len());
    for path in files.iter().map(|p| p.as_ref()) {
        if !path.is_file() {
            return Err(bad(format!(
                "{one} {} does not exist or is not a file",
                path.display()
            )));
        }
        let id = path
            .file_stem()
            .and_then(|s| s.to_str())
            .filter(|s| !s.is_empty())
            .ok_or_else(|| {
                bad(format!(
                    "{one} {} has no UTF-8 file stem to use as its id",
                    path.display()
                ))
            })?
            .to_string();
        if !seen.insert(id.clone()) {
            return Err(bad(format!(
                "two {many} have the id {id:?} (ids are file stems); rename one"
            )));
        }
        out.push((id, path.to_path_buf()));
    }
    Ok(out)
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
                tracing::info!(model = %id, file = ?file, ms = start.elapsed().as_millis() as u64, tables_from_file = model.cache_from_file(), "model loaded");
                served.push(make_served(id.clone(), model, i == 0, file));
            }
        }
        ModelPlan::Default { cache_dir } => {
            let start = Instant::now();
            tracing::info!(cache_dir = %cache_dir.display(), "loading the default model (fitting it on first start)");
            let logger = progress_logger();
            let (model, path, fitted) = load_or_make(
                cache_dir,
                &default_model_file_name(),
                |p| Model::load(p).ok(),
                || fit_default_model(&logger),
                save_default_model,
            )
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
    let models: Vec<Arc<ServedModel>> = served.into_iter().map(Arc::new).collect();
    Registry::new(models, Bytes::from(list))
        .ok_or_else(|| ModelSetupError::Load("no models to serve".into()))
}

/// Wraps a loaded model with its precomputed descriptions.
pub fn make_served(
    id: String,
    model: Model,
    is_default: bool,
    file: Option<String>,
) -> ServedModel {
    let info = model_info(&id, &model, is_default, file);
    let names: Vec<String> = model.constraints().iter().map(|c| c.name.clone()).collect();
    let detail = ModelDetail {
        info: info.clone(),
        constraint_names: names.clone(),
        constraint_rgb: model.constraints().iter().map(|c| c.rgb).collect(),
    };
    let detail_json = Bytes::from(serde_json::to_vec(&detail).unwrap_or_default());
    let json_str = |s: &str| serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into());
    ServedModel {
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

/// Describes `model` from its summary, as the listing shows it.
pub fn model_info(id: &str, model: &Model, is_default: bool, file: Option<String>) -> ModelInfo {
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

/// One served model with what its endpoints return, precomputed.
pub struct ServedModel {
    /// Model id (file stem, or `default`).
    pub id: String,
    /// The model.
    pub model: Model,
    /// Summary for the listing.
    pub info: ModelInfo,
    /// `GET /v1/models/{id}` body.
    pub detail_json: Bytes,
    /// The id as a JSON string (quoted, escaped).
    pub id_json: String,
    /// Each constraint's name as a JSON string (quoted, escaped).
    pub constraint_json: Vec<String>,
    /// Colours uplifted.
    pub colours: AtomicU64,
    /// Uplift requests answered.
    pub requests: AtomicU64,
}

impl ServedModel {
    /// Counts one answered request of `n` colours.
    pub fn count(&self, n: usize) {
        self.colours.fetch_add(n as u64, Ordering::Relaxed);
        self.requests.fetch_add(1, Ordering::Relaxed);
    }
}

/// Every served model, by id; `default` names the default model unless a file is called so.
pub struct Registry {
    /// Models in the order given.
    pub models: Vec<Arc<ServedModel>>,
    by_id: HashMap<String, Arc<ServedModel>>,
    default: Arc<ServedModel>,
    /// `GET /v1/models` body.
    pub list_json: Bytes,
}

impl Registry {
    /// Builds the registry; the first model is the default. Ids must be unique and non-empty.
    pub fn new(models: Vec<Arc<ServedModel>>, list_json: Bytes) -> Option<Registry> {
        let default = models.first()?.clone();
        let by_id = models.iter().map(|m| (m.id.clone(), m.clone())).collect();
        Some(Registry {
            models,
            by_id,
            default,
            list_json,
        })
    }

    /// The model with this id (`default` is the default model unless one is named so).
    pub fn get(&self, id: &str) -> Option<&Arc<ServedModel>> {
        self.by_id.get(id).or(if id == DEFAULT_ID {
            Some(&self.default)
        } else {
            None
        })
    }

    /// The error for an unknown id, listing the known ones.
    pub fn unknown(&self, id: &str) -> ModelError {
        let mut known: Vec<String> = self.models.iter().map(|m| m.id.clone()).collect();
        if !self.by_id.contains_key(DEFAULT_ID) {
            known.push(DEFAULT_ID.into());
        }
        ModelError::Unknown {
            id: id.chars().take(80).collect(),
            known,
        }
    }
}

/// Why a model cannot be had.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ModelError {
    /// The models are still loading.
    #[error("the models are still loading; retry shortly")]
    NotReady,
    /// No model has this id.
    #[error("no model {id:?}; known: {}", known.join(", "))]
    Unknown {
        /// The id asked for (at most 80 characters).
        id: String,
        /// The ids that exist.
        known: Vec<String>,
    },
    /// No emission model has this id.
    #[error("no emission model {id:?}; known: {}", if known.is_empty() { "none (start the server with --emission-model FILE)".to_string() } else { known.join(", ") })]
    UnknownLight {
        /// The id asked for (at most 80 characters).
        id: String,
        /// The ids that exist.
        known: Vec<String>,
    },
}

/// Where handlers and jobs get models: empty until the background loader installs the registry.
#[derive(Default)]
pub struct ModelSource {
    registry: OnceLock<Arc<Registry>>,
}

impl ModelSource {
    /// Installs the loaded models; they are available from now on.
    pub fn install(&self, registry: Registry) {
        let _ = self.registry.set(Arc::new(registry));
    }

    /// The models, or [`ModelError::NotReady`] while they load.
    pub fn registry(&self) -> Result<&Arc<Registry>, ModelError> {
        self.registry.get().ok_or(ModelError::NotReady)
    }

    /// True once the models are loaded.
    pub fn is_loaded(&self) -> bool {
        self.registry.get().is_some()
    }

    /// The model with this id.
    pub fn get(&self, id: &str) -> Result<Arc<ServedModel>, ModelError> {
        let reg = self.registry()?;
        reg.get(id).cloned().ok_or_else(|| reg.unknown(id))
    }

    /// Request counters of every model, for the metrics (empty while loading).
    pub fn usage(&self) -> Vec<(Arc<ServedModel>, u64, u64)> {
        self.registry
            .get()
            .map(|r| {
                r.models
                    .iter()
                    .map(|m| {
                        (
                            m.clone(),
                            m.colours.load(Ordering::Relaxed),
                            m.requests.load(Ordering::Relaxed),
                        )
                    })
                    .collect()
            })
            .unwrap_or_default()
    }
}

/// True when `p` looks like a model file by its extension.
pub fn is_model_file(p: &Path) -> bool {
    p.extension().is_some_and(|x| x == MODEL_EXTENSION)
}

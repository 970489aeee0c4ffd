//! `uplift remote …`: the service through the typed client ([`uplift_client::Client`]).

use crate::failure::Failure;
use crate::terminal::say;
use anyhow::anyhow;
use bytes::Bytes;
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;
use uplift_client::{Client, Error, JobOptions, JobState, JobStatus, RgbForm};

/// `uplift remote`: talk to an `uplift-server`.
#[derive(Args)]
pub struct RemoteArgs {
    /// Server URL (`http://host:port`).
    #[arg(long, env = "UPLIFT_URL", default_value = "http://127.0.0.1:8080")]
    url: String,
    /// Bearer token, when the server requires one.
    #[arg(long, env = "UPLIFT_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// Seconds to wait for each answer.
    #[arg(long, default_value_t = 30)]
    timeout: u64,
    /// No progress bars.
    #[arg(long, short)]
    quiet: bool,
    #[command(subcommand)]
    command: RemoteCommand,
}

#[derive(Subcommand)]
enum RemoteCommand {
    /// List the models served (JSON).
    Models,
    /// Uplift colours given as `r g b` triples; prints CSV `r,g,b,constraint,<one column per nm>`.
    Query {
        /// Model id.
        #[arg(long, default_value = "default")]
        model: String,
        /// `srgb`, `linear` or `srgb8`.
        #[arg(long, default_value = "srgb")]
        encoding: String,
        /// Values, three per colour.
        #[arg(required = true, num_args = 3.., allow_negative_numbers = true)]
        rgb: Vec<f64>,
    },
    /// Batch texture jobs.
    Texture {
        #[command(subcommand)]
        command: TextureCommand,
    },
}

#[derive(Subcommand)]
enum TextureCommand {
    /// Upload a texture as a job; prints the job id (or, with --wait, waits and downloads).
    Submit(SubmitArgs),
    /// A job's status (JSON).
    Status {
        /// Job id.
        id: String,
    },
    /// Wait for a job with a progress bar; with --out, download its artifacts.
    Wait {
        /// Job id.
        id: String,
        /// Download every artifact into this directory.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Download artifacts of a finished job (all when no name is given).
    Download {
        /// Job id.
        id: String,
        /// Artifact names.
        names: Vec<String>,
        /// Directory to write into.
        #[arg(long, default_value = ".")]
        out: PathBuf,
    },
    /// Cancel a queued or running job.
    Cancel {
        /// Job id.
        id: String,
    },
    /// Delete a job: cancels a queued or running one; removes a finished one and its
    /// artifacts from the server.
    Delete {
        /// Job id.
        id: String,
    },
    /// List jobs (JSON), newest first.
    List {
        /// Page, from 1.
        #[arg(long, default_value_t = 1)]
        page: u64,
        /// Jobs per page.
        #[arg(long, default_value_t = 20)]
        per_page: u64,
    },
}

#[derive(Args)]
struct SubmitArgs {
    /// The texture file (PNG, TIFF, JPEG, OpenEXR).
    input: PathBuf,
    /// Model id.
    #[arg(long)]
    model: Option<String>,
    /// Input encoding: `srgb` or `linear` (default by format).
    #[arg(long)]
    encoding: Option<String>,
    /// Outputs, comma-separated: exr, previews, heatmap.
    #[arg(long, value_delimiter = ',')]
    outputs: Vec<String>,
    /// Bands as `start:end:step` nm.
    #[arg(long)]
    wavelengths: Option<String>,
    /// f32 channels instead of f16.
    #[arg(long)]
    float: bool,
    /// Preview illuminants, comma-separated.
    #[arg(long, value_delimiter = ',')]
    previews: Vec<String>,
    /// Heat-map illuminant.
    #[arg(long)]
    heatmap: Option<String>,
    /// Spectral EXR compression: piz, zip, zips, rle or none (default as `uplift texture`).
    #[arg(long)]
    compression: Option<String>,
    /// A tiled spectral EXR (64² tiles) with mip levels.
    #[arg(long)]
    tiled: bool,
    /// Wait for the job (progress bar) and print its final status.
    #[arg(long)]
    wait: bool,
    /// With --wait: download the artifacts into this directory.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn failure(e: Error) -> Failure {
    match &e {
        Error::Problem(p) if (400..500).contains(&p.status) => Failure::input(anyhow!(e)),
        Error::Url(_) => Failure::input(anyhow!(e)),
        _ => Failure::from(anyhow!(e)),
    }
}

fn bar_style(template: &str) -> ProgressStyle {
    ProgressStyle::with_template(template)
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ")
}

/// Runs `uplift remote …`.
pub fn run(args: RemoteArgs) -> Result<(), Failure> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    rt.block_on(run_async(args))
}

async fn run_async(args: RemoteArgs) -> Result<(), Failure> {
    let mut c = Client::new(&args.url, args.token.clone()).map_err(failure)?;
    c.timeout = Duration::from_secs(args.timeout.max(1));
    let quiet = args.quiet;
    match args.command {
        RemoteCommand::Models => {
            let m = c.models().await.map_err(failure)?;
            say(&serde_json::to_string_pretty(&m)?)
        }
        RemoteCommand::Query {
            model,
            encoding,
            rgb,
        } => {
            if rgb.len() % 3 != 0 {
                return Err(Failure::input(anyhow!(
                    "give r g b values in threes; got {}",
                    rgb.len()
                )));
            }
            let enc: RgbForm = encoding.parse().map_err(|_| {
                Failure::input(anyhow!(
                    "--encoding {encoding:?}: use srgb, linear or srgb8"
                ))
            })?;
            let colours: Vec<[f64; 3]> = rgb.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
            let r = c
                .uplift(&model, &colours, enc, None)
                .await
                .map_err(failure)?;
            let mut out = String::from("r,g,b,constraint");
            for w in &r.wavelengths {
                out.push_str(&format!(",{w}"));
            }
            for (i, col) in colours.iter().enumerate() {
                out.push_str(&format!(
                    "\n{},{},{},{}",
                    col[0],
                    col[1],
                    col[2],
                    r.constraints.get(i).cloned().flatten().unwrap_or_default()
                ));
                for v in r.spectra.get(i).map(|s| s.as_slice()).unwrap_or(&[]) {
                    out.push_str(&format!(",{v}"));
                }
            }
            say(&out)
        }
        RemoteCommand::Texture { command } => texture(&c, command, quiet).await,
    }
}

async fn texture(c: &Client, command: TextureCommand, quiet: bool) -> Result<(), Failure> {
    match command {
        TextureCommand::Submit(a) => {
            let bytes = std::fs::read(&a.input)
                .map_err(|e| Failure::input(anyhow!("cannot read {}: {e}", a.input.display())))?;
            let opts = JobOptions {
                model: a.model.clone(),
                encoding: a.encoding.clone(),
                outputs: a.outputs.clone(),
                wavelengths: a.wavelengths.clone(),
                half: a.float.then_some(false),
                previews: a.previews.clone(),
                heatmap: a.heatmap.clone(),
                compression: a.compression.clone(),
                tiled: a.tiled,
                name: a
                    .input
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned()),
            };
            let bar = if quiet {
                ProgressBar::hidden()
            } else {
                ProgressBar::new(bytes.len() as u64)
            };
            bar.set_style(bar_style(
                "upload [{bar:40}] {bytes}/{total_bytes} {bytes_per_sec}",
            ));
            let b = bar.clone();
            let progress: uplift_client::UploadProgress = Arc::new(move |sent, total| {
                b.set_length(total);
                b.set_position(sent);
            });
            let s = c
                .submit_job(Bytes::from(bytes), &opts, Some(progress))
                .await
                .map_err(failure)?;
            bar.finish_and_clear();
            if !a.wait {
                return say(&s.id);
            }
            eprintln!("uplift: job {} queued", s.id);
            wait(c, &s.id, a.out.as_deref(), quiet).await
        }
        TextureCommand::Status { id } => {
            let s = c.job(&id).await.map_err(failure)?;
            say(&serde_json::to_string_pretty(&s)?)
        }
        TextureCommand::Wait { id, out } => wait(c, &id, out.as_deref(), quiet).await,
        TextureCommand::Download { id, names, out } => {
            let s = c.job(&id).await.map_err(failure)?;
            download(c, &s, &names, &out).await
        }
        TextureCommand::Cancel { id } => {
            let s = c.cancel_job(&id).await.map_err(failure)?;
            say(&serde_json::to_string_pretty(&s)?)
        }
        TextureCommand::Delete { id } => match c.delete_job(&id).await.map_err(failure)? {
            uplift_client::Deleted::Cancelled(s) => say(&serde_json::to_string_pretty(&s)?),
            uplift_client::Deleted::Removed => say(&format!("removed {id}")),
        },
        TextureCommand::List { page, per_page } => {
            let l = c.jobs(page, per_page).await.map_err(failure)?;
            say(&serde_json::to_string_pretty(&l)?)
        }
    }
}

async fn wait(c: &Client, id: &str, out: Option<&Path>, quiet: bool) -> Result<(), Failure> {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(1000)
    };
    bar.set_style(bar_style(
        "{prefix:>9} [{bar:40}] {percent:>3}% {elapsed_precise} {msg}",
    ));
    let b = bar.clone();
    let mut on = move |s: &JobStatus| {
        b.set_prefix(match s.state {
            JobState::Queued => "queued".to_string(),
            _ => s
                .stage
                .clone()
                .unwrap_or_else(|| format!("{:?}", s.state).to_lowercase()),
        });
        // Never backwards: polls may reach replicas whose figures are a heartbeat older.
        let at = (s.progress.clamp(0.0, 1.0) * 1000.0) as u64;
        b.set_position(at.max(b.position()));
        b.set_message(match (s.stage_fraction, s.eta_s) {
            (Some(f), Some(eta)) => format!("stage {:.0}%, about {eta:.0} s left", f * 100.0),
            (Some(f), None) => format!("stage {:.0}%", f * 100.0),
            _ => String::new(),
        });
    };
    let s = c
        .wait_job(id, Duration::from_millis(200), &mut on)
        .await
        .map_err(failure)?;
    bar.finish_and_clear();
    match s.state {
        JobState::Done => {
            if let Some(dir) = out {
                let bytes: u64 = s.artifacts.iter().map(|a| a.bytes).sum();
                eprintln!(
                    "uplift: job {id} done; downloading {} artifacts ({:.1} MB)",
                    s.artifacts.len(),
                    bytes as f64 / 1e6
                );
                download(c, &s, &[], dir).await?;
            }
            say(&serde_json::to_string_pretty(&s)?)
        }
        JobState::Failed => Err(Failure::from(anyhow!(
            "job {id} failed: {}",
            s.error.as_deref().unwrap_or("no message")
        ))),
        _ => Err(Failure::from(anyhow!("job {id} was cancelled"))),
    }
}

async fn download(c: &Client, s: &JobStatus, names: &[String], dir: &Path) -> Result<(), Failure> {
    if s.state != JobState::Done {
        return Err(Failure::input(anyhow!(
            "job {} is {:?}; nothing to download",
            s.id,
            s.state
        )));
    }
    for n in names {
        if !s.artifacts.iter().any(|a| &a.name == n) {
            return Err(Failure::input(anyhow!(
                "job {} has no artifact {n:?}",
                s.id
            )));
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| anyhow!("cannot create {}: {e}", dir.display()))?;
    // All at once (the previews beside the spectral EXR); the first failure cancels the rest,
    // and a cancelled download leaves nothing behind.
    let mut downloads = tokio::task::JoinSet::new();
    for a in &s.artifacts {
        if !names.is_empty() && !names.contains(&a.name) {
            continue;
        }
        // Artifact names come from the server: keep only a plain file name.
        let Some(file) = Path::new(&a.name).file_name() else {
            continue;
        };
        let (c, id, name, dest) = (c.clone(), s.id.clone(), a.name.clone(), dir.join(file));
        downloads.spawn(async move {
            let n = c.download_artifact(&id, &name, &dest).await?;
            Ok::<_, uplift_client::Error>((dest, n))
        });
    }
    while let Some(done) = downloads.join_next().await {
        let (dest, n) = done
            .map_err(|e| Failure::from(anyhow!("download task: {e}")))?
            .map_err(failure)?;
        eprintln!("uplift: wrote {} ({n} bytes)", dest.display());
    }
    Ok(())
}

//! `uplift`: fit, query, evaluate and inspect constrained spectral uplift models, locally or
//! through the service.
//!
//! - `cmd`: the subcommands, `cmd::fit`, `cmd::query`, `cmd::eval`, `cmd::texture`,
//!   `cmd::inspect`, `cmd::mismatch` (local) and `cmd::remote` (the service, through the typed `client`);
//! - `inputs`: loading models (or the embedded default) and constraint sets;
//! - `plot`: the pictures commands draw (the mismatch region);
//! - `terminal`: lines on standard output, progress bars on standard error;
//! - `failure`: [`Failure`](failure::Failure), an error with its exit code;
//! - this file: the command line.
//!
//! Exit codes: 0 success, 1 failure (I/O, model), 2 bad input (usage, malformed data).

mod cmd;
mod failure;
mod inputs;
mod plot;
mod terminal;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "uplift",
    version,
    about = "Constrained spectral uplifting: RGB → reflectance spectra that honour measured atlases."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Fit a model: the regular base, then the constraints (atlases and files), and save it.
    Fit(cmd::fit::FitArgs),
    /// Uplift `r g b` lines from standard input to CSV spectra on standard output.
    Query(cmd::query::QueryArgs),
    /// Measure a model: D65 round trip, bounds, continuity, constraint reproduction.
    Eval(cmd::eval::EvalArgs),
    /// Uplift textures to spectral OpenEXR plus re-lit previews (and a ΔE2000 heat map), locally.
    Texture(cmd::texture::TextureArgs),
    /// Talk to an `uplift-server`: models, queries, batch texture jobs (UPLIFT_URL, UPLIFT_TOKEN).
    Remote(cmd::remote::RemoteArgs),
    /// The metamer mismatch region of a colour under another light, and where the answers lie.
    Mismatch(cmd::mismatch::MismatchArgs),
    /// Print a model's parameters, counts and sizes as JSON.
    Inspect {
        /// Model file.
        model: PathBuf,
    },
}

fn main() -> ExitCode {
    // A fit frees hundreds of MB in blocks of 1–32 MiB: give them back to the system.
    uplift_model::model::memory::return_large_frees();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Fit(a) => cmd::fit::run(a),
        Command::Query(a) => cmd::query::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Texture(a) => cmd::texture::run(a),
        Command::Remote(a) => cmd::remote::run(a),
        Command::Mismatch(a) => cmd::mismatch::run(a),
        Command::Inspect { model } => cmd::inspect::run(&model),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) if is_broken_pipe(&f.error) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("uplift: error: {:#}", f.error);
            ExitCode::from(f.code)
        }
    }
}

/// A closed downstream pipe (`uplift query … | head`) ends the run quietly.
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

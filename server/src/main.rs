//! `uplift-server`: the uplift HTTP service (see the `server` library for the design).

use uplift_server::Config;

/// mimalloc returns freed memory to the system: after a peak of connections or uploads the
/// server shrinks back, where glibc's arenas kept the peak (README, "Reliability").
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    let config = Config::from_env_and_args();
    uplift_server::init_logging(config.log_json);
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("uplift-http")
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            eprintln!("uplift-server: cannot start the async runtime: {e}");
            return std::process::ExitCode::from(1);
        }
    };
    let result: anyhow::Result<()> = runtime
        .block_on(uplift_server::run(config))
        .map_err(anyhow::Error::from);
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!(error = %e, "uplift-server stopped");
            eprintln!("uplift-server: {e:#}");
            let code = match e.downcast_ref::<uplift_server::ServeError>() {
                Some(uplift_server::ServeError::Config(_))
                | Some(uplift_server::ServeError::Models(
                    uplift_server::ModelSetupError::Config(_),
                )) => 2,
                _ => 1,
            };
            std::process::ExitCode::from(code)
        }
    }
}

//! The accept loop: HTTP/1.1 connections served by hyper with a cap on open connections
//! (`--max-connections`; past it new connections wait in the listen backlog), a header-read
//! timeout (`--header-read-timeout-ms`: slowloris and silent new connections are closed) and an
//! idle keep-alive timeout (`--keep-alive-timeout-ms`), and graceful shutdown (idle connections
//! close at once, in-flight requests finish).

mod own_answers;
mod stream;

use axum::body::Body;
use axum::extract::Request;
use axum::Router;
use http_body_util::BodyExt;
use hyper::body::Incoming;
use hyper_util::rt::TokioIo;
use std::convert::Infallible;
use std::future::Future;
use std::io;
use std::sync::Arc;
use std::time::Duration;
use stream::{lock, new_activity, Activity, InFlight, Shared, Watched};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{watch, Semaphore};
use tokio::time::Instant;
use tower::ServiceExt;

/// Connection limits, from the configuration.
#[derive(Clone, Copy, Debug)]
pub struct ConnLimits {
    /// Most connections open at once.
    pub max_connections: usize,
    /// How long a request head may take to arrive, from the first byte of it (or from accept
    /// on a new connection).
    pub header_read_timeout: Duration,
    /// How long a kept-alive connection may sit idle between requests; zero turns keep-alive off.
    pub keep_alive_timeout: Duration,
}

/// When the connection should be closed if nothing changes, or `None` while a request is in
/// flight (its own limits apply then).
fn deadline(a: &Activity, limits: &ConnLimits) -> Option<Instant> {
    if a.in_flight > 0 {
        None
    } else if let Some(t) = a.head_started {
        Some(t + limits.header_read_timeout)
    } else if a.served == 0 {
        Some(a.idle_since + limits.header_read_timeout)
    } else {
        Some(a.idle_since + limits.keep_alive_timeout)
    }
}

/// Resolves once the connection has overstayed its header-read or idle timeout.
async fn watchdog(activity: Shared, limits: ConnLimits) {
    let recheck = limits
        .header_read_timeout
        .min(Duration::from_secs(1))
        .max(Duration::from_millis(10));
    loop {
        let now = Instant::now();
        let due = deadline(&lock(&activity), &limits);
        match due {
            Some(t) if t <= now => return,
            Some(t) => tokio::time::sleep_until(t.min(now + recheck)).await,
            None => tokio::time::sleep(recheck).await,
        }
    }
}

/// The address of the client a request came from (its connection's peer), in the request's
/// extensions for the handlers that share something out per client.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ClientAddr(pub std::net::IpAddr);

/// Serves one connection until it ends, times out, or (after `shutdown`) finishes its request.
async fn connection(
    peer: std::net::SocketAddr,
    stream: TcpStream,
    app: Router,
    limits: ConnLimits,
    mut shutdown: watch::Receiver<bool>,
) {
    let activity = new_activity();
    let _ = stream.set_nodelay(true);
    let io = TokioIo::new(Watched::new(stream, activity.clone()));
    let a = activity.clone();
    let service = hyper::service::service_fn(move |mut req: Request<Incoming>| {
        req.extensions_mut().insert(ClientAddr(peer.ip()));
        let guard = InFlight::begin(&a);
        let app = app.clone();
        async move {
            let res = match app.oneshot(req.map(Body::new)).await {
                Ok(r) => r,
                Err(never) => match never {},
            };
            // The guard lives as long as the body, so a streaming download counts as in flight.
            Ok::<_, Infallible>(res.map(|b| {
                Body::new(b.map_frame(move |f| {
                    let _keep = &guard;
                    f
                }))
            }))
        }
    });
    let mut builder = hyper::server::conn::http1::Builder::new();
    builder.keep_alive(!limits.keep_alive_timeout.is_zero());
    let conn = builder.serve_connection(io, service);
    tokio::pin!(conn);
    let dog = watchdog(activity, limits);
    tokio::pin!(dog);
    let mut draining = *shutdown.borrow();
    if draining {
        conn.as_mut().graceful_shutdown();
    }
    loop {
        tokio::select! {
            r = conn.as_mut() => {
                if let Err(e) = r {
                    tracing::debug!(error = %e, "connection ended with an error");
                }
                return;
            }
            _ = dog.as_mut() => {
                tracing::debug!("connection closed: header-read or keep-alive timeout");
                return;
            }
            changed = shutdown.changed(), if !draining => {
                if changed.is_err() || *shutdown.borrow() {
                    draining = true;
                    conn.as_mut().graceful_shutdown();
                }
            }
        }
    }
}

/// Accepts connections on `listener` (at most `limits.max_connections` open; the others wait
/// in the backlog) until `stop` resolves, then waits for every open connection to finish.
pub async fn serve(
    listener: TcpListener,
    app: Router,
    limits: ConnLimits,
    stop: impl Future<Output = ()> + Send + 'static,
) -> io::Result<()> {
    let permits = Arc::new(Semaphore::new(limits.max_connections));
    let (shutdown_tx, shutdown_rx) = watch::channel(false);
    tokio::pin!(stop);
    loop {
        let permit = tokio::select! {
            _ = &mut stop => break,
            p = permits.clone().acquire_owned() => match p {
                Ok(p) => p,
                Err(_) => break,
            },
        };
        let (stream, peer) = tokio::select! {
            _ = &mut stop => break,
            r = listener.accept() => match r {
                Ok(s) => s,
                Err(e) => {
                    // Out of descriptors or a connection reset before accept: back off, go on.
                    tracing::warn!(error = %e, "accept failed");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
        };
        let app = app.clone();
        let rx = shutdown_rx.clone();
        tokio::spawn(async move {
            connection(peer, stream, app, limits, rx).await;
            drop(permit);
        });
    }
    drop(listener);
    let _ = shutdown_tx.send(true);
    // Every connection holds a permit until it ends.
    let all = u32::try_from(limits.max_connections).unwrap_or(u32::MAX);
    let _ = permits.acquire_many(all).await;
    Ok(())
}

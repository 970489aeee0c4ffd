//! The accept loop: HTTP/1.1 connections served by hyper with a cap on open connections
//! (`--max-connections`; past it new connections wait in the listen backlog), a header-read
//! timeout (`--header-read-timeout-ms`: slowloris and silent new connections are closed) and an
//! idle keep-alive timeout (`--keep-alive-timeout-ms`), and graceful shutdown (idle connections
//! close at once, in-flight requests finish).

use axum::body::Body;
use axum::extract::Request;
use axum::Router;
use http_body_util::BodyExt;
use hyper::body::Incoming;
use hyper_util::rt::TokioIo;
use std::convert::Infallible;
use std::future::Future;
use std::io;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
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

/// What one connection is doing, for its watchdog.
#[derive(Debug)]
struct Activity {
    /// Requests whose head has arrived and whose response has not been fully written.
    in_flight: usize,
    /// Since when nothing is in flight (accept, or the end of the last response).
    idle_since: Instant,
    /// When the first byte of the next request head arrived, if any has.
    head_started: Option<Instant>,
    /// Requests answered on this connection.
    served: u64,
}

type Shared = Arc<Mutex<Activity>>;

fn lock(a: &Shared) -> std::sync::MutexGuard<'_, Activity> {
    a.lock().unwrap_or_else(|p| p.into_inner())
}

/// Marks one request in flight until dropped (it lives as long as the response body).
struct InFlight(Shared);

impl InFlight {
    fn begin(a: &Shared) -> InFlight {
        let mut s = lock(a);
        s.in_flight += 1;
        s.head_started = None;
        InFlight(a.clone())
    }
}

impl Drop for InFlight {
    fn drop(&mut self) {
        let mut s = lock(&self.0);
        s.in_flight = s.in_flight.saturating_sub(1);
        s.served += 1;
        if s.in_flight == 0 {
            s.idle_since = Instant::now();
        }
    }
}

/// The stream, noting when bytes of a request head start to arrive.
struct Watched {
    inner: TcpStream,
    activity: Shared,
}

impl AsyncRead for Watched {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let before = buf.filled().len();
        let r = Pin::new(&mut self.inner).poll_read(cx, buf);
        if buf.filled().len() > before {
            let mut s = lock(&self.activity);
            if s.in_flight == 0 && s.head_started.is_none() {
                s.head_started = Some(Instant::now());
            }
        }
        r
    }
}

impl AsyncWrite for Watched {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.inner).poll_write(cx, buf)
    }
    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }
    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.inner).poll_write_vectored(cx, bufs)
    }
    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }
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

/// Serves one connection until it ends, times out, or (after `shutdown`) finishes its request.
/// The address of the client a request came from (its connection's peer), in the request's
/// extensions for the handlers that share something out per client.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ClientAddr(pub std::net::IpAddr);

async fn connection(
    peer: std::net::SocketAddr,
    stream: TcpStream,
    app: Router,
    limits: ConnLimits,
    mut shutdown: watch::Receiver<bool>,
) {
    let activity: Shared = Arc::new(Mutex::new(Activity {
        in_flight: 0,
        idle_since: Instant::now(),
        head_started: None,
        served: 0,
    }));
    let _ = stream.set_nodelay(true);
    let io = TokioIo::new(Watched {
        inner: stream,
        activity: activity.clone(),
    });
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

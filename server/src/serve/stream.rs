//! One connection's stream and what its watchdog reads: [`Watched`] notes when the bytes of a
//! request head start to arrive and, on the way out, swaps hyper's own bare error answers for
//! problem documents ([`super::own_answers`] is the sibling that knows them); [`InFlight`] counts
//! the requests between head and the end of their response.

use crate::serve::own_answers;
use std::io;
use std::pin::Pin;
use std::sync::{Arc, Mutex, MutexGuard};
use std::task::{Context, Poll};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::TcpStream;
use tokio::time::Instant;

/// What one connection is doing, for its watchdog.
#[derive(Debug)]
pub struct Activity {
    /// Requests whose head has arrived and whose response has not been fully written.
    pub in_flight: usize,
    /// Since when nothing is in flight (accept, or the end of the last response).
    pub idle_since: Instant,
    /// When the first byte of the next request head arrived, if any has.
    pub head_started: Option<Instant>,
    /// Requests answered on this connection.
    pub served: u64,
}

/// The activity, shared by the stream, the service and the watchdog of one connection.
pub type Shared = Arc<Mutex<Activity>>;

/// A fresh connection's activity: idle since now.
pub fn new_activity() -> Shared {
    Arc::new(Mutex::new(Activity {
        in_flight: 0,
        idle_since: Instant::now(),
        head_started: None,
        served: 0,
    }))
}

/// Locks the activity (a poisoned lock is still usable: its fields are plain counters).
pub fn lock(a: &Shared) -> MutexGuard<'_, Activity> {
    a.lock().unwrap_or_else(|p| p.into_inner())
}

/// Marks one request in flight until dropped (it lives as long as the response body).
pub struct InFlight(Shared);

impl InFlight {
    /// A request's head has arrived.
    pub fn begin(a: &Shared) -> InFlight {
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

/// The stream, noting when bytes of a request head start to arrive, and answering for hyper
/// when it answers a request it could not parse.
pub struct Watched {
    inner: TcpStream,
    activity: Shared,
    /// A rewritten answer still to be written, and how much of it is.
    pending: Option<(Vec<u8>, usize)>,
}

impl Watched {
    /// Watches `inner` for `activity`.
    pub fn new(inner: TcpStream, activity: Shared) -> Watched {
        Watched {
            inner,
            activity,
            pending: None,
        }
    }

    /// Writes what is left of a rewritten answer; ready once nothing is.
    fn poll_pending(&mut self, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        while let Some((bytes, done)) = &mut self.pending {
            if *done == bytes.len() {
                self.pending = None;
                break;
            }
            match Pin::new(&mut self.inner).poll_write(cx, &bytes[*done..]) {
                Poll::Ready(Ok(0)) => return Poll::Ready(Err(io::ErrorKind::WriteZero.into())),
                Poll::Ready(Ok(n)) => *done += n,
                Poll::Ready(Err(e)) => return Poll::Ready(Err(e)),
                Poll::Pending => return Poll::Pending,
            }
        }
        Poll::Ready(Ok(()))
    }

    /// True when no request is in flight: bytes written now are hyper's own, or the tail of a
    /// response whose body is already done (which [`own_answers::rewrite`] never matches).
    fn hyper_speaks(&self) -> bool {
        lock(&self.activity).in_flight == 0
    }

    /// Takes `buf` as written if it is one of hyper's own answers, queueing its problem form.
    fn took_own_answer(&mut self, buf: &[u8]) -> bool {
        // A bare head is short and ends the write; check that before taking the lock, so a
        // response with a body costs two comparisons here.
        if buf.len() > 1024
            || !buf.starts_with(b"HTTP/1.")
            || !buf.ends_with(b"\r\n\r\n")
            || !self.hyper_speaks()
        {
            return false;
        }
        match own_answers::rewrite(buf) {
            Some(answer) => {
                self.pending = Some((answer, 0));
                true
            }
            None => false,
        }
    }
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
        let this = &mut *self;
        if this.pending.is_some() {
            std::task::ready!(this.poll_pending(cx))?;
        }
        if this.took_own_answer(buf) {
            // Written as far as hyper is concerned; the flush writes the problem form.
            return Poll::Ready(Ok(buf.len()));
        }
        Pin::new(&mut this.inner).poll_write(cx, buf)
    }
    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        std::task::ready!(self.poll_pending(cx))?;
        Pin::new(&mut self.inner).poll_flush(cx)
    }
    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        std::task::ready!(self.poll_pending(cx))?;
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let this = &mut *self;
        if this.pending.is_some() {
            std::task::ready!(this.poll_pending(cx))?;
        }
        // hyper's own answers are a head alone: one slice (or a head split over a few).
        let total: usize = bufs.iter().map(|b| b.len()).sum();
        if total <= 1024
            && bufs.first().is_some_and(|b| b.starts_with(b"HTTP/1."))
            && bufs.last().is_some_and(|b| b.ends_with(b"\r\n\r\n"))
            && this.hyper_speaks()
        {
            let joined: Vec<u8> = bufs.iter().flat_map(|b| b.iter().copied()).collect();
            if this.took_own_answer(&joined) {
                return Poll::Ready(Ok(total));
            }
        }
        Pin::new(&mut this.inner).poll_write_vectored(cx, bufs)
    }
    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }
}

//! Streaming an upload to disk as it arrives: chunks go to a blocking thread that writes a
//! hidden temporary file, synced and renamed when the upload is committed; and the least pace
//! an upload must keep, so that a stalled one gives its slot back within seconds.

use super::options::UploadPace;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// An upload being written to disk as it arrives (`TextureJobs::upload_sink`).
pub struct UploadSink {
    tx: Option<tokio::sync::mpsc::Sender<bytes::Bytes>>,
    commit: Arc<AtomicBool>,
    done: tokio::task::JoinHandle<std::io::Result<()>>,
}

impl UploadSink {
    /// Starts writing the upload that `path` receives once committed; dropping the sink
    /// before [`UploadSink::finish`] removes it.
    pub fn start(path: PathBuf) -> UploadSink {
        let (tx, mut rx) = tokio::sync::mpsc::channel::<bytes::Bytes>(8);
        let commit = Arc::new(AtomicBool::new(false));
        let c = commit.clone();
        let done = tokio::task::spawn_blocking(move || {
            uplift_durable::write_atomic_with(
                &path,
                true,
                |mut f| {
                    use std::io::Write;
                    while let Some(chunk) = rx.blocking_recv() {
                        f.write_all(&chunk)?;
                    }
                    if c.load(Ordering::Acquire) {
                        Ok(f)
                    } else {
                        Err(std::io::Error::other("upload abandoned"))
                    }
                },
                |_, e| e,
            )
        });
        UploadSink {
            tx: Some(tx),
            commit,
            done,
        }
    }

    /// Queues one chunk for writing (waits while the writer is behind).
    pub async fn write(&mut self, chunk: bytes::Bytes) -> std::io::Result<()> {
        let sent = match &self.tx {
            Some(tx) => tx.send(chunk).await.is_ok(),
            None => false,
        };
        if sent {
            Ok(())
        } else {
            // The writer stopped: its error says why.
            self.tx = None;
            match (&mut self.done).await {
                Ok(Err(e)) => Err(e),
                Ok(Ok(())) => Err(std::io::Error::other("the upload writer stopped")),
                Err(e) => Err(std::io::Error::other(format!(
                    "the upload writer crashed: {e}"
                ))),
            }
        }
    }

    /// Commits the upload: the file is synced and renamed into place.
    pub async fn finish(mut self) -> std::io::Result<()> {
        self.commit.store(true, Ordering::Release);
        self.tx = None;
        match (&mut self.done).await {
            Ok(r) => r,
            Err(e) => Err(std::io::Error::other(format!(
                "the upload writer crashed: {e}"
            ))),
        }
    }
}

/// An upload that fell below its least pace: `got` bytes in a window that needed `needed`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TooSlow {
    /// Bytes received in the window.
    pub got: u64,
    /// Bytes the window needed.
    pub needed: u64,
    /// The window.
    pub window: Duration,
}

/// The least pace of one upload: after a first window of grace, every window of
/// `UploadPace::window` must bring `min_rate × window` bytes. A body stalled after a fast start
/// is caught by the next window's end, not after its average has fallen (which could take hours).
#[derive(Debug)]
pub struct Pace {
    needed: u64,
    window: Duration,
    window_end: Instant,
    in_window: u64,
    grace: bool,
}

impl Pace {
    /// The pace of an upload starting at `now`; `None` when the rule is off (`min_rate` 0).
    pub fn start(rule: UploadPace, now: Instant) -> Option<Pace> {
        (rule.min_rate > 0).then(|| Pace {
            needed: (rule.min_rate as f64 * rule.window.as_secs_f64()).ceil() as u64,
            window: rule.window,
            window_end: now + rule.window,
            in_window: 0,
            grace: true,
        })
    }

    /// When the current window ends: the latest the next check must run.
    pub fn deadline(&self) -> Instant {
        self.window_end
    }

    /// Closes every window that has ended by `now`, failing on the first (after the grace window)
    /// that brought too few bytes; then counts `bytes` just received into the current window.
    pub fn step(&mut self, now: Instant, bytes: u64) -> Result<(), TooSlow> {
        while now >= self.window_end {
            if !self.grace && self.in_window < self.needed {
                return Err(TooSlow {
                    got: self.in_window,
                    needed: self.needed,
                    window: self.window,
                });
            }
            self.grace = false;
            self.in_window = 0;
            self.window_end += self.window;
        }
        self.in_window = self.in_window.saturating_add(bytes);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RULE: UploadPace = UploadPace {
        min_rate: 1_000,
        window: Duration::from_secs(2),
    };

    #[test]
    fn the_first_window_is_grace_and_each_later_one_needs_its_bytes() {
        let t0 = Instant::now();
        let s = |secs: f64| t0 + Duration::from_secs_f64(secs);
        // Nothing in the grace window, then 2,000 bytes (1,000/s) in each window: kept.
        let mut p = Pace::start(RULE, t0).expect("on");
        assert_eq!(p.deadline(), s(2.0));
        p.step(s(1.9), 0).expect("grace");
        for w in 1..5 {
            p.step(s(2.0 * w as f64 + 0.5), 2_000).expect("at the pace");
        }
        // A stall: the window after the last bytes closes short.
        let e = p.step(s(12.0), 0).expect_err("stalled");
        assert_eq!(
            e,
            TooSlow {
                got: 0,
                needed: 2_000,
                window: RULE.window
            }
        );
        // A fast start does not buy a later stall: the next window catches it.
        let mut p = Pace::start(RULE, t0).expect("on");
        p.step(s(0.1), 10_000_000).expect("fast");
        p.step(s(2.5), 10)
            .expect("grace window closed, its bytes plenty");
        assert_eq!(p.step(s(4.0), 0).expect_err("short").got, 10);
        // Off at 0.
        assert!(Pace::start(
            UploadPace {
                min_rate: 0,
                ..RULE
            },
            t0
        )
        .is_none());
    }
}

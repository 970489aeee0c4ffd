//! A response body that streams a large file: a blocking thread reads it around the page cache
//! ([`uplift_durable::DirectReader`]) and hands the chunks over a small channel.
//!
//! Read plainly, a 2 GB spectral EXR just written (with `O_DIRECT`, so not cached) costs seconds
//! of system time filling the page cache on a virtual machine; read directly it costs a tenth.
//! Dropping the body (the client went away) closes the channel and stops the reader.

use bytes::Bytes;
use http_body::{Body, Frame, SizeHint};
use std::fs::File;
use std::io::BufRead;
use std::pin::Pin;
use std::task::{Context, Poll};
use tokio::sync::mpsc;

/// Bytes per chunk handed to the connection (at most; a piece's tail may be shorter).
const CHUNK: usize = 1 << 20;

/// Chunks in flight between the reader and the connection.
const IN_FLIGHT: usize = 16;

/// The body of a file `len` bytes long, read on a blocking thread.
pub struct FileBody {
    rx: mpsc::Receiver<std::io::Result<Bytes>>,
    remaining: u64,
}

impl FileBody {
    /// Starts reading `file` (just opened, `len` bytes) on a blocking thread.
    pub fn new(file: File, len: u64) -> FileBody {
        let (tx, rx) = mpsc::channel(IN_FLIGHT);
        tokio::task::spawn_blocking(move || {
            let mut reader = uplift_durable::DirectReader::new(file);
            loop {
                // One copy, from the reader's aligned piece into the chunk sent.
                let item = match reader.fill_buf() {
                    Ok([]) => return,
                    Ok(data) => {
                        let chunk = Bytes::copy_from_slice(&data[..data.len().min(CHUNK)]);
                        reader.consume(chunk.len());
                        Ok(chunk)
                    }
                    Err(e) => Err(e),
                };
                let failed = item.is_err();
                if tx.blocking_send(item).is_err() || failed {
                    return;
                }
            }
        });
        FileBody { rx, remaining: len }
    }
}

impl Body for FileBody {
    type Data = Bytes;
    type Error = std::io::Error;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, std::io::Error>>> {
        match self.rx.poll_recv(cx) {
            Poll::Ready(Some(Ok(d))) => {
                self.remaining = self.remaining.saturating_sub(d.len() as u64);
                Poll::Ready(Some(Ok(Frame::data(d))))
            }
            Poll::Ready(Some(Err(e))) => Poll::Ready(Some(Err(e))),
            Poll::Ready(None) => Poll::Ready(None),
            Poll::Pending => Poll::Pending,
        }
    }

    fn size_hint(&self) -> SizeHint {
        SizeHint::with_exact(self.remaining)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use http_body_util::BodyExt;

    /// A file of a few chunks and a remainder comes back whole.
    #[tokio::test]
    async fn streams_the_whole_file() {
        let dir = std::env::temp_dir().join(format!("server-file-body-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("a.bin");
        let data: Vec<u8> = (0..3 * CHUNK + 777).map(|i| (i * 7 % 251) as u8).collect();
        std::fs::write(&path, &data).expect("write");
        let file = File::open(&path).expect("open");
        let body = FileBody::new(file, data.len() as u64);
        assert_eq!(body.size_hint().exact(), Some(data.len() as u64));
        let got = body.collect().await.expect("body").to_bytes();
        assert!(got == data, "{} bytes of {}", got.len(), data.len());
        std::fs::remove_dir_all(&dir).expect("clean up");
    }
}

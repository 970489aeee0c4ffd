//! An upload's body, streamed to disk as it arrives: at most `--max-upload-bytes`, at least at
//! the least pace (`--min-upload-rate`), the partial file removed on any error.

use crate::domain::jobs::{Pace, TooSlow, UploadSink};
use crate::http::problem::{Kind, Problem};
use axum::body::Body;
use std::time::Instant;

fn too_slow(s: TooSlow) -> Problem {
    Problem::new(
        Kind::SlowUpload,
        format!(
            "the upload stalled: {} bytes in {} ms, where --min-upload-rate needs {} \
             (over each --upload-rate-window-ms after the first)",
            s.got,
            s.window.as_millis(),
            s.needed
        ),
    )
}

pub(super) fn too_large(max: u64) -> Problem {
    Problem::new(
        Kind::BodyTooLarge,
        format!("upload exceeds {max} bytes (--max-upload-bytes)"),
    )
}

/// Streams the body into `sink`, at most `max` bytes, at least at `pace`; returns its length
/// once it is on disk. Any error drops the sink, which removes the partial file.
pub(super) async fn receive(
    mut body: Body,
    mut sink: UploadSink,
    max: u64,
    mut pace: Option<Pace>,
) -> Result<u64, Problem> {
    use http_body_util::BodyExt;
    let mut len: u64 = 0;
    loop {
        // Wait for the next frame no later than the end of the pace's window.
        let next = match &pace {
            Some(p) => tokio::time::timeout_at(p.deadline().into(), body.frame()).await,
            None => Ok(body.frame().await),
        };
        let frame = match next {
            Ok(Some(frame)) => Some(frame),
            Ok(None) => break,
            Err(_window_ended) => None,
        };
        let bytes = match &frame {
            Some(Ok(f)) => f.data_ref().map_or(0, |d| d.len() as u64),
            _ => 0,
        };
        if let Some(p) = &mut pace {
            p.step(Instant::now(), bytes).map_err(too_slow)?;
        }
        let Some(frame) = frame else {
            continue;
        };
        let frame = frame.map_err(|e| {
            Problem::new(Kind::MalformedQuery, format!("cannot read the upload: {e}"))
        })?;
        let Ok(chunk) = frame.into_data() else {
            continue;
        };
        len = len.saturating_add(chunk.len() as u64);
        if len > max {
            return Err(too_large(max));
        }
        sink.write(chunk).await.map_err(store_error)?;
    }
    if len == 0 {
        return Err(Problem::invalid(
            "the upload is empty; send the texture file as the request body",
        ));
    }
    sink.finish().await.map_err(store_error)?;
    Ok(len)
}

fn store_error(e: std::io::Error) -> Problem {
    Problem::new(Kind::Internal, format!("cannot store the upload: {e}"))
}

//! hyper's own answers, as problem documents. A request whose head hyper cannot parse (a NUL
//! byte or a space in a header, two `Content-Length`s, a head past its buffer, a URI past its
//! limit) never reaches the router: hyper answers it by itself with a bare head, `400`, `431` or
//! `414` and `content-length: 0`, and closes the connection. [`rewrite`] recognises such a head
//! among the bytes hyper writes and gives back the same status with an
//! `application/problem+json` body, in the shape every other error of the service has.

use crate::http::problem::{Kind, Problem};
use crate::http::request_id;
use uplift_api::problem::PROBLEM_JSON;

/// The kind of problem for a status hyper answers by itself, with what to tell the client.
fn kind_of(status: u16) -> Option<(Kind, &'static str)> {
    match status {
        400 => Some((
            Kind::MalformedRequest,
            "the request head is not valid HTTP/1.1: a malformed request line or header (a NUL \
             byte or a control character in a value, a space before a colon), or several \
             differing Content-Length headers; nothing of it reached the service",
        )),
        431 => Some((
            Kind::HeadersTooLarge,
            "the request head (request line and headers) is larger than the server reads \
             (about 400 KiB, or more than 100 headers); send fewer or shorter headers",
        )),
        414 => Some((
            Kind::UriTooLong,
            "the request URI is longer than the server reads; send long inputs as a POST body",
        )),
        _ => None,
    }
}

/// If `written` is exactly one of hyper's own answers (a whole head, an error status listed in
/// [`kind_of`], `content-length: 0`, no `content-type`), the answer to write instead: the same
/// status line and headers but the length, plus `content-type`, `connection: close`, an
/// `x-request-id` and the problem document.
pub fn rewrite(written: &[u8]) -> Option<Vec<u8>> {
    if written.len() > 1024 || !written.ends_with(b"\r\n\r\n") {
        return None;
    }
    let text = std::str::from_utf8(written).ok()?;
    let mut lines = text[..text.len() - 4].split("\r\n");
    let status_line = lines.next()?;
    let status: u16 = status_line
        .strip_prefix("HTTP/1.1 ")
        .or_else(|| status_line.strip_prefix("HTTP/1.0 "))?
        .get(..3)?
        .parse()
        .ok()?;
    let (kind, detail) = kind_of(status)?;
    let mut kept = Vec::new();
    let mut empty_length = false;
    for line in lines {
        let (name, value) = line.split_once(':')?;
        match name.trim().to_ascii_lowercase().as_str() {
            "content-length" if value.trim() == "0" => empty_length = true,
            "content-length" | "content-type" | "transfer-encoding" => return None,
            "connection" => {}
            _ => kept.push(line),
        }
    }
    if !empty_length {
        return None;
    }
    let id = request_id::generate();
    let body = Problem::new(kind, detail).body("", &id);
    let json = serde_json::to_vec(&body).ok()?;
    let mut out = Vec::with_capacity(256 + json.len());
    out.extend_from_slice(status_line.as_bytes());
    out.extend_from_slice(b"\r\n");
    for line in kept {
        out.extend_from_slice(line.as_bytes());
        out.extend_from_slice(b"\r\n");
    }
    let head = format!(
        "content-type: {PROBLEM_JSON}\r\ncontent-length: {}\r\nconnection: close\r\nx-request-id: {id}\r\n\r\n",
        json.len()
    );
    out.extend_from_slice(head.as_bytes());
    out.extend_from_slice(&json);
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn split(answer: &[u8]) -> (String, serde_json::Value) {
        let text = std::str::from_utf8(answer).expect("utf-8");
        let (head, body) = text.split_once("\r\n\r\n").expect("a head");
        (head.to_string(), serde_json::from_str(body).expect("JSON"))
    }

    #[test]
    fn hyper_s_bare_answers_become_problems() {
        for (status, slug) in [
            (400, "malformed-request"),
            (431, "headers-too-large"),
            (414, "uri-too-long"),
        ] {
            let bare = format!(
                "HTTP/1.1 {status} Whatever\r\ncontent-length: 0\r\ndate: Thu, 24 Dec 2026 08:00:00 GMT\r\n\r\n"
            );
            let out = rewrite(bare.as_bytes()).expect("rewritten");
            let (head, body) = split(&out);
            assert!(head.starts_with(&format!("HTTP/1.1 {status} Whatever\r\n")));
            assert!(head.contains("date: Thu, 24 Dec 2026 08:00:00 GMT"));
            assert!(head.contains("content-type: application/problem+json"));
            assert!(head.contains("connection: close"));
            let len: usize = head
                .lines()
                .find_map(|l| l.strip_prefix("content-length: "))
                .expect("length")
                .parse()
                .expect("number");
            assert_eq!(len, out.len() - head.len() - 4);
            assert_eq!(body["status"], status);
            assert!(body["type"].as_str().expect("type").ends_with(slug));
            assert!(!body["detail"].as_str().expect("detail").is_empty());
        }
    }

    #[test]
    fn everything_else_is_left_alone() {
        for other in [
            // A service answer: it has a body and a type.
            "HTTP/1.1 400 Bad Request\r\ncontent-type: application/problem+json\r\ncontent-length: 12\r\n\r\n",
            // Statuses hyper does not answer by itself.
            "HTTP/1.1 404 Not Found\r\ncontent-length: 0\r\n\r\n",
            "HTTP/1.1 200 OK\r\ncontent-length: 0\r\n\r\n",
            // Not a whole head, or a head with a body after it.
            "HTTP/1.1 400 Bad Request\r\ncontent-length: 0\r\n",
            "HTTP/1.1 400 Bad Request\r\ncontent-length: 0\r\n\r\nx\r\n\r\n",
            "HTTP/1.1 400 Bad Request\r\n\r\n",
            "garbage\r\n\r\n",
            "",
        ] {
            assert!(rewrite(other.as_bytes()).is_none(), "{other:?}");
        }
    }
}

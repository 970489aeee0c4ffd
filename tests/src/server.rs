//! `uplift-server` as a child process on an ephemeral port: start it with flags and variables
//! (and nothing from the caller's `UPLIFT_*` environment), wait for it, talk to it, signal it.

use crate::http::{request, Resp};
use crate::{binary, Scratch};
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// A running `uplift-server`; killed when dropped.
pub struct Server {
    child: Child,
    /// The bound address.
    pub addr: SocketAddr,
    stderr: PathBuf,
    _dir: Option<Scratch>,
}

impl Server {
    /// Starts `uplift-server` with `args` (plus `--listen 127.0.0.1:0` unless `env` sets
    /// `UPLIFT_LISTEN`) and `env`, logging to a scratch directory of its own, and waits for its
    /// `listening on ADDR` line.
    pub fn start(args: &[&str], env: &[(&str, &str)]) -> Server {
        let dir = Scratch::new("server");
        let mut s = Server::start_logging(args, env, &dir.0.join("stderr.log"));
        s._dir = Some(dir);
        s
    }

    /// As [`Server::start`], with standard error going to `stderr` (kept by the caller, e.g.
    /// across restarts on one data directory).
    pub fn start_logging(args: &[&str], env: &[(&str, &str)], stderr: &Path) -> Server {
        let mut cmd = Command::new(binary("uplift-server"));
        if !env.iter().any(|(k, _)| *k == "UPLIFT_LISTEN") {
            cmd.args(["--listen", "127.0.0.1:0"]);
        }
        cmd.args(args);
        for (k, _) in std::env::vars() {
            if k.starts_with("UPLIFT_") || k == "RUST_LOG" {
                cmd.env_remove(k);
            }
        }
        cmd.envs(env.iter().copied());
        cmd.stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(stderr).expect("stderr file"));
        let mut child = cmd.spawn().expect("spawn uplift-server");
        let stdout = child.stdout.take().expect("stdout");
        let mut line = String::new();
        BufReader::new(stdout)
            .read_line(&mut line)
            .expect("read stdout");
        let Some(addr) = line.trim().strip_prefix("listening on ") else {
            let _ = child.wait();
            panic!(
                "server did not start: stdout {line:?}, stderr:\n{}",
                std::fs::read_to_string(stderr).unwrap_or_default()
            );
        };
        Server {
            addr: addr.parse().expect("bound address"),
            child,
            stderr: stderr.to_path_buf(),
            _dir: None,
        }
    }

    /// A job server (`--jobs --data-dir data`) on the [`crate::tiny_model`] with `extra` flags,
    /// ready.
    pub fn tiny_jobs(data: &Path, extra: &[&str]) -> Server {
        let model = crate::tiny_model().path.to_str().expect("utf-8 path");
        let data = data.to_str().expect("utf-8 path");
        let mut args = vec!["--jobs", "--model", model, "--data-dir", data];
        args.extend_from_slice(extra);
        let s = Server::start(&args, &[]);
        s.wait_ready(Duration::from_secs(20));
        s
    }

    /// The value of the unlabelled sample `name` in `/metrics` (panics, with the page, without
    /// one).
    pub fn metric(&self, name: &str) -> u64 {
        let text = self.get("/metrics").text();
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("{name} ")))
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or_else(|| panic!("no {name} in\n{text}"))
    }

    /// A server on the [`crate::tiny_model`] (id `tiny`) with `extra` flags, ready.
    pub fn tiny(extra: &[&str]) -> Server {
        let path = crate::tiny_model()
            .path
            .to_str()
            .expect("utf-8 path")
            .to_string();
        let mut args = vec!["--model", path.as_str()];
        args.extend_from_slice(extra);
        let s = Server::start(&args, &[]);
        s.wait_ready(Duration::from_secs(10));
        s
    }

    /// The base URL, `http://ADDR`.
    pub fn url(&self) -> String {
        format!("http://{}", self.addr)
    }

    /// Waits until `/readyz` answers 200 (at most `limit`).
    pub fn wait_ready(&self, limit: Duration) {
        let start = Instant::now();
        loop {
            if TcpStream::connect(self.addr).is_err() {
                panic!("cannot connect to {}; stderr:\n{}", self.addr, self.log());
            }
            if self.get("/readyz").status == 200 {
                return;
            }
            assert!(
                start.elapsed() < limit,
                "not ready after {limit:?}; stderr:\n{}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// `GET path`.
    pub fn get(&self, path: &str) -> Resp {
        request(self.addr, "GET", path, &[], None)
    }

    /// `DELETE path`.
    pub fn delete(&self, path: &str) -> Resp {
        request(self.addr, "DELETE", path, &[], None)
    }

    /// `POST path` with a JSON body.
    pub fn post_json(&self, path: &str, body: &Value) -> Resp {
        let b = serde_json::to_vec(body).expect("json");
        request(
            self.addr,
            "POST",
            path,
            &[("Content-Type", "application/json")],
            Some(&b),
        )
    }

    /// Everything the server wrote on standard error so far.
    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends `sig` (`-TERM`, `-INT`, `-9`, …) with `kill`.
    pub fn signal(&self, sig: &str) {
        let ok = Command::new("kill")
            .args([sig, &self.pid().to_string()])
            .status()
            .expect("run kill");
        assert!(ok.success(), "kill {sig} failed");
    }

    /// `kill -9`, then reaps the process.
    pub fn kill9(&mut self) {
        self.signal("-9");
        let _ = self.child.wait();
    }

    /// True while the process has not exited.
    pub fn is_running(&mut self) -> bool {
        self.child.try_wait().expect("try_wait").is_none()
    }

    /// Waits for the process to exit (at most `limit`).
    pub fn wait_exit(&mut self, limit: Duration) -> ExitStatus {
        let start = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait().expect("try_wait") {
                return status;
            }
            assert!(
                start.elapsed() < limit,
                "server still running after {limit:?}; stderr:\n{}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

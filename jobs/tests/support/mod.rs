//! What the store tests share: a runtime, scratch directories, and a fresh PostgreSQL database
//! per test on the server `DATABASE_URL` names (set by `.ci/run`), dropped afterwards, so tests
//! run in parallel and repeatedly; PostgreSQL tests skip (with a printed reason) when the
//! variable is unset.

#![allow(dead_code)] // each test file uses its own part

use postgres::{Client, NoTls};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A multi-threaded runtime, as the server runs the stores on.
pub fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(4)
        .enable_all()
        .build()
        .expect("runtime")
}

static N: AtomicUsize = AtomicUsize::new(0);

/// A name no other test of this process (or an earlier one) uses.
fn unique(prefix: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!(
        "{prefix}_{}_{}_{nanos}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// A fresh directory under the system's temporary one, removed with the value.
pub struct Scratch(pub PathBuf);

impl Scratch {
    /// A new empty directory named after `what`.
    pub fn new(what: &str) -> Scratch {
        let dir = std::env::temp_dir().join(unique(&format!("uplift-jobs-{what}")));
        std::fs::create_dir_all(&dir).expect("scratch directory");
        Scratch(dir)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A database created for one test; dropped (its connections terminated) with the value.
pub struct TestDb {
    admin_url: String,
    /// Its name.
    pub name: String,
    /// Its URL.
    pub url: String,
}

/// `url` with its database replaced by `db` (query parameters kept).
fn with_database(url: &str, db: &str) -> String {
    let (base, query) = match url.split_once('?') {
        Some((b, q)) => (b, Some(q)),
        None => (url, None),
    };
    let authority_end = base
        .find("://")
        .map(|s| s + 3)
        .and_then(|s| base[s..].find('/').map(|i| s + i))
        .unwrap_or(base.len());
    let mut out = format!("{}/{db}", &base[..authority_end]);
    if let Some(q) = query {
        out.push('?');
        out.push_str(q);
    }
    out
}

impl TestDb {
    /// A new empty database, or `None` (after printing why the test is skipped) when
    /// `DATABASE_URL` is unset.
    pub fn create(test: &str) -> Option<TestDb> {
        let Ok(admin_url) = std::env::var("DATABASE_URL") else {
            eprintln!("skipped {test}: DATABASE_URL is unset (e.g. postgres://postgres@127.0.0.1:5432/test)");
            return None;
        };
        let name = unique("uplift_t");
        let mut admin = Client::connect(&admin_url, NoTls)
            .unwrap_or_else(|e| panic!("DATABASE_URL is set but cannot be reached: {e}"));
        admin
            .batch_execute(&format!("CREATE DATABASE {name}"))
            .expect("create the test database");
        Some(TestDb {
            url: with_database(&admin_url, &name),
            admin_url,
            name,
        })
    }

    /// A connection to the test database.
    pub fn connect(&self) -> Client {
        Client::connect(&self.url, NoTls).expect("connect to the test database")
    }
}

impl Drop for TestDb {
    fn drop(&mut self) {
        if let Ok(mut admin) = Client::connect(&self.admin_url, NoTls) {
            let _ = admin.batch_execute(&format!(
                "DROP DATABASE IF EXISTS {} WITH (FORCE)",
                self.name
            ));
        }
    }
}

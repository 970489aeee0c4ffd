//! A fresh PostgreSQL database per test, on the server `DATABASE_URL` names (set by `.ci/run`),
//! dropped afterwards, so tests run in parallel and repeatedly; tests skip (with a printed
//! reason) when the variable is unset.

use crate::server::Server;
use postgres::{Client, NoTls};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

/// A database created for one test; dropped (its connections terminated) with the value.
pub struct TestDb {
    admin_url: String,
    /// Its name.
    pub name: String,
    /// Its URL, for `--jobs-db`.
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
        static N: AtomicUsize = AtomicUsize::new(0);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos())
            .unwrap_or(0);
        let name = format!(
            "uplift_t_{}_{}_{nanos}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        );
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

    /// A job-API replica on this database and the shared `data` directory, serving the tiny
    /// model, named `name` (`--replica-id`), with `extra` flags; its standard error in
    /// `logs/<name>.log`; ready.
    pub fn replica(&self, data: &Path, logs: &Path, name: &str, extra: &[&str]) -> Server {
        let model = crate::tiny_model().path.to_str().expect("utf-8 path");
        let data = data.to_str().expect("utf-8 path");
        let mut args = vec![
            "--jobs",
            "--model",
            model,
            "--jobs-db",
            self.url.as_str(),
            "--data-dir",
            data,
            "--replica-id",
            name,
        ];
        args.extend_from_slice(extra);
        let s = Server::start_logging(&args, &[], &logs.join(format!("{name}.log")));
        s.wait_ready(Duration::from_secs(30));
        s
    }

    /// A connection to the test database.
    pub fn connect(&self) -> Client {
        Client::connect(&self.url, NoTls).expect("connect to the test database")
    }

    /// Terminates every other connection to the test database (the replicas'); returns how
    /// many.
    pub fn terminate_connections(&self) -> i64 {
        let mut admin = Client::connect(&self.admin_url, NoTls).expect("connect");
        admin
            .query_one(
                "SELECT count(pg_terminate_backend(pid)) FROM pg_stat_activity
                 WHERE datname = $1 AND pid <> pg_backend_pid()",
                &[&self.name],
            )
            .expect("terminate")
            .get(0)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_database_is_replaced() {
        assert_eq!(
            with_database("postgres://postgres@127.0.0.1:5432/test", "x"),
            "postgres://postgres@127.0.0.1:5432/x"
        );
        assert_eq!(
            with_database("postgres://u:p@h/test?sslmode=disable", "x"),
            "postgres://u:p@h/x?sslmode=disable"
        );
        assert_eq!(with_database("postgres://h:1", "x"), "postgres://h:1/x");
    }
}

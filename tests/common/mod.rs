//! Shared helpers for the `skein` binary's integration tests: run the binary with a timeout,
//! self-cleaning temporary folders, and a per-binary lock so heavy runs don't overlap on a
//! small machine.
#![allow(dead_code)]

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

pub const BIN: &str = env!("CARGO_BIN_EXE_skein");

/// The workspace root (`/work/main`).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Serialises the tests of one test binary that spawn whole runs (timing-sensitive lockstep
/// runs must not fight over two cores). A failed test must not poison the others.
pub fn heavy_lock() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|p| p.into_inner())
}

/// A unique directory under the system temp dir, removed on drop.
pub struct TempDir(PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> Self {
        static N: AtomicU64 = AtomicU64::new(0);
        let nanos = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let p = std::env::temp_dir().join(format!(
            "skein-test-{tag}-{}-{}-{nanos}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&p).expect("create temp dir");
        TempDir(p)
    }
    pub fn path(&self) -> &Path {
        &self.0
    }
    pub fn join(&self, p: impl AsRef<Path>) -> PathBuf {
        self.0.join(p)
    }
    /// Write `text` to `name` inside the dir and return its path.
    pub fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, text).expect("write temp file");
        p
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Result of one run of the binary.
#[derive(Debug)]
pub struct Out {
    /// Exit code; `None` when killed by a signal or by the timeout.
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
    pub timed_out: bool,
    pub elapsed: Duration,
}

impl Out {
    pub fn describe(&self) -> String {
        format!(
            "code {:?}, timed out {}, {:.1} s\n--- stdout ---\n{}\n--- stderr ---\n{}",
            self.code,
            self.timed_out,
            self.elapsed.as_secs_f64(),
            tail(&self.stdout, 3000),
            tail(&self.stderr, 3000)
        )
    }
}

fn tail(s: &str, n: usize) -> &str {
    if s.len() <= n {
        return s;
    }
    let mut i = s.len() - n;
    while !s.is_char_boundary(i) {
        i += 1;
    }
    &s[i..]
}

/// A `skein` command with the workspace root as the current directory.
pub fn skein(args: &[&str]) -> Command {
    let mut c = Command::new(BIN);
    c.args(args)
        .current_dir(root())
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    c
}

/// Spawn `skein args…` and wait at most `timeout`, killing it (and reporting `timed_out`)
/// when it takes longer.
pub fn run(args: &[&str], timeout: Duration) -> Out {
    let child = skein(args).spawn().expect("spawn skein");
    wait(child, timeout)
}

/// Wait for a child spawned with piped stdout/stderr, at most `timeout`.
pub fn wait(mut child: Child, timeout: Duration) -> Out {
    let t0 = Instant::now();
    let reader = |r: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut s = Vec::new();
            if let Some(mut r) = r {
                let _ = r.read_to_end(&mut s);
            }
            String::from_utf8_lossy(&s).into_owned()
        })
    };
    let so = reader(
        child
            .stdout
            .take()
            .map(|r| Box::new(r) as Box<dyn Read + Send>),
    );
    let se = reader(
        child
            .stderr
            .take()
            .map(|r| Box::new(r) as Box<dyn Read + Send>),
    );
    let mut timed_out = false;
    let status = loop {
        if let Some(st) = child.try_wait().expect("try_wait") {
            break st;
        }
        if t0.elapsed() > timeout {
            timed_out = true;
            let _ = child.kill();
            break child.wait().expect("wait after kill");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let elapsed = t0.elapsed();
    // A killed launcher may leave children holding the pipes open: don't wait forever on them.
    let join = |h: std::thread::JoinHandle<String>| {
        let t = Instant::now();
        while !h.is_finished() && t.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(10));
        }
        if h.is_finished() {
            h.join().unwrap_or_default()
        } else {
            String::from("<output still open after exit>")
        }
    };
    Out {
        code: status.code(),
        stdout: join(so),
        stderr: join(se),
        timed_out,
        elapsed,
    }
}

/// Parse a `processes.toml` (`id = pid` lines) into (id, pid) pairs, in file order.
pub fn read_processes(path: &Path) -> Option<Vec<(String, i64)>> {
    let text = std::fs::read_to_string(path).ok()?;
    let table: toml::Table = text.parse().ok()?;
    let mut out: Vec<(String, i64)> = Vec::new();
    for (k, v) in &table {
        out.push((k.clone(), v.as_integer()?));
    }
    // toml::Table is ordered by key; keep the file order instead for readability.
    let order: Vec<&str> = text
        .lines()
        .filter_map(|l| l.split('=').next())
        .map(str::trim)
        .collect();
    out.sort_by_key(|(k, _)| order.iter().position(|o| o == k));
    Some(out)
}

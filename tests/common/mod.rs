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
        // SKEIN_TEST_KEEP=1 keeps run folders for a post-mortem.
        if std::env::var_os("SKEIN_TEST_KEEP").is_some() {
            eprintln!("kept {}", self.0.display());
            return;
        }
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

// ------------------------------------------------------------------ fault-injection helpers
// (used by tests/faults.rs and tests/secure.rs)

/// hover8.toml with its topology path made absolute (so a copy works from a temp dir), with
/// `extra` appended (e.g. `[[faults]]` tables).
pub fn hover8_with(extra: &str) -> String {
    let src =
        std::fs::read_to_string(root().join("scenarios/demo/hover8.toml")).expect("read hover8");
    let full = root().join("topologies/full.toml");
    let rel = "file = \"../../topologies/full.toml\"";
    assert!(src.contains(rel), "hover8.toml no longer has {rel}");
    let mut s = src.replace(rel, &format!("file = \"{}\"", full.display()));
    s.push('\n');
    s.push_str(extra);
    s
}

/// One `[[faults]]` table.
pub fn fault_toml(at: f64, key: &str, target: &str, secs: Option<f64>) -> String {
    let mut s = format!("\n[[faults]]\nat = {at:?}\n{key} = {target:?}\n");
    if let Some(f) = secs {
        s.push_str(&format!("for = {f:?}\n"));
    }
    s
}

/// Unix time in ms (the clock `events.log`'s `wall_ms` uses).
pub fn now_ms() -> u128 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis())
}

/// One `events.log` line: `t=<sim s> wall_ms=<unix ms> <event> <details>`.
#[derive(Debug, Clone)]
pub struct Ev {
    pub t: f64,
    pub wall: u128,
    pub name: String,
    pub args: String,
}

impl Ev {
    /// Event `name` whose details start with the words of `args`.
    pub fn is(&self, name: &str, args: &str) -> bool {
        self.name == name && {
            let want: Vec<&str> = args.split_whitespace().collect();
            let got: Vec<&str> = self.args.split_whitespace().collect();
            got.len() >= want.len() && got[..want.len()] == want[..]
        }
    }
}

pub fn parse_ev(line: &str) -> Ev {
    let mut p = line.splitn(4, ' ');
    let t = p
        .next()
        .and_then(|s| s.strip_prefix("t="))
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or_else(|| panic!("bad t= in events.log line {line:?}"));
    let wall = p
        .next()
        .and_then(|s| s.strip_prefix("wall_ms="))
        .and_then(|s| s.parse::<u128>().ok())
        .unwrap_or_else(|| panic!("bad wall_ms= in events.log line {line:?}"));
    let name = p
        .next()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| panic!("no event in {line:?}"))
        .to_string();
    Ev {
        t,
        wall,
        name,
        args: p.next().unwrap_or("").to_string(),
    }
}

/// Messages behind the matching lines: refused traffic is logged in aggregate, `count=N`.
pub fn count(ev: &[Ev], name: &str, args: &str) -> usize {
    ev.iter()
        .filter(|e| e.is(name, args))
        .map(|e| {
            e.args
                .split_whitespace()
                .find_map(|w| w.strip_prefix("count=")?.parse().ok())
                .unwrap_or(1)
        })
        .sum()
}

pub fn read_events(dir: &Path) -> Vec<Ev> {
    let text = std::fs::read_to_string(dir.join("events.log"))
        .unwrap_or_else(|e| panic!("{}/events.log: {e}", dir.display()));
    text.lines()
        .filter(|l| !l.is_empty())
        .map(parse_ev)
        .collect()
}

/// The events, one per line, for assertion messages (edge events left out: there are many).
pub fn show_events(ev: &[Ev]) -> String {
    ev.iter()
        .filter(|e| !e.name.starts_with("edge_"))
        .map(|e| format!("  t={:.3} wall={} {} {}\n", e.t, e.wall, e.name, e.args))
        .collect()
}

/// A run's `summary.toml` read by the one reader (`Summary::read`: a file it rejects fails
/// the test with its line), as the TOML table it writes back: the tests index it as the file.
pub fn read_summary(dir: &Path) -> toml::Table {
    let s = summary(dir);
    let text = s.to_toml();
    text.parse()
        .unwrap_or_else(|e| panic!("the summary writes back as TOML: {e}\n{text}"))
}

/// A run's `summary.toml`, typed.
pub fn summary(dir: &Path) -> skein_core::summary::Summary {
    let p = dir.join("summary.toml");
    skein_core::summary::Summary::read(&p).unwrap_or_else(|e| panic!("{e}"))
}

pub fn metric(s: &toml::Table, k: &str) -> f64 {
    let v = s
        .get("metrics")
        .and_then(|m| m.get(k))
        .unwrap_or_else(|| panic!("summary [metrics] has no {k}: {s}"));
    v.as_float()
        .or(v.as_integer().map(|i| i as f64))
        .unwrap_or_else(|| panic!("metric {k} = {v} is not a number"))
}

/// `processes.toml` read line by line (`id = pid`), keeping every line: after a restart the
/// same id appears more than once.
pub fn read_pid_lines(path: &Path) -> Vec<(String, i64)> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Vec::new();
    };
    text.lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .filter_map(|l| {
            let (k, v) = l.split_once('=')?;
            Some((k.trim().to_string(), v.trim().parse().ok()?))
        })
        .collect()
}

/// `kill -0 pid` succeeds and the process is not a zombie (a zombie has exited; it only
/// waits for its parent to reap it).
pub fn pid_alive(pid: i64) -> bool {
    if pid <= 1 {
        return false;
    }
    // SAFETY: signal 0 only checks for existence.
    if unsafe { libc::kill(pid as libc::pid_t, 0) } != 0 {
        return false;
    }
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // state is the field after the parenthesised command name
        Ok(s) => !s
            .rsplit_once(')')
            .is_some_and(|(_, rest)| matches!(rest.trim_start().chars().next(), Some('Z' | 'X'))),
        Err(_) => false,
    }
}

pub fn signal(pid: i64, sig: libc::c_int) -> bool {
    // SAFETY: kill(2) on a pid read from this test's own run's processes.toml.
    unsafe { libc::kill(pid as libc::pid_t, sig) == 0 }
}

pub fn find_on_path(name: &str) -> Option<PathBuf> {
    std::env::split_paths(&std::env::var_os("PATH")?)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

/// `metrics.csv`: header and the complete rows (a partial last line, as a killed world can
/// leave, is left out).
pub struct Metrics {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
    /// Lines that were dropped as incomplete.
    pub partial: usize,
}

impl Metrics {
    pub fn read(dir: &Path) -> Self {
        let p = dir.join("metrics.csv");
        let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let mut lines: Vec<&str> = text.split('\n').collect();
        // The text after the last '\n' is either empty or an unfinished row.
        let last = lines.pop().unwrap_or("");
        // (even if it has every field: the last one may be cut short)
        let partial = usize::from(!last.is_empty());
        let mut it = lines.into_iter();
        let header: Vec<String> = it
            .next()
            .unwrap_or_else(|| panic!("{}: no header line", p.display()))
            .split(',')
            .map(str::to_string)
            .collect();
        let mut rows = Vec::new();
        for (k, l) in it.enumerate() {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(
                f.len(),
                header.len(),
                "metrics.csv row {k} has {} fields, header {}",
                f.len(),
                header.len()
            );
            rows.push(
                f.iter()
                    .map(|s| {
                        s.parse::<f64>()
                            .unwrap_or_else(|_| panic!("metrics.csv row {k}: {s:?} not a number"))
                    })
                    .collect(),
            );
        }
        Metrics {
            header,
            rows,
            partial,
        }
    }
    pub fn col(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("metrics.csv has no column {name}"))
    }
    pub fn column(&self, name: &str) -> Vec<f64> {
        let c = self.col(name);
        self.rows.iter().map(|r| r[c]).collect()
    }
}

/// `run.toml`: how to join the run by hand.
pub struct RunInfo {
    pub run_id: String,
    pub zenoh: String,
    pub lowlatency: bool,
}

pub fn read_run_info(dir: &Path) -> RunInfo {
    let p = dir.join("run.toml");
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let t: toml::Table = text
        .parse()
        .unwrap_or_else(|e| panic!("run.toml parses: {e}\n{text}"));
    RunInfo {
        run_id: t["run_id"].as_str().expect("run_id").to_string(),
        zenoh: t["zenoh"].as_str().expect("zenoh").to_string(),
        lowlatency: t["lowlatency"].as_bool().expect("lowlatency"),
    }
}

/// `skein inject …` against a running run; `creds` = (user, password).
pub fn inject(
    info: &RunInfo,
    target: &str,
    index: u16,
    kind: &str,
    count: u32,
    seconds: f64,
    creds: Option<(&str, &str)>,
) -> Out {
    let mut extra: Vec<String> = Vec::new();
    if let Some((u, p)) = creds {
        extra.extend(["--user".into(), u.into(), "--password".into(), p.into()]);
    }
    inject_with(
        info,
        &info.zenoh,
        target,
        index,
        kind,
        count,
        seconds,
        &extra,
    )
}

/// [`inject`] on `endpoint` with more flags (`--tls-dir`, `--tls-as`).
#[allow(clippy::too_many_arguments)]
pub fn inject_with(
    info: &RunInfo,
    endpoint: &str,
    target: &str,
    index: u16,
    kind: &str,
    count: u32,
    seconds: f64,
    extra: &[String],
) -> Out {
    let idx = index.to_string();
    let cnt = count.to_string();
    let secs = seconds.to_string();
    let mut args = vec![
        "inject",
        "--zenoh-connect",
        endpoint,
        "--run-id",
        &info.run_id,
        "--target",
        target,
        "--index",
        &idx,
        "--kind",
        kind,
        "--count",
        &cnt,
        "--seconds",
        &secs,
    ];
    if info.lowlatency {
        args.push("--lowlatency");
    }
    args.extend(extra.iter().map(String::as_str));
    run(&args, Duration::from_secs_f64(seconds + 20.0))
}

/// `N` from a `<word> N` line of `skein inject`'s output.
pub fn inject_count(o: &Out, word: &str) -> Option<u64> {
    o.stdout.lines().find_map(|l| {
        l.trim()
            .strip_prefix(&format!("{word} "))?
            .trim()
            .parse()
            .ok()
    })
}

/// A `skein run` in the background. Dropping it kills the launcher and every child still
/// listed in processes.toml, so a failed assertion leaves nothing running.
pub struct BgRun {
    child: Option<Child>,
    pub out: PathBuf,
    pub t0: Instant,
}

impl BgRun {
    pub fn start(mut cmd: Command, out: &Path) -> Self {
        let child = cmd.spawn().expect("spawn skein run");
        BgRun {
            child: Some(child),
            out: out.to_path_buf(),
            t0: Instant::now(),
        }
    }

    pub fn launcher_pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// Wait until processes.toml lists `n` processes; returns them.
    pub fn wait_processes(&mut self, n: usize, timeout: Duration) -> Vec<(String, i64)> {
        let t = Instant::now();
        loop {
            let p = read_pid_lines(&self.out.join("processes.toml"));
            if p.len() >= n {
                return p;
            }
            if let Some(st) = self
                .child
                .as_mut()
                .and_then(|c| c.try_wait().ok().flatten())
            {
                panic!("launcher exited ({st}) before processes.toml had {n} entries");
            }
            assert!(
                t.elapsed() < timeout,
                "processes.toml never had {n} entries"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Wait until the world is visibly stepping: metrics.csv has data rows (it is flushed
    /// every 0.5 s, so the run is then some seconds of sim time in).
    pub fn wait_stepping(&mut self, timeout: Duration) {
        let t = Instant::now();
        loop {
            let rows = std::fs::read_to_string(self.out.join("metrics.csv"))
                .map_or(0, |m| m.lines().count());
            if rows > 2 {
                return;
            }
            if let Some(st) = self
                .child
                .as_mut()
                .and_then(|c| c.try_wait().ok().flatten())
            {
                panic!("launcher exited ({st}) before the world started stepping");
            }
            assert!(t.elapsed() < timeout, "the world never started stepping");
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Whether the launcher has exited (without reaping it: `finish` does).
    pub fn launcher_running(&mut self) -> bool {
        self.child
            .as_mut()
            .is_some_and(|c| c.try_wait().ok().flatten().is_none())
    }

    /// Wait for the launcher to exit, at most `timeout`.
    pub fn finish(&mut self, timeout: Duration) -> Out {
        let child = self.child.take().expect("finish called once");
        wait(child, timeout)
    }
}

impl Drop for BgRun {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
        for (_, pid) in read_pid_lines(&self.out.join("processes.toml")) {
            let ours = std::fs::read_to_string(format!("/proc/{pid}/cmdline"))
                .is_ok_and(|c| c.contains("skein"));
            if ours && pid_alive(pid) {
                signal(pid, libc::SIGKILL);
            }
        }
    }
}

/// `skein run` on hover8 (+ `extra` scenario text, e.g. `[[faults]]`) in the background,
/// output in `<dir>/out`: `--no-plots` always, `--no-recording` unless `recording`, then
/// `args`; `env` is set for the launcher (its children inherit it).
pub fn start_hover8(
    dir: &TempDir,
    extra: &str,
    duration: f64,
    recording: bool,
    args: &[&str],
    env: &[(&str, &str)],
) -> BgRun {
    let scn = dir.write("scenario.toml", &hover8_with(extra));
    let out = dir.join("out");
    let (s, o, d) = (
        scn.display().to_string(),
        out.display().to_string(),
        duration.to_string(),
    );
    let mut a = vec!["run", &s, "--duration", &d, "--no-plots", "--out", &o];
    if !recording {
        a.push("--no-recording");
    }
    a.extend_from_slice(args);
    let mut c = skein(&a);
    for (k, v) in env {
        c.env(k, v);
    }
    BgRun::start(c, &out)
}

/// The real rerun CLI: `rerun` on PATH, or rerun-sdk 0.36.3 installed by pip (binary only,
/// `--no-deps`) into the target dir once and reused. A test that checks a recording never
/// passes without checking it: if neither works it fails, saying how to install it.
#[allow(dead_code)]
pub fn rerun_cli() -> PathBuf {
    static CLI: std::sync::OnceLock<Result<PathBuf, String>> = std::sync::OnceLock::new();
    CLI.get_or_init(|| {
        if let Some(p) = find_on_path("rerun") {
            return Ok(p);
        }
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("rerun-sdk-0.36.3");
        let bin = dir.join("rerun_sdk/rerun_cli/rerun");
        if !bin.is_file() {
            // Install beside, then rename: a half-finished install is never taken for one.
            let tmp = dir.with_extension(format!("part{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&tmp);
            let out = std::process::Command::new("python3")
                .args(["-m", "pip", "install", "-q", "--no-deps", "--target"])
                .arg(&tmp)
                .arg("rerun-sdk==0.36.3")
                .output()
                .map_err(|e| format!("python3 -m pip: {e}"))?;
            if !out.status.success() {
                return Err(String::from_utf8_lossy(&out.stderr).into_owned());
            }
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::rename(&tmp, &dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        // Never let the CLI phone home: no packet leaves loopback.
        let _ = std::process::Command::new(&bin)
            .args(["analytics", "disable"])
            .output();
        Ok(bin)
    })
    .clone()
    .unwrap_or_else(|e| {
        panic!(
            "the recording checks need the rerun CLI: `pip install rerun-sdk==0.36.3` \
             (automatic install into the target dir failed: {e})"
        )
    })
}

/// `rerun rrd stats` on a recording with the real rerun CLI: asserts it succeeds and returns
/// its text with `num_chunks` and `num_entity_paths` (digits only, since the CLI groups
/// thousands as `2 229`).
#[allow(dead_code)]
pub fn rrd_stats(rrd: &Path) -> (String, u64, u64) {
    let rerun = rerun_cli();
    let out = std::process::Command::new(rerun)
        .args(["rrd", "stats"])
        .arg(rrd)
        .env("RUST_LOG", "warn")
        .output()
        .expect("run rerun rrd stats");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "rerun rrd stats failed:\n{text}");
    let stat = |key: &str| -> u64 {
        text.lines()
            .find(|l| l.trim_start().starts_with(&format!("{key} =")))
            .and_then(|l| {
                l.split('=')
                    .nth(1)?
                    .chars()
                    .filter(char::is_ascii_digit)
                    .collect::<String>()
                    .parse()
                    .ok()
            })
            .unwrap_or_else(|| panic!("{key} in:\n{text}"))
    };
    let (c, p) = (stat("num_chunks"), stat("num_entity_paths"));
    (text, c, p)
}

/// `id`'s formation error never exceeds `limit` metres over the whole run (it was not hijacked).
#[allow(dead_code)]
pub fn assert_stays_in_formation(out: &Path, id: &str, limit: f64) {
    let m = Metrics::read(out);
    let max = m
        .column(&format!("{id}.formation_error"))
        .iter()
        .copied()
        .fold(0.0, f64::max);
    println!("{id} formation error max {max:.3} m");
    assert!(max < limit, "{id} formation error reached {max} m");
}

/// A shipped scenario with edits, written into `dir` as `name`: its topology path (relative to
/// the shipped file) is made absolute, then each `(from, to)` replaces the first `from`, which
/// must be there.
#[allow(dead_code)]
pub fn scenario_variant(
    dir: &TempDir,
    shipped: &str,
    name: &str,
    edits: &[(&str, &str)],
) -> PathBuf {
    let path = root().join(shipped);
    let mut src = std::fs::read_to_string(&path).expect("read shipped scenario");
    let line = src
        .lines()
        .find(|l| l.starts_with("file = \"../../topologies/"))
        .expect("a [topology] file line")
        .to_string();
    let rel = line.trim_start_matches("file = \"").trim_end_matches('"');
    let topo = path.parent().unwrap().join(rel);
    src = src.replacen(
        &line,
        &format!("file = {:?}", topo.display().to_string()),
        1,
    );
    // Every other file the scenario names (phase topologies, terrain) relative to it.
    let here = path.parent().unwrap().display().to_string();
    src = src.replace("= \"../../", &format!("= \"{here}/../../"));
    if let Some(l) = src.lines().find(|l| l.starts_with("terrain = \"")) {
        let rel = l.trim_start_matches("terrain = \"").trim_end_matches('"');
        if !rel.starts_with('/') {
            let abs = format!("terrain = {:?}", format!("{here}/{rel}"));
            src = src.replacen(&l.to_string(), &abs, 1);
        }
    }
    for (from, to) in edits {
        assert!(src.contains(from), "{shipped}: no {from:?} to edit");
        src = src.replacen(from, to, 1);
    }
    dir.write(name, &src)
}

/// `skein run <scenario> --inproc` for `duration` s (whole scenario when `None`) into `out`,
/// without plots or recording.
#[allow(dead_code)]
pub fn run_inproc(scn: &Path, out: &Path, duration: Option<&str>) -> Out {
    let (s, o) = (scn.display().to_string(), out.display().to_string());
    let mut a = vec![
        "run",
        &s,
        "--inproc",
        "--no-plots",
        "--no-recording",
        "--out",
        &o,
    ];
    if let Some(d) = duration {
        a.extend(["--duration", d]);
    }
    run(&a, Duration::from_secs(300))
}

/// `skein check` on `p` exits 2 and names `field` and the file's line.
#[allow(dead_code)]
pub fn assert_check_fails(p: &Path, field: &str) {
    let o = run(
        &["check", &p.display().to_string()],
        Duration::from_secs(30),
    );
    assert_eq!(o.code, Some(2), "{field}: {}", o.describe());
    let file = p.file_name().unwrap().to_string_lossy();
    assert!(
        o.stderr.contains(field) && o.stderr.contains(&format!("{file}:")),
        "{field}: {}",
        o.stderr
    );
}

/// Run `scn` distributed and in-process (no plots, no recording), assert both exit 0 with
/// byte-identical `metrics.csv`, and return their run folders and the metrics text.
#[allow(dead_code)]
pub fn distributed_equals_inproc(scn: &str, tag: &str) -> (TempDir, TempDir, String) {
    let (a, b) = (
        TempDir::new(&format!("{tag}-dist")),
        TempDir::new(&format!("{tag}-inproc")),
    );
    let (pa, pb) = (
        a.path().display().to_string(),
        b.path().display().to_string(),
    );
    let base = ["run", scn, "--no-plots", "--no-recording", "--out"];
    let oa = run(
        &[&base[..], &[pa.as_str()]].concat(),
        Duration::from_secs(120),
    );
    let ob = run(
        &[&base[..], &[pb.as_str(), "--inproc"]].concat(),
        Duration::from_secs(120),
    );
    assert_eq!(oa.code, Some(0), "{scn} distributed: {}", oa.describe());
    assert_eq!(ob.code, Some(0), "{scn} in-process: {}", ob.describe());
    let ma = std::fs::read_to_string(a.join("metrics.csv")).unwrap();
    let mb = std::fs::read_to_string(b.join("metrics.csv")).unwrap();
    assert!(ma == mb, "{scn}: distributed and in-process metrics differ");
    (a, b, ma)
}

//! `skein run --secure`: zenoh user/password authentication and per-agent access control.
//! A client without credentials cannot join; agent uav5's credentials can neither command
//! uav3 nor read uav3's state, but can read uav5's own state and publish on uav5's own
//! command key (proving the credentials work); and lockstep stays deterministic under
//! `--secure`.

mod common;

use std::collections::HashMap;
use std::path::Path;
use std::time::Duration;

use common::{
    assert_stays_in_formation, count, heavy_lock, inject, inject_count, inject_with, metric,
    read_events, read_run_info, read_summary, show_events, start_hover8, Out, TempDir,
};

/// `<out>/secure-dictionary.txt`: `user:password` lines.
fn passwords(out: &Path) -> HashMap<String, String> {
    let p = out.join("secure-dictionary.txt");
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    text.lines()
        .filter_map(|l| l.split_once(':'))
        .map(|(u, p)| (u.to_string(), p.to_string()))
        .collect()
}

#[test]
fn secure_access_control() {
    let _g = heavy_lock();
    let dir = TempDir::new("secure-acl");
    let mut r = start_hover8(&dir, "", 100.0, false, &["--secure"], &[]);
    r.wait_processes(10, Duration::from_secs(30));
    r.wait_stepping(Duration::from_secs(30));
    let info = read_run_info(&r.out);
    assert!(!info.lowlatency, "--secure runs without lowlatency");
    let pw = passwords(&r.out);
    for u in (1..=8)
        .map(|i| format!("uav{i}"))
        .chain(["world", "leader", "launcher"].map(String::from))
    {
        assert!(
            pw.get(&u).is_some_and(|p| p.len() >= 16),
            "secure-dictionary.txt has a password for {u}: {pw:?}"
        );
    }
    let p5 = pw["uav5"].clone();
    let uav5 = Some(("uav5", p5.as_str()));

    // All at once: the run lasts some seconds of wall time only.
    let (a, b, b_own, c3, c5) = std::thread::scope(|s| {
        let info = &info;
        let a = s.spawn(move || inject(info, "uav3", 2, "spoof", 20, 2.0, None));
        let b = s.spawn(move || inject(info, "uav3", 2, "spoof", 20, 2.0, uav5));
        let b_own = s.spawn(move || inject(info, "uav5", 4, "spoof", 20, 2.0, uav5));
        let c3 = s.spawn(move || inject(info, "uav3", 2, "eavesdrop", 0, 1.5, uav5));
        let c5 = s.spawn(move || inject(info, "uav5", 4, "eavesdrop", 0, 1.5, uav5));
        let j = |h: std::thread::ScopedJoinHandle<'_, Out>| h.join().expect("inject thread");
        (j(a), j(b), j(b_own), j(c3), j(c5))
    });
    for (what, o) in [
        ("no credentials", &a),
        ("uav5 -> cmd/uav3", &b),
        ("uav5 -> cmd/uav5", &b_own),
        ("uav5 reads state/uav3", &c3),
        ("uav5 reads state/uav5", &c5),
    ] {
        assert_eq!(o.code, Some(0), "inject ({what}): {}", o.describe());
        println!(
            "inject ({what}): {}",
            o.stdout.lines().last().unwrap_or("<nothing>")
        );
    }
    assert!(
        r.launcher_running(),
        "the run ended before the injections were done: the test would prove nothing"
    );
    let o = r.finish(Duration::from_secs(90));
    assert!(!o.timed_out, "{}", o.describe());
    assert!(matches!(o.code, Some(0) | Some(1)), "{}", o.describe());
    let ev = read_events(&r.out);
    let all = || format!("{}\n{}", show_events(&ev), o.describe());

    // (a) no credentials: refused, or whatever it sent never reached the world.
    assert!(
        a.stdout.contains("connect_refused") || inject_count(&a, "sent").is_some(),
        "inject without credentials: {}",
        a.describe()
    );
    // (b) uav5's credentials on uav3's command key: sent, but the router's ACL drops it.
    assert_eq!(
        inject_count(&b, "sent"),
        Some(20),
        "uav5 -> cmd/uav3: {}",
        b.describe()
    );
    assert_eq!(
        count(&ev, "command_rejected", "uav3"),
        0,
        "nothing forged for uav3 reached the world:\n{}",
        all()
    );
    // Control: the same credentials on uav5's own key do reach the world (and fail the tag).
    assert_eq!(
        inject_count(&b_own, "sent"),
        Some(20),
        "{}",
        b_own.describe()
    );
    assert_eq!(
        count(&ev, "command_rejected", "uav5 not_from_agent"),
        20,
        "uav5's credentials work on cmd/uav5, so the world rejects 20 untagged commands:\n{}",
        all()
    );
    // (c) uav5 cannot read uav3's state, but reads its own.
    assert_eq!(
        inject_count(&c3, "received"),
        Some(0),
        "uav5 read state/uav3: {}",
        c3.describe()
    );
    let own = inject_count(&c5, "received").unwrap_or(0);
    assert!(
        own > 0,
        "uav5 read nothing of state/uav5: {}",
        c5.describe()
    );

    // uav3 unaffected: no loss, in formation throughout.
    let s = read_summary(&r.out);
    assert_eq!(metric(&s, "agents_alive"), 8.0, "{}", all());
    assert_eq!(metric(&s, "commands_unauthenticated"), 20.0, "{}", all());
    assert_eq!(metric(&s, "commands_rejected"), 0.0, "{}", all());
    assert_stays_in_formation(&r.out, "uav3", 10.0);
}

/// `--secure --tls`: mutual TLS with a per-run CA and a certificate per process; access
/// control keyed on the certificate's common name. A client with no certificate is refused,
/// uav5's certificate can neither command uav3 nor read its state (but works on its own
/// keys), and a plain-TCP client cannot connect to the TLS endpoint at all.
#[test]
fn tls_access_control() {
    let _g = heavy_lock();
    let dir = TempDir::new("secure-tls");
    let mut r = start_hover8(&dir, "", 100.0, false, &["--tls"], &[]);
    r.wait_processes(10, Duration::from_secs(30));
    r.wait_stepping(Duration::from_secs(30));
    let info = read_run_info(&r.out);
    assert!(info.zenoh.starts_with("tls/127.0.0.1:"), "{}", info.zenoh);
    let tls = r.out.join("tls");
    for id in ["world", "leader", "launcher", "router", "uav3", "uav5"] {
        use std::os::unix::fs::PermissionsExt as _;
        let key = tls.join(format!("{id}.key"));
        let mode = std::fs::metadata(&key)
            .unwrap_or_else(|e| panic!("{}: {e}", key.display()))
            .permissions()
            .mode();
        assert_eq!(
            mode & 0o077,
            0,
            "{} is readable by its owner only",
            key.display()
        );
        assert!(tls.join(format!("{id}.pem")).is_file());
    }
    assert!(
        !r.out.join("secure-dictionary.txt").exists(),
        "no passwords in a TLS run"
    );
    let dir_arg = tls.display().to_string();
    let as5 = vec![
        "--tls-dir".to_string(),
        dir_arg.clone(),
        "--tls-as".into(),
        "uav5".into(),
    ];
    let ca_only = vec!["--tls-dir".to_string(), dir_arg.clone()];
    let plain_ep = info.zenoh.replacen("tls/", "tcp/", 1);
    let (a, b, b_own, c3, c5, d) = std::thread::scope(|s| {
        let (info, as5, ca_only, plain_ep) = (&info, &as5, &ca_only, &plain_ep);
        let ep = &info.zenoh;
        let a = s.spawn(move || inject_with(info, ep, "uav3", 2, "spoof", 20, 2.0, ca_only));
        let b = s.spawn(move || inject_with(info, ep, "uav3", 2, "spoof", 20, 2.0, as5));
        let b_own = s.spawn(move || inject_with(info, ep, "uav5", 4, "spoof", 20, 2.0, as5));
        let c3 = s.spawn(move || inject_with(info, ep, "uav3", 2, "eavesdrop", 0, 1.5, as5));
        let c5 = s.spawn(move || inject_with(info, ep, "uav5", 4, "eavesdrop", 0, 1.5, as5));
        let d = s.spawn(move || inject_with(info, plain_ep, "uav3", 2, "spoof", 20, 2.0, &[]));
        let j = |h: std::thread::ScopedJoinHandle<'_, Out>| h.join().expect("inject thread");
        (j(a), j(b), j(b_own), j(c3), j(c5), j(d))
    });
    for (what, o) in [
        ("no certificate", &a),
        ("uav5 -> cmd/uav3", &b),
        ("uav5 -> cmd/uav5", &b_own),
        ("uav5 reads state/uav3", &c3),
        ("uav5 reads state/uav5", &c5),
        ("plain TCP", &d),
    ] {
        assert_eq!(o.code, Some(0), "inject ({what}): {}", o.describe());
        println!(
            "inject ({what}): {}",
            o.stdout.lines().last().unwrap_or("<nothing>")
        );
    }
    assert!(
        r.launcher_running(),
        "the run ended before the injections were done: the test would prove nothing"
    );
    let o = r.finish(Duration::from_secs(90));
    assert!(!o.timed_out, "{}", o.describe());
    assert!(matches!(o.code, Some(0) | Some(1)), "{}", o.describe());
    let ev = read_events(&r.out);
    let all = || format!("{}\n{}", show_events(&ev), o.describe());
    assert!(
        a.stdout.contains("connect_refused"),
        "a client with no certificate is refused: {}",
        a.describe()
    );
    assert!(
        d.stdout.contains("connect_refused"),
        "a plain-TCP client cannot connect to the TLS endpoint: {}",
        d.describe()
    );
    assert_eq!(inject_count(&b, "sent"), Some(20), "{}", b.describe());
    assert_eq!(
        count(&ev, "command_rejected", "uav3"),
        0,
        "nothing uav5 sent on cmd/uav3 reached the world:\n{}",
        all()
    );
    assert_eq!(
        inject_count(&b_own, "sent"),
        Some(20),
        "{}",
        b_own.describe()
    );
    assert_eq!(
        count(&ev, "command_rejected", "uav5 not_from_agent"),
        20,
        "uav5's certificate works on cmd/uav5 (the world rejects 20 untagged commands):\n{}",
        all()
    );
    assert_eq!(
        inject_count(&c3, "received"),
        Some(0),
        "uav5 read state/uav3: {}",
        c3.describe()
    );
    assert!(
        inject_count(&c5, "received").unwrap_or(0) > 0,
        "uav5 reads its own state with its certificate: {}",
        c5.describe()
    );
    let s = read_summary(&r.out);
    assert_eq!(metric(&s, "agents_alive"), 8.0, "{}", all());
    assert_eq!(metric(&s, "commands_rejected"), 0.0, "{}", all());
    assert_stays_in_formation(&r.out, "uav3", 10.0);
}

/// (d) Lockstep determinism holds under `--secure`: same seed and duration, byte-identical
/// metrics.csv with and without it.
#[test]
fn secure_is_deterministic() {
    let _g = heavy_lock();
    let run = |secure: bool| {
        let dir = TempDir::new(if secure { "secure-det" } else { "plain-det" });
        let mut args = vec!["--seed", "11"];
        if secure {
            args.push("--secure");
        }
        let mut r = start_hover8(&dir, "", 5.0, false, &args, &[]);
        let o = r.finish(Duration::from_secs(60));
        assert!(!o.timed_out, "{}", o.describe());
        assert!(matches!(o.code, Some(0) | Some(1)), "{}", o.describe());
        let m = std::fs::read_to_string(r.out.join("metrics.csv"))
            .unwrap_or_else(|e| panic!("metrics.csv: {e}\n{}", o.describe()));
        (
            m,
            secure.then(|| r.out.join("secure-dictionary.txt").exists()),
        )
    };
    let (plain, _) = run(false);
    let (secure, dict) = run(true);
    assert_eq!(dict, Some(true), "the --secure run wrote its dictionary");
    assert_eq!(plain.lines().count(), 501, "header + 500 ticks");
    if plain != secure {
        let (k, (a, b)) = plain
            .lines()
            .zip(secure.lines())
            .enumerate()
            .find(|(_, (a, b))| a != b)
            .unwrap_or((0, ("<length>", "<length>")));
        panic!("metrics.csv differs at line {k}:\nplain:  {a}\nsecure: {b}");
    }
}

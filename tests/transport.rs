//! The Unix-domain-socket transport of one machine (`skein run --transport unixsock`): a run on
//! it is bit-identical to the in-process run, and its endpoint goes to run.toml. (Its fault
//! detection is `kill_detection_latency_unixsock` in faults.rs.)

mod common;

use std::time::Duration;

use common::{read_run_info, run, TempDir};

#[test]
fn unixsock_run_equals_inproc() {
    let (a, b) = (TempDir::new("uds-dist"), TempDir::new("uds-inproc"));
    let scn = common::root().join("scenarios/demo/hover8.toml");
    let scn = scn.display().to_string();
    let (pa, pb) = (
        a.path().display().to_string(),
        b.path().display().to_string(),
    );
    let base = [
        "run",
        scn.as_str(),
        "--duration",
        "20",
        "--no-plots",
        "--no-recording",
        "--out",
    ];
    let oa = run(
        &[&base[..], &[pa.as_str(), "--transport", "unixsock"]].concat(),
        Duration::from_secs(120),
    );
    let ob = run(
        &[&base[..], &[pb.as_str(), "--inproc"]].concat(),
        Duration::from_secs(120),
    );
    // 20 s of the 90 s mission fails its end-of-mission criteria: exit 1, not an error.
    assert!(
        matches!(oa.code, Some(0 | 1)),
        "unixsock: {}",
        oa.describe()
    );
    assert!(
        matches!(ob.code, Some(0 | 1)),
        "in-process: {}",
        ob.describe()
    );
    let info = read_run_info(a.path());
    assert!(info.zenoh.starts_with("unixsock-stream/"), "{}", info.zenoh);
    let sock = info.zenoh.trim_start_matches("unixsock-stream/");
    assert!(
        !std::path::Path::new(sock).exists(),
        "the launcher removes {sock} at the end"
    );
    let ma = std::fs::read_to_string(a.join("metrics.csv")).unwrap();
    let mb = std::fs::read_to_string(b.join("metrics.csv")).unwrap();
    assert!(ma.lines().count() > 1900, "20 s of rows");
    assert!(ma == mb, "unixsock and in-process metrics differ");
}

//! `skein reproduce`: the shipped claims file is consistent with the repository (every shipped
//! scenario is run, every claim reads a run that exists), and a claims file that is not
//! fails with a message that names what is wrong. The full `--quick` report runs in .ci/run.

mod common;

use std::time::Duration;

use common::TempDir;

#[test]
fn shipped_claims_file_covers_every_scenario() {
    let o = common::run(&["reproduce", "--dry-run"], Duration::from_secs(120));
    assert_eq!(o.code, Some(0), "{}", o.describe());
    assert!(
        o.stdout.contains("the claims file is consistent"),
        "{}",
        o.describe()
    );
    // Every topology-study graph runs over several seeds.
    for g in ["line", "circle", "square", "triangle", "full"] {
        assert!(
            o.stdout.contains(&format!("topology-linear/{g}/seed-5")),
            "{}",
            o.describe()
        );
    }
}

#[test]
fn a_claim_on_a_run_that_is_not_run_is_refused() {
    let d = TempDir::new("claims");
    let dir = d.path().join("docs").join("reproduction");
    std::fs::create_dir_all(&dir).unwrap();
    let src = std::fs::read_to_string("docs/reproduction/claims.toml").unwrap();
    let bad = format!(
        "{src}\n[[claims]]\nid = \"ghost\"\nsection = \"-\"\nsays = \"-\"\nholds = \"nosuchrun:x < 1\"\n"
    );
    let f = dir.join("claims.toml");
    std::fs::write(&f, bad).unwrap();
    // Scenario paths are relative to the claims file's repository: link the real one in.
    std::os::unix::fs::symlink(
        std::fs::canonicalize("scenarios").unwrap(),
        d.path().join("scenarios"),
    )
    .unwrap();
    std::os::unix::fs::symlink(
        std::fs::canonicalize("topologies").unwrap(),
        d.path().join("topologies"),
    )
    .unwrap();
    let o = common::run(
        &[
            "reproduce",
            "--dry-run",
            "--claims",
            &f.display().to_string(),
        ],
        Duration::from_secs(120),
    );
    assert_ne!(o.code, Some(0), "{}", o.describe());
    assert!(
        o.stderr.contains("ghost") && o.stderr.contains("nosuchrun"),
        "{}",
        o.describe()
    );
}

//! TLS material for `--secure --tls`: a certificate authority of the run's own and, per
//! process, a certificate whose common name is the process's id (`world`, `leader`, `uav3`,
//! `router`, `launcher`), signed by it. zenoh's mutual TLS checks every link against the CA
//! and its access control grants by common name, so uav3's certificate grants exactly uav3's
//! keys. `skein certs` writes the same files for processes started by hand on several hosts.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use rcgen::{BasicConstraints, CertificateParams, DnType, IsCa, KeyPair, KeyUsagePurpose};
use skein_core::bus::TlsFiles;

/// The files of process `id` in a certificate folder.
pub fn files(dir: &Path, id: &str) -> TlsFiles {
    TlsFiles {
        ca: dir.join("ca.pem"),
        cert: dir.join(format!("{id}.pem")),
        key: dir.join(format!("{id}.key")),
    }
}

/// Write `ca.pem` and `<id>.pem` / `<id>.key` for every id into `dir` (keys readable by
/// the owner only). The CA's own key is not kept: no certificate can be added to a run later.
pub fn generate(dir: &Path, ids: &[String]) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let ca_key = KeyPair::generate().context("generating the CA key")?;
    let mut ca = CertificateParams::new(Vec::<String>::new())?;
    ca.distinguished_name
        .push(DnType::CommonName, "skein run CA");
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    let ca_cert = ca.self_signed(&ca_key).context("signing the CA")?;
    write(&dir.join("ca.pem"), ca_cert.pem().as_bytes(), 0o644)?;
    for id in ids {
        if id.is_empty()
            || !id
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_".contains(c))
        {
            bail!("certificate for {id:?}: ids are letters, digits, '-' and '_'");
        }
        let key = KeyPair::generate()?;
        // The name in the certificate is not checked against the address (hosts are IPs
        // the CA never saw): `localhost` keeps rustls' parser happy.
        let mut p = CertificateParams::new(vec!["localhost".to_string()])?;
        p.distinguished_name.push(DnType::CommonName, id.as_str());
        let cert = p
            .signed_by(&key, &ca_cert, &ca_key)
            .with_context(|| format!("signing {id}'s certificate"))?;
        let f = files(dir, id);
        write(&f.cert, cert.pem().as_bytes(), 0o644)?;
        write(&f.key, key.serialize_pem().as_bytes(), 0o600)?;
    }
    Ok(())
}

fn write(p: &PathBuf, bytes: &[u8], mode: u32) -> Result<()> {
    use std::io::Write as _;
    use std::os::unix::fs::OpenOptionsExt as _;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(mode)
        .open(p)
        .with_context(|| format!("writing {}", p.display()))?;
    f.write_all(bytes)
        .with_context(|| format!("writing {}", p.display()))
}

/// Every process of a scenario, and the routers between them.
pub fn ids(scn: &skein_core::scenario::Scenario) -> Vec<String> {
    scn.topology
        .nodes
        .iter()
        .cloned()
        .chain(["world", "leader", "launcher", "router"].map(String::from))
        .collect()
}

#[derive(Args, Debug, Clone)]
pub struct CertsArgs {
    /// The scenario whose processes get a certificate each.
    #[arg(long)]
    pub scenario: PathBuf,
    /// Folder for ca.pem and <id>.pem / <id>.key (copy each host the CA and its own pair).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(a: CertsArgs) -> Result<u8> {
    let scn = crate::procs::load(&a.scenario, None)?;
    let ids = ids(&scn);
    generate(&a.out, &ids)?;
    println!(
        "wrote ca.pem and a certificate per process ({}) to {}",
        ids.join(", "),
        a.out.display()
    );
    Ok(0)
}

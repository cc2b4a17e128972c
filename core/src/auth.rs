//! Sender identity for commands. Zenoh carries no sender identity by default, so every agent
//! gets a per-run 128-bit key from the launcher and tags each command with SipHash-2-4 over
//! (tick, agent, actuator values). The world, which holds every key, ignores a `cmd/<id>` whose
//! tag does not verify: only agent i can command vehicle i. `--secure` adds zenoh's own
//! authentication and access control on top.

use std::collections::BTreeMap;
use std::hash::Hasher;
use std::io::Read;
use std::path::Path;

use siphasher::sip::SipHasher24;

use crate::error::FileError;
use crate::msg::CmdMsg;

/// One agent's key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AgentKey(pub [u64; 2]);

impl AgentKey {
    /// A fresh key from the OS's random source.
    pub fn random() -> std::io::Result<Self> {
        let mut b = [0u8; 16];
        std::fs::File::open("/dev/urandom")?.read_exact(&mut b)?;
        let k0 = u64::from_le_bytes(b[..8].try_into().unwrap_or_default());
        let k1 = u64::from_le_bytes(b[8..].try_into().unwrap_or_default());
        Ok(Self([k0, k1]))
    }

    pub fn to_hex(&self) -> String {
        format!("{:016x}{:016x}", self.0[0], self.0[1])
    }

    pub fn from_hex(s: &str) -> Option<Self> {
        if s.len() != 32 {
            return None;
        }
        Some(Self([
            u64::from_str_radix(&s[..16], 16).ok()?,
            u64::from_str_radix(&s[16..], 16).ok()?,
        ]))
    }

    /// Tag of a command (its own `tag` field excluded).
    pub fn tag(&self, cmd: &CmdMsg) -> u64 {
        let mut h = SipHasher24::new_with_keys(self.0[0], self.0[1]);
        h.write_u64(cmd.tick);
        h.write_u16(cmd.agent);
        for v in cmd.act.values() {
            h.write_u64(v.to_bits());
        }
        if let crate::msg::Request::Release(g) = cmd.request {
            h.write_u8(1);
            h.write_u16(g);
        }
        h.finish()
    }

    pub fn verify(&self, cmd: &CmdMsg) -> bool {
        self.tag(cmd) == cmd.tag
    }
}

/// Read a `secrets.toml` (`<id> = "<32 hex digits>"`).
pub fn load_keys(path: &Path) -> Result<BTreeMap<String, AgentKey>, FileError> {
    let err = |line: Option<usize>, field: &str, message: String| FileError {
        file: path.to_path_buf(),
        line,
        field: field.into(),
        message,
    };
    let src = std::fs::read_to_string(path)
        .map_err(|e| err(None, "-", format!("cannot read file: {e}")))?;
    let t: toml::Table = src
        .parse()
        .map_err(|e: toml::de::Error| err(None, "-", e.to_string()))?;
    let mut out = BTreeMap::new();
    for (id, v) in t {
        let key = v.as_str().and_then(AgentKey::from_hex).ok_or_else(|| {
            err(
                crate::locate::line_of(&src, &id),
                &id,
                "expected a string of 32 hex digits".into(),
            )
        })?;
        out.insert(id, key);
    }
    Ok(out)
}

/// Write keys to `path`, readable by the owner only.
pub fn save_keys(path: &Path, keys: &BTreeMap<String, AgentKey>) -> std::io::Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)?;
    writeln!(f, "# per-run agent command keys; keep private")?;
    for (id, k) in keys {
        writeln!(f, "{id} = \"{}\"", k.to_hex())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{Actuation, WIRE_VERSION};

    #[test]
    fn tags_bind_key_tick_agent_and_values() {
        let k = AgentKey([1, 2]);
        let mut c = CmdMsg {
            version: WIRE_VERSION,
            tick: 5,
            agent: 3,
            act: Actuation::Rotors([1.0; 4]),
            share: crate::msg::ShareMsg {
                version: WIRE_VERSION,
                tick: 5,
                agent: 3,
                pos: [0.0; 3],
                vel: [0.0; 3],
            },
            report: Default::default(),
            request: crate::msg::Request::None,
            tag: 0,
        };
        c.tag = k.tag(&c);
        assert!(k.verify(&c));
        assert!(!AgentKey([1, 3]).verify(&c));
        let mut d = c;
        d.tick = 6;
        assert!(!k.verify(&d));
        let mut e = c;
        e.act = Actuation::Rotors([1.0, 1.0, 1.0, 1.0 + 1e-12]);
        assert!(!k.verify(&e));
        assert_eq!(AgentKey::from_hex(&k.to_hex()), Some(k));
    }
}

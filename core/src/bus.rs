//! Everything that touches zenoh: session configuration (multicast scouting always off,
//! loopback by default), express publishers, callback subscribers and liveliness.
//!
//! Only this module names zenoh types, so a zenoh version bump touches one file.

use serde::Serialize;
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;
use zenoh::Wait;

use crate::error::SkeinError;
use crate::keys::Keys;
use crate::msg::{decode, encode, EndMsg, MAX_MSG};

/// How a process joins the zenoh network.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Role {
    /// Routes for the others and listens on `listen` (the world's embedded endpoint).
    Router,
    /// Connects to `connect` and lets the router route for it.
    Client,
    /// Peer-to-peer; listens on `listen` and connects to `connect`.
    Peer,
}

/// Session settings. Multicast scouting is always disabled.
#[derive(Debug, Clone)]
pub struct BusConfig {
    pub role: Role,
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    /// `transport.unicast.lowlatency = true` and `qos.enabled = false` (must match on both ends).
    pub lowlatency: bool,
    /// User name and password for zenoh's usrpwd authentication.
    pub credentials: Option<(String, String)>,
    /// Router side of `--secure`: the `user:password` dictionary and the access-control
    /// JSON5 object (see [`acl_json5`]).
    pub secure_router: Option<(std::path::PathBuf, String)>,
    /// Give up connecting after this long, ms (`None`: keep retrying).
    pub connect_timeout_ms: Option<u64>,
}

impl BusConfig {
    /// A client of `endpoint` (e.g. `tcp/127.0.0.1:7447`).
    pub fn client(endpoint: &str, lowlatency: bool) -> Self {
        Self {
            role: Role::Client,
            listen: vec![],
            connect: vec![endpoint.to_string()],
            lowlatency,
            credentials: None,
            secure_router: None,
            connect_timeout_ms: None,
        }
    }
    /// A router listening on `endpoint`.
    pub fn router(endpoint: &str, lowlatency: bool) -> Self {
        Self {
            role: Role::Router,
            listen: vec![endpoint.to_string()],
            connect: vec![],
            lowlatency,
            credentials: None,
            secure_router: None,
            connect_timeout_ms: None,
        }
    }

    /// The JSON5 text of the zenoh config; never relies on zenoh's defaults for scouting,
    /// listen or connect endpoints.
    pub fn json5(&self) -> String {
        let mode = match self.role {
            Role::Router => "router",
            Role::Client => "client",
            Role::Peer => "peer",
        };
        let list = |v: &[String]| {
            v.iter()
                .map(|e| format!("{e:?}"))
                .collect::<Vec<_>>()
                .join(",")
        };
        let transport = if self.lowlatency {
            "unicast: { lowlatency: true, qos: { enabled: false } },"
        } else {
            ""
        };
        let auth = match (&self.credentials, &self.secure_router) {
            (_, Some((dict, _))) => format!(
                "auth: {{ usrpwd: {{ user: null, password: null, dictionary_file: {:?} }} }},",
                dict.display().to_string()
            ),
            (Some((u, p)), None) => format!(
                "auth: {{ usrpwd: {{ user: {u:?}, password: {p:?}, dictionary_file: null }} }},"
            ),
            (None, None) => String::new(),
        };
        let acl = match &self.secure_router {
            Some((_, acl)) => format!("access_control: {acl},"),
            None => String::new(),
        };
        format!(
            "{{ mode: {mode:?},
               listen: {{ endpoints: [{}] }},
               connect: {{ endpoints: [{}], timeout_ms: {}, exit_on_failure: true }},
               scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }},
               {acl}
               transport: {{ {transport} {auth} }} }}",
            list(&self.listen),
            list(&self.connect),
            self.connect_timeout_ms.map_or(-1, |t| t as i64),
        )
    }
}

fn bus_err(e: impl std::fmt::Display) -> SkeinError {
    SkeinError::Bus(e.to_string())
}

/// An open zenoh session.
#[derive(Clone)]
pub struct Bus {
    session: zenoh::Session,
}

/// A publisher with its own encode buffer.
pub struct Pub {
    inner: zenoh::pubsub::Publisher<'static>,
    buf: Box<[u8]>,
}

/// What [`Bus::follow_world`] reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WorldSignal {
    Up,
    Ended,
    Lost,
}

/// Keeps a subscription alive; dropping it undeclares.
pub struct Sub {
    _inner: zenoh::pubsub::Subscriber<()>,
}

/// A liveliness token; dropping it (or the process dying) withdraws it.
pub struct Token {
    _inner: zenoh::liveliness::LivelinessToken,
}

/// zenoh's thread pools in every Skein process unless the user sets `ZENOH_RUNTIME`: one
/// worker thread, every pool handed over to it. zenoh's defaults (6 workers: rx 2, tx, app,
/// acc, net) cost a lockstep tick 5.2–6.2 context switches per agent on 2 cores, this 3.2–3.4
/// (README, Benchmark). `ZENOH_RUNTIME='()'` restores zenoh's defaults.
pub const COMPACT_RUNTIME: &str = "(rx: (worker_threads: 1), tx: (handover: rx), \
    app: (handover: rx), net: (handover: rx), acc: (handover: rx))";

/// [`COMPACT_RUNTIME`] for `--secure` runs: with tx and app handed over to rx, zenoh's usrpwd
/// handshake never completes (the clients time out), so only net joins the one rx worker.
pub const COMPACT_SECURE_RUNTIME: &str = "(rx: (worker_threads: 1), net: (handover: rx))";

/// Give zenoh [`COMPACT_RUNTIME`] (or [`COMPACT_SECURE_RUNTIME`]) unless the user set
/// `ZENOH_RUNTIME`. Call it first thing in `main`, before any thread exists: it sets an
/// environment variable, which children inherit, and zenoh builds its pools lazily, from that
/// variable, at the first session.
pub fn init_runtime(secure: bool) {
    if std::env::var_os("ZENOH_RUNTIME").is_none() {
        let v = if secure {
            COMPACT_SECURE_RUNTIME
        } else {
            COMPACT_RUNTIME
        };
        std::env::set_var("ZENOH_RUNTIME", v);
    }
}

impl Bus {
    pub fn open(cfg: &BusConfig) -> Result<Self, SkeinError> {
        let mut extra = cfg.clone();
        if let Some((u, p)) = &cfg.credentials {
            extra.credentials = Some((u.clone(), p.clone()));
        }
        let config = zenoh::Config::from_json5(&extra.json5()).map_err(bus_err)?;
        let session = zenoh::open(config).wait().map_err(bus_err)?;
        Ok(Self { session })
    }

    /// Express, reliable, blocking-congestion publisher: lockstep never loses a message to
    /// batching or to drop-on-congestion.
    pub fn publisher(&self, key: String) -> Result<Pub, SkeinError> {
        let inner = self
            .session
            .declare_publisher(key)
            .express(true)
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(bus_err)?;
        Ok(Pub {
            inner,
            buf: vec![0; MAX_MSG].into_boxed_slice(),
        })
    }

    /// Subscribe with a callback that gets the key and the payload bytes.
    pub fn subscribe<F>(&self, key: String, f: F) -> Result<Sub, SkeinError>
    where
        F: Fn(&str, &[u8]) + Send + Sync + 'static,
    {
        let inner = self
            .session
            .declare_subscriber(key)
            .callback(move |sample| {
                let bytes = sample.payload().to_bytes();
                f(sample.key_expr().as_str(), &bytes);
            })
            .wait()
            .map_err(bus_err)?;
        Ok(Sub { _inner: inner })
    }

    /// Declare a liveliness token at `key`.
    pub fn token(&self, key: String) -> Result<Token, SkeinError> {
        let inner = self
            .session
            .liveliness()
            .declare_token(key)
            .wait()
            .map_err(bus_err)?;
        Ok(Token { _inner: inner })
    }

    /// Watch liveliness tokens matching `key_expr` (history included): `f(key, alive)`.
    /// Follow the world process of a run, as an agent or the leader does: `f(Up)` when its
    /// liveliness token is seen, `f(Ended)` on its end message, `f(Lost)` when the token goes.
    pub fn follow_world<F>(&self, keys: &Keys, f: F) -> Result<Vec<Sub>, SkeinError>
    where
        F: Fn(WorldSignal) + Send + Sync + 'static,
    {
        let f = std::sync::Arc::new(f);
        let g = f.clone();
        Ok(vec![
            self.subscribe(keys.end(), move |_, bytes| {
                if decode::<EndMsg>(bytes).is_ok() {
                    g(WorldSignal::Ended);
                }
            })?,
            self.watch(keys.alive_all("world"), move |_, alive| {
                f(if alive {
                    WorldSignal::Up
                } else {
                    WorldSignal::Lost
                })
            })?,
        ])
    }

    pub fn watch<F>(&self, key_expr: String, f: F) -> Result<Sub, SkeinError>
    where
        F: Fn(&str, bool) + Send + Sync + 'static,
    {
        let inner = self
            .session
            .liveliness()
            .declare_subscriber(key_expr)
            .history(true)
            .callback(move |sample| f(sample.key_expr().as_str(), sample.kind() == SampleKind::Put))
            .wait()
            .map_err(bus_err)?;
        Ok(Sub { _inner: inner })
    }

    pub fn close(&self) {
        let _ = self.session.close().wait();
    }
}

impl Pub {
    /// Encode into the publisher's buffer and send.
    pub fn send<T: Serialize>(&mut self, msg: &T) -> Result<(), SkeinError> {
        let n = encode(msg, &mut self.buf)
            .map_err(|e| SkeinError::Wire(e.to_string()))?
            .len();
        self.inner.put(&self.buf[..n]).wait().map_err(bus_err)
    }

    /// Encode a state frame (header plus shares) and send it.
    pub fn send_frame(
        &mut self,
        head: &crate::msg::StateMsg,
        shares: &[crate::msg::ShareMsg],
    ) -> Result<(), SkeinError> {
        let n = crate::msg::encode_frame(head, shares, &mut self.buf)
            .map_err(|e| SkeinError::Wire(e.to_string()))?;
        self.inner.put(&self.buf[..n]).wait().map_err(bus_err)
    }

    /// Send raw bytes (tests and fault injection use it to publish garbage).
    pub fn send_raw(&self, bytes: &[u8]) -> Result<(), SkeinError> {
        self.inner.put(bytes).wait().map_err(bus_err)
    }
}

/// One process's grants for `--secure`: which keys it may publish and subscribe to.
pub struct Grant {
    pub user: String,
    pub publish: Vec<String>,
    pub subscribe: Vec<String>,
}

/// Zenoh access control for a run: deny by default; each user may put only on its own keys
/// and receive only what it is granted; liveliness is open within the run's namespace.
pub fn acl_json5(run_root: &str, grants: &[Grant]) -> String {
    let q = |v: &[String]| {
        v.iter()
            .map(|k| format!("{k:?}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    let mut rules = vec![format!(
        "{{ id: \"liveliness\", messages: [\"liveliness_token\", \"liveliness_query\", \"declare_liveliness_subscriber\", \"reply\"], flows: [\"ingress\", \"egress\"], permission: \"allow\", key_exprs: [\"{run_root}/alive/**\"] }}"
    )];
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    for (k, g) in grants.iter().enumerate() {
        rules.push(format!(
            "{{ id: \"pub{k}\", messages: [\"put\"], flows: [\"ingress\"], permission: \"allow\", key_exprs: [{}] }}",
            q(&g.publish)
        ));
        rules.push(format!(
            "{{ id: \"sub{k}\", messages: [\"declare_subscriber\"], flows: [\"ingress\"], permission: \"allow\", key_exprs: [{}] }}",
            q(&g.subscribe)
        ));
        rules.push(format!(
            "{{ id: \"recv{k}\", messages: [\"put\"], flows: [\"egress\"], permission: \"allow\", key_exprs: [{}] }}",
            q(&g.subscribe)
        ));
        // A publisher must learn of the subscribers of what it publishes.
        rules.push(format!(
            "{{ id: \"decl{k}\", messages: [\"declare_subscriber\"], flows: [\"egress\"], permission: \"allow\", key_exprs: [{}] }}",
            q(&g.publish)
        ));
        subjects.push(format!("{{ id: \"s{k}\", usernames: [{:?}] }}", g.user));
        policies.push(format!(
            "{{ id: \"p{k}\", rules: [\"liveliness\", \"pub{k}\", \"sub{k}\", \"recv{k}\", \"decl{k}\"], subjects: [\"s{k}\"] }}"
        ));
    }
    format!(
        "{{ enabled: true, default_permission: \"deny\", rules: [{}], subjects: [{}], policies: [{}] }}",
        rules.join(","),
        subjects.join(","),
        policies.join(",")
    )
}

/// Undeclare `parts` (subscriptions, publishers, tokens) and close the session on a helper
/// thread, waiting at most `timeout`. Everything that must survive (outputs) is flushed
/// before this; a zenoh teardown that stalls must never keep a finished process alive.
pub fn shutdown<T: Send + 'static>(parts: T, bus: Bus, timeout: std::time::Duration) {
    let (tx, rx) = std::sync::mpsc::channel();
    let spawned = std::thread::Builder::new()
        .name("zenoh-shutdown".into())
        .spawn(move || {
            drop(parts);
            bus.close();
            let _ = tx.send(());
        });
    if spawned.is_ok() && rx.recv_timeout(timeout).is_err() {
        tracing::warn!("zenoh shutdown still running after {timeout:?}; exiting anyway");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_is_loopback_without_multicast() {
        let c = BusConfig::router("tcp/127.0.0.1:7447", true);
        let j = c.json5();
        assert!(j.contains("multicast: { enabled: false }"));
        let z = zenoh::Config::from_json5(&j).expect("valid config");
        let s = format!("{z:?}");
        assert!(!s.contains("0.0.0.0") && !s.contains("[::]"), "{s}");
        zenoh::Config::from_json5(&BusConfig::client("tcp/127.0.0.1:7447", false).json5())
            .expect("valid");
    }
}

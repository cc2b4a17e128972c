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
    /// Router side of `--secure`: the `user:password` dictionary.
    pub dictionary: Option<std::path::PathBuf>,
    /// Router side of `--secure`: the access-control JSON5 object (see [`acl_json5`]).
    pub acl: Option<String>,
    /// Give up connecting after this long, ms (`None`: keep retrying).
    pub connect_timeout_ms: Option<u64>,
    /// Mutual TLS on `tls/` endpoints: this process's certificate and the run's CA.
    pub tls: Option<TlsFiles>,
}

/// A process's TLS material (PEM files): the run's CA, and its own certificate, whose common
/// name is its id (`world`, `leader`, `uav3`, `router`), and private key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    pub ca: std::path::PathBuf,
    pub cert: std::path::PathBuf,
    pub key: std::path::PathBuf,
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
            dictionary: None,
            acl: None,
            connect_timeout_ms: None,
            tls: None,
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
            dictionary: None,
            acl: None,
            connect_timeout_ms: None,
            tls: None,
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
        let auth = match (&self.credentials, &self.dictionary) {
            (_, Some(dict)) => format!(
                "auth: {{ usrpwd: {{ user: null, password: null, dictionary_file: {:?} }} }},",
                dict.display().to_string()
            ),
            (Some((u, p)), None) => format!(
                "auth: {{ usrpwd: {{ user: {u:?}, password: {p:?}, dictionary_file: null }} }},"
            ),
            (None, None) => String::new(),
        };
        // Both sides present a certificate and check the other's against the run's CA; the
        // name in it is not checked against the address (hosts are IPs the CA never saw):
        // identity is the common name, which access control keys on.
        let tls = match &self.tls {
            Some(t) => {
                let ca = t.ca.display().to_string();
                // No certificate of its own (only tests' rogues): the CA alone.
                let own = if t.cert.as_os_str().is_empty() {
                    String::new()
                } else {
                    let (cert, key) = (t.cert.display().to_string(), t.key.display().to_string());
                    format!(
                        "listen_private_key: {key:?}, listen_certificate: {cert:?}, \
                         connect_private_key: {key:?}, connect_certificate: {cert:?},"
                    )
                };
                format!(
                    "link: {{ tls: {{ root_ca_certificate: {ca:?}, {own} enable_mtls: true, \
                     verify_name_on_connect: false }} }},"
                )
            }
            None => String::new(),
        };
        let acl = match &self.acl {
            Some(acl) => format!("access_control: {acl},"),
            None => String::new(),
        };
        format!(
            "{{ mode: {mode:?},
               listen: {{ endpoints: [{}] }},
               connect: {{ endpoints: [{}], timeout_ms: {}, exit_on_failure: {}, {RETRY} }},
               scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }},
               {acl}
               transport: {{ {transport} {auth} {tls} }} }}",
            list(&self.listen),
            list(&self.connect),
            self.connect_timeout_ms.map_or(-1, |t| t as i64),
            // A router serves its own side while it retries the others in the background; a
            // client waits for its router.
            self.role != Role::Router,
            RETRY = RECONNECT,
        )
    }
}

/// How fast a process retries a lost (or not yet up) router: from 100 ms, doubling, at most
/// 500 ms apart, so a router back after an outage is rejoined within about half a second
/// (zenoh's default backs off to 4 s).
const RECONNECT: &str =
    "retry: { period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2.0 }";

fn bus_err(e: impl std::fmt::Display) -> SkeinError {
    SkeinError::Bus(e.to_string())
}

/// An open zenoh session.
#[derive(Clone)]
pub struct Bus {
    session: zenoh::Session,
    client: bool,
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

/// [`COMPACT_RUNTIME`] for sessions whose transport queues what it sends (no `--lowlatency`:
/// `--secure`, TLS, several hosts, `skein router`): tx and app keep threads of their own. With
/// them handed over to rx, a blocking put from a subscriber callback waits on the very thread
/// that drains the queue (zenoh closes the link after 5 s), and zenoh's usrpwd handshake never
/// completes. Only net joins the one rx worker.
pub const QUEUED_RUNTIME: &str = "(rx: (worker_threads: 1), net: (handover: rx))";

/// Give zenoh [`COMPACT_RUNTIME`] when every session of the process is low-latency (no
/// transmission queue), else [`QUEUED_RUNTIME`], unless the user set `ZENOH_RUNTIME`. Call it
/// first thing in `main`, before any thread exists: it sets an environment variable, which
/// children inherit, and zenoh builds its pools lazily, from that variable, at the first
/// session.
pub fn init_runtime(lowlatency: bool) {
    if std::env::var_os("ZENOH_RUNTIME").is_none() {
        let v = if lowlatency {
            COMPACT_RUNTIME
        } else {
            QUEUED_RUNTIME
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
        Ok(Self {
            session,
            client: cfg.role == Role::Client,
        })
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

    /// A batched publisher that drops on congestion (bulk or hostile traffic: `skein inject`'s
    /// flood), never used for the run's own messages.
    pub fn bulk_publisher(&self, key: String) -> Result<Pub, SkeinError> {
        let inner = self
            .session
            .declare_publisher(key)
            .express(false)
            .congestion_control(CongestionControl::Drop)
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

    /// Whether this session reaches the zenoh network: a client has a router, a router or
    /// peer is the network. The world asks it when everyone vanishes at once, to tell its own
    /// link's loss from theirs.
    pub fn linked(&self) -> bool {
        !self.client || self.session.info().routers_zid().wait().next().is_some()
    }

    /// A client of a router (not the router itself).
    pub fn is_client(&self) -> bool {
        self.client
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

/// What identifies a process to access control: its zenoh user name (`--secure`) or its TLS
/// certificate's common name (`--secure --tls`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Subject {
    Username,
    CertCommonName,
}

/// One process's grants for `--secure`: which keys it may publish and subscribe to.
pub struct Grant {
    pub user: String,
    pub publish: Vec<String>,
    pub subscribe: Vec<String>,
}

/// Zenoh access control for a run: deny by default; each user may put only on its own keys
/// and receive only what it is granted; liveliness is open within the run's namespace.
pub fn acl_json5(run_root: &str, grants: &[Grant], subject: Subject) -> String {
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
        let by = match subject {
            Subject::Username => "usernames",
            Subject::CertCommonName => "cert_common_names",
        };
        subjects.push(format!("{{ id: \"s{k}\", {by}: [{:?}] }}", g.user));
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

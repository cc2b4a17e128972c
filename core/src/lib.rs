//! Skein shared crate: wire messages, key expressions, topology and scenario file schemas,
//! SO(3)/S² maths, and the one module that touches zenoh (`bus`).

pub mod auth;
#[cfg(feature = "bus")]
pub mod bus;
pub mod error;
pub mod formation;
pub mod keys;
pub mod locate;
pub mod math;
pub mod msg;
pub mod params;
pub mod scenario;
pub mod summary;
pub mod topology;

// The sub-schemas' historical paths; they live under `scenario/` with the other sections.
pub use scenario::airship as scenario_airship;
pub use scenario::analysis as scenario_analysis;
pub use scenario::autopilot as scenario_autopilot;
pub use scenario::payload as scenario_payload;

pub use error::{FileError, SkeinError};

/// True when the host:port of a URL such as `rerun+http://HOST:PORT/proxy` accepts a TCP
/// connection within 0.5 s (used before attaching to a live viewer, which would otherwise
/// block logging once its queue fills).
pub fn url_reachable(url: &str) -> bool {
    use std::net::ToSocketAddrs;
    let rest = url.split("://").nth(1).unwrap_or(url);
    let hostport = rest.split('/').next().unwrap_or(rest);
    let Ok(mut addrs) = hostport.to_socket_addrs() else {
        return false;
    };
    addrs.any(|a| {
        std::net::TcpStream::connect_timeout(&a, std::time::Duration::from_millis(500)).is_ok()
    })
}

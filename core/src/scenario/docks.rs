//! `[[docks]]`: vehicles that start welded to a host (today the airship), released by the
//! host's flight software.

use serde::Deserialize;

use super::{Ctx, VehicleKind};
use crate::error::FileError;
use crate::topology::Topology;

/// `[[docks]]`: `guest` rides on `host`, its CG at `at` in the host's body frame (m, FRD,
/// from the host's body origin: the airship's nose).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DockSpec {
    pub guest: String,
    pub host: String,
    pub at: [f64; 3],
}

/// Docks as (guest, host, attachment point): a multi-rotor guest on the airship host, each
/// guest once.
pub(super) fn check(
    specs: &[DockSpec],
    kinds: &[VehicleKind],
    topology: &Topology,
    cx: &Ctx,
) -> Result<Vec<(usize, usize, [f64; 3])>, FileError> {
    let mut docks = Vec::with_capacity(specs.len());
    for (k, d) in specs.iter().enumerate() {
        let f = |x: &str| format!("docks[{k}].{x}");
        let idx = |id: &str, field: &str| {
            topology
                .nodes
                .iter()
                .position(|n| n == id)
                .ok_or_else(|| cx.err(&f(field), format!("no node {id:?} in the topology")))
        };
        let (g, h) = (idx(&d.guest, "guest")?, idx(&d.host, "host")?);
        if kinds[h] != VehicleKind::Airship {
            return Err(cx.err(&f("host"), "a dock's host must be the airship".into()));
        }
        if kinds[g] != VehicleKind::Multirotor {
            return Err(cx.err(&f("guest"), "a dock's guest must be a multi-rotor".into()));
        }
        if docks.iter().any(|&(gg, _, _)| gg == g) {
            return Err(cx.err(&f("guest"), format!("{} is docked twice", d.guest)));
        }
        docks.push((g, h, d.at));
    }
    Ok(docks)
}

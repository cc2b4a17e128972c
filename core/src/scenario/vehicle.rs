//! `[vehicle]`, `[flight_vehicle]` and `[nodes.<id>]`: each node's vehicle kind, parameter set
//! and flight software, and the actuator its body takes commands through (fixed here, so the
//! world never reads flight-software choices to pick physics).

use serde::Deserialize;

use super::{Ctx, RawScenario};
use crate::error::FileError;
use crate::params::{MultirotorOverrides, MultirotorParams};
use crate::topology::Topology;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VehicleKind {
    Multirotor,
    /// The §2.1.4 airship; needs an `[airship]` section (`params = "airship"`).
    Airship,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSpec {
    pub kind: VehicleKind,
    /// Named parameter set (`f450`, `slung`).
    pub params: String,
    #[serde(flatten)]
    pub overrides: MultirotorOverrides,
}

/// One topology node's vehicle, where it differs from `[vehicle]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeSpec {
    pub kind: VehicleKind,
    /// Its flight software (default: the kind's own).
    #[serde(default)]
    pub flight: FlightKind,
}

/// Which flight software a node runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlightKind {
    /// The kind's own: consensus + SE(3) + allocation for a multi-rotor, the NDI autopilot
    /// for the airship.
    #[default]
    Default,
    /// A cable-team vehicle under constant vertical thrust equal to its share of the team's
    /// weight and no moment (the open-loop law of §2.2.3): a lumped mass, no rotors.
    OpenLoop,
    /// A closed-loop cable-team vehicle under the suspended-payload control of
    /// `[payload_control]` (§3.1.2, §4.1.2): payload wrench, tension distribution, catenary
    /// guidance, cable attitude and geometric control.
    Carrier,
    /// One multi-rotor with a slung point payload under the LQ differential game of
    /// `[lq_game]` (§3.1.1): a gain schedule from the Riccati equation (3.10), law (3.11).
    LqGame,
}

/// What a vehicle's body takes as its command, fixed at parse time from its kind and flight
/// software: the world picks the body's physics from it alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Actuator {
    /// A multi-rotor's rotor speeds, through its motor model and allocation.
    Rotors,
    /// A lumped thrust and moment on a rigid body, no rotors (`flight = "open_loop"`
    /// multi-rotors: the cable-team studies of §2.2.3).
    Thrust,
    /// The airship's motors, tilts and fins (§2.1.4).
    Airship,
}

impl Actuator {
    /// The actuator of a node of `kind` flying `flight`.
    pub fn of(kind: VehicleKind, flight: FlightKind) -> Self {
        match (kind, flight) {
            (VehicleKind::Airship, _) => Actuator::Airship,
            (VehicleKind::Multirotor, FlightKind::OpenLoop) => Actuator::Thrust,
            (VehicleKind::Multirotor, _) => Actuator::Rotors,
        }
    }
}

/// No node flies consensus (an airship world, or a study of open-loop cable vehicles):
/// `[control]` then needs no consensus gains.
pub(super) fn no_consensus(raw: &RawScenario) -> bool {
    raw.vehicle.kind == VehicleKind::Airship
        || (!raw.nodes.is_empty()
            && raw.nodes.values().all(|n| {
                n.kind == VehicleKind::Airship
                    || matches!(
                        n.flight,
                        FlightKind::OpenLoop | FlightKind::Carrier | FlightKind::LqGame
                    )
            }))
}

/// `[vehicle] kind = "airship"` needs its `[airship]` section, the airship parameter set and an
/// airship law; an `[airship]` section is valid on its own.
pub(super) fn check_airship_world(raw: &RawScenario, cx: &Ctx) -> Result<(), FileError> {
    if raw.vehicle.kind == VehicleKind::Airship {
        let Some(a) = &raw.airship else {
            return Err(cx.err(
                "vehicle.kind",
                "kind = \"airship\" needs an [airship] section".into(),
            ));
        };
        if raw.vehicle.params != "airship" {
            return Err(cx.err(
                "vehicle.params",
                format!(
                    "unknown airship parameter set {:?}; known: [\"airship\"]",
                    raw.vehicle.params
                ),
            ));
        }
        match raw.control.law.as_str() {
            "ndi" => {}
            "lqr" if a.autopilot.is_some() => {}
            "lqr" => {
                return Err(cx.err(
                    "control.law",
                    "the LQR flies forward flight only: it needs [airship.autopilot] (take-off \
                     and landing are the NDI's)"
                        .into(),
                ))
            }
            other => {
                return Err(cx.err(
                    "control.law",
                    format!("unknown airship law {other:?}; known: ndi, lqr"),
                ))
            }
        }
        a.check().map_err(|e| cx.at(e))?;
    } else if let Some(a) = &raw.airship {
        // A mixed world: the airship node is named under [nodes] (checked with the kinds).
        a.check().map_err(|e| cx.at(e))?;
    }
    Ok(())
}

impl VehicleSpec {
    /// The world's multi-rotor (the named set with this section's changes) and the flight
    /// software's own view of it (`flight` over that), both checked. An airship world's
    /// multi-rotors, if any, are F450s.
    pub(super) fn params(
        &self,
        flight: &MultirotorOverrides,
        cx: &Ctx,
    ) -> Result<(MultirotorParams, MultirotorParams), FileError> {
        let params = if self.kind == VehicleKind::Airship {
            "f450"
        } else {
            self.params.as_str()
        };
        let Some(base) = MultirotorParams::named(params) else {
            return Err(cx.err(
                "vehicle.params",
                format!(
                    "unknown parameter set {:?}; known: {:?}",
                    self.params,
                    MultirotorParams::NAMES
                ),
            ));
        };
        let vehicle = self.overrides.apply(base);
        check_params("vehicle", &vehicle, cx)?;
        let flight_vehicle = flight.apply(vehicle);
        check_params("flight_vehicle", &flight_vehicle, cx)?;
        Ok((vehicle, flight_vehicle))
    }
}

/// The world's vehicle and the flight software's own view of it pass the same checks; `sec`
/// is the section the fields are reported under.
fn check_params(sec: &str, v: &MultirotorParams, cx: &Ctx) -> Result<(), FileError> {
    for (f, x) in [
        ("mass", v.mass),
        ("arm_length", v.arm_length),
        ("k_f", v.k_f),
        ("k_m", v.k_m),
        ("max_rpm", v.max_rpm),
        ("motor_tau", v.motor_tau),
    ] {
        cx.pos(&format!("{sec}.{f}"), x)?;
    }
    for (f, x) in [("k_d", v.k_d), ("k_z", v.k_z), ("k_h", v.k_h)] {
        if x < 0.0 {
            return Err(cx.err(&format!("{sec}.{f}"), format!("must be >= 0, got {x}")));
        }
    }
    let j = crate::math::Mat3::from_fn(|r, c| v.inertia[r][c]);
    if (j - j.transpose()).amax() > 1e-12 || j.symmetric_eigenvalues().min() <= 0.0 {
        return Err(cx.err(
            &format!("{sec}.inertia"),
            "inertia must be symmetric positive definite".into(),
        ));
    }
    Ok(())
}

/// Per node, its kind (`[nodes.<id>]`, else `[vehicle]`): every `[nodes]` entry names a node,
/// and one `[airship]` section flies exactly one airship.
pub(super) fn kinds(
    raw: &RawScenario,
    topology: &Topology,
    cx: &Ctx,
) -> Result<Vec<VehicleKind>, FileError> {
    for id in raw.nodes.keys() {
        if !topology.nodes.contains(id) {
            return Err(cx.err(
                &format!("nodes.{id}"),
                format!("no node {id:?} in {}", topology.file.display()),
            ));
        }
    }
    let kinds: Vec<VehicleKind> = topology
        .nodes
        .iter()
        .map(|id| raw.nodes.get(id).map_or(raw.vehicle.kind, |n| n.kind))
        .collect();
    let ships: Vec<&String> = topology
        .nodes
        .iter()
        .zip(&kinds)
        .filter(|(_, k)| **k == VehicleKind::Airship)
        .map(|(id, _)| id)
        .collect();
    if ships.len() > 1 {
        return Err(cx.err(
            "nodes",
            format!("one [airship] section flies one airship, but {ships:?} are airships"),
        ));
    }
    match (ships.first(), raw.airship.is_some()) {
        (Some(id), false) => {
            return Err(cx.err(
                &format!("nodes.{id}.kind"),
                "an airship node needs an [airship] section".into(),
            ))
        }
        (None, true) => {
            return Err(cx.err(
                "airship",
                "[airship] needs an airship: vehicle.kind or [nodes.<id>] kind = \"airship\""
                    .into(),
            ))
        }
        _ => {}
    }
    Ok(kinds)
}

/// Per node, its flight software (`[nodes.<id>] flight`, else the kind's own).
pub(super) fn flights(raw: &RawScenario, topology: &Topology) -> Vec<FlightKind> {
    topology
        .nodes
        .iter()
        .map(|id| raw.nodes.get(id).map_or(FlightKind::Default, |n| n.flight))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_actuator_follows_the_body_not_the_law() {
        use FlightKind::*;
        for f in [Default, OpenLoop, Carrier, LqGame] {
            assert_eq!(Actuator::of(VehicleKind::Airship, f), Actuator::Airship);
        }
        assert_eq!(
            Actuator::of(VehicleKind::Multirotor, OpenLoop),
            Actuator::Thrust
        );
        for f in [Default, Carrier, LqGame] {
            assert_eq!(Actuator::of(VehicleKind::Multirotor, f), Actuator::Rotors);
        }
    }
}

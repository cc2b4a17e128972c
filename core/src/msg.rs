//! Wire messages: versioned postcard structs exchanged between world, agents and leader.
//!
//! Every message starts with a `version` byte. Decoding checks it, and a message that fails
//! to decode or carries another version is returned as an error so the caller can drop and
//! count it. All vectors are NED, SI units.

use serde::{Deserialize, Serialize};

/// Wire protocol version; bump on any layout change.
pub const WIRE_VERSION: u8 = 8;

/// Largest encoded message, bytes. Fixed buffers on the hot path use it.
pub const MAX_MSG: usize = 16 * 1024;

/// Maximum number of agents in one run (size of [`AgentSet`]).
pub const MAX_AGENTS: usize = 256;

/// Fixed-size bitset of agent indices (topology node order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct AgentSet(pub [u64; MAX_AGENTS / 64]);

impl AgentSet {
    pub fn insert(&mut self, i: usize) {
        self.0[i / 64] |= 1 << (i % 64);
    }
    pub fn remove(&mut self, i: usize) {
        self.0[i / 64] &= !(1 << (i % 64));
    }
    pub fn contains(&self, i: usize) -> bool {
        i < MAX_AGENTS && self.0[i / 64] & (1 << (i % 64)) != 0
    }
    pub fn len(&self) -> usize {
        self.0.iter().map(|w| w.count_ones() as usize).sum()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn full(n: usize) -> Self {
        let mut s = Self::default();
        for i in 0..n {
            s.insert(i);
        }
        s
    }
}

/// Sensed rigid-body state of one vehicle: truth plus the scenario's noise.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RigidSensed {
    /// Position, NED, m.
    pub pos: [f64; 3],
    /// Velocity, NED, m/s.
    pub vel: [f64; 3],
    /// Attitude quaternion body→NED, `[w, x, y, z]`.
    pub quat: [f64; 4],
    /// Body angular rate, FRD, rad/s.
    pub omega: [f64; 3],
    /// Air-relative velocity in the body frame (air-data probe), FRD, m/s.
    pub air_vel: [f64; 3],
}

/// World → agent `i`, once per control tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StateMsg {
    pub version: u8,
    pub tick: u64,
    /// Simulation time, s.
    pub t: f64,
    /// Mission phase index (from the leader's schedule).
    pub phase: u16,
    /// True when the leader published this tick; pinned agents then wait for it.
    pub leader_ok: bool,
    /// Agents whose command for tick − 1 reached the world: their share(tick − 1) is out.
    pub contributed: AgentSet,
    pub sensed: RigidSensed,
    /// Leader(tick) relayed by the world to a pinned agent (`shares = "world"` mode).
    pub leader: Option<LeaderMsg>,
    /// Number of in-neighbour [`ShareMsg`]s appended after this header (`shares = "world"`).
    pub n_shares: u16,
    /// Vehicles the on-board proximity sensor sees (any vehicle, heard on the graph or not).
    pub nearby: Nearby,
    /// Dock status: this vehicle rides docked on a host, its actuation ignored until released.
    pub docked: bool,
    /// Height above the terrain under it, m (a rangefinder's view; no noise yet).
    pub agl: f64,
    /// Its cable, when it carries a payload on one.
    pub cable: Option<CableObs>,
    /// Its on-board sensors (`[sensing] model = "sensors"`): then `sensed` is left empty and
    /// the flight software flies on its own estimate.
    pub sensors: Option<SensorObs>,
    /// Its whole cable, link by link (only for flight software that feeds it back: the LQ
    /// game's `full` case).
    pub chain: Option<ChainObs>,
}

/// Most links a [`ChainObs`] carries.
pub const MAX_LINKS: usize = 16;

/// Every link of a carrier's cable, in the chain's order (from the payload up), each with its
/// unit vector (towards the vehicle) and angular velocity, world frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ChainObs {
    pub n: u8,
    pub q: [[f64; 3]; MAX_LINKS],
    pub w: [[f64; 3]; MAX_LINKS],
}

/// One tick of on-board sensor data.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SensorObs {
    /// IMU over the last tick: specific force (m/s²) and angular rate (rad/s), body FRD.
    pub accel: [f64; 3],
    pub gyro: [f64; 3],
    /// Barometric altitude above the start datum, m.
    pub baro_alt: f64,
    /// Magnetic heading, rad.
    pub heading: f64,
    /// A GNSS fix arrived this tick: position and velocity NED, valid `gnss_age` s ago.
    pub gnss: Option<GnssFix>,
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct GnssFix {
    pub pos: [f64; 3],
    pub vel: [f64; 3],
    pub age: f64,
}

/// What a vehicle on a cable senses of it: the unit direction of its last link (toward the
/// load, world NED), that link's rate, the payload attachment point relative to itself
/// (world, m), and the payload's state. No tension: the carriers of §4.1 (Remark 4.1.6) sense
/// no load cell, and the controllers work from the desired tensions of eq. 4.1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CableObs {
    pub direction: [f64; 3],
    /// Angular velocity of the last link, world frame, rad/s (the direction's rate is
    /// `rate × direction`).
    pub rate: [f64; 3],
    pub attachment: [f64; 3],
    /// The payload: position (its CG), velocity, and attitude (w, x, y, z; identity for a
    /// point payload), NED.
    pub payload_pos: [f64; 3],
    pub payload_vel: [f64; 3],
    pub payload_quat: [f64; 4],
    /// The payload's body rate, FRD, rad/s (zero for a point payload).
    pub payload_rate: [f64; 3],
}

/// Most vehicles a proximity sensor reports.
pub const MAX_NEARBY: usize = 4;

/// Proximity-sensor return: relative positions (other − own, NED, m) and velocities (m/s) of
/// the nearest vehicles within the sensing range, nearest first (a ranging radar's view). Collision avoidance cannot rely on the
/// communication graph: in a sparse graph the vehicle about to hit you may be one you never hear.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Nearby {
    pub n: u8,
    pub rel: [[f64; 3]; MAX_NEARBY],
    pub rel_vel: [[f64; 3]; MAX_NEARBY],
}

impl Nearby {
    /// `(relative position, relative velocity)` of each return.
    pub fn iter(&self) -> impl Iterator<Item = (&[f64; 3], &[f64; 3])> {
        let n = (self.n as usize).min(MAX_NEARBY);
        self.rel.iter().zip(&self.rel_vel).take(n)
    }
}

/// Actuator command for one vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Actuation {
    /// Commanded rotor speeds, rpm, in the rotor order of eq. 3.12.
    Rotors([f64; 4]),
    /// Airship: motor thrusts (N), tilt angles (rad) and fin deflections (rad).
    Airship(AirshipAct),
    /// Collective thrust along −b3 (N) and body moment (N m): a lumped vehicle with no rotor
    /// model, such as the open-loop cable vehicles of the §2.2.3 studies.
    Thrust([f64; 4]),
}

/// Airship actuator command, eq. 3.18 order: `act = [f_FL f_FR f_BL f_BR θ_FL θ_FR θ_BL θ_BR
/// ψ_TL ψ_TR ψ_BL ψ_BR]`, plus the guidance mode and mission leg (for the recording only).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AirshipAct {
    pub act: [f64; 12],
    pub mode: u8,
    pub leg: u8,
}

impl Actuation {
    pub fn values(&self) -> &[f64] {
        match self {
            Actuation::Rotors(w) => w,
            Actuation::Airship(a) => &a.act,
            Actuation::Thrust(t) => t,
        }
    }
}

/// Agent `i` → world, once per tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CmdMsg {
    pub version: u8,
    pub tick: u64,
    pub agent: u16,
    pub act: Actuation,
    /// The agent's share for this tick; the world relays it to out-neighbours with the next
    /// state (`shares = "world"` mode).
    pub share: ShareMsg,
    /// What the flight software reports for the recording (not used by the physics).
    pub report: Report,
    /// What the flight software asks of the world beyond its actuation.
    pub request: Request,
    /// Sender tag (see `auth`); 0 when the run has no keys.
    pub tag: u64,
}

/// A flight software's request to the world, carried out at the next tick boundary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Request {
    #[default]
    None,
    /// Release the guest with this agent index from its dock on the requester.
    Release(u16),
}

/// Flight-software internals an agent reports with each command, for metrics and plots.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Report {
    /// Commanded acceleration k_x e_x + k_v e_v (saturated), NED, m/s².
    pub acc_cmd: [f64; 3],
    /// ESO total-disturbance estimate d̂, NED, m/s² (zero without the ESO).
    pub d_hat: [f64; 3],
    /// Local neighbourhood errors e_x (m) and e_v (m/s) of eq. 4.6, NED.
    pub e_x: [f64; 3],
    pub e_v: [f64; 3],
    /// The on-board estimate of position and velocity (NED) and its variances (diagonal of
    /// its covariance), for the world's consistency check (NEES); zero without an estimator.
    pub est: [f64; 6],
    pub est_var: [f64; 6],
    /// Attitude error e_R of its own attitude loop (½ vee(R_cᵀR − RᵀR_c)), body frame.
    pub e_r: [f64; 3],
}

/// Agent `i` → its out-neighbours: the state it shares for consensus.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShareMsg {
    pub version: u8,
    pub tick: u64,
    pub agent: u16,
    /// Own position estimate, NED, m.
    pub pos: [f64; 3],
    /// Own velocity estimate, NED, m/s.
    pub vel: [f64; 3],
}

impl ShareMsg {
    /// This protocol version's share of `agent` at `tick`.
    pub fn new(tick: u64, agent: u16, pos: [f64; 3], vel: [f64; 3]) -> Self {
        Self {
            version: WIRE_VERSION,
            tick,
            agent,
            pos,
            vel,
        }
    }
}

/// The leader answers the clock's `want` with tick `want` and with tick `want + LEADER_PREVIEW`:
/// its trajectory is known ahead, so while the leader or its link is starved for up to this
/// many ticks (8: 20 ms of wall clock at 4× real time, longer than a 2-core machine's scheduler
/// keeps a process waiting) the world still has the very samples it would have asked for.
pub const LEADER_PREVIEW: u64 = 8;

/// Leader samples by tick, for the world and for a pinned agent that hears the leader itself:
/// its answers (one tick ahead) and its previews, [`LEADER_PREVIEW`] ahead.
#[derive(Debug, Clone, Copy, Default)]
pub struct LeaderRing {
    slots: [Option<LeaderMsg>; LEADER_RING],
}

/// Slots of a [`LeaderRing`]: room for a preview beyond the tick being stepped and its answer.
pub const LEADER_RING: usize = 16;
const _: () = assert!(LEADER_PREVIEW + 2 <= LEADER_RING as u64);

impl LeaderRing {
    /// Keep `m` unless its slot holds a newer tick: a late sample never takes the slot of a
    /// preview. (A slot's previous tick is `LEADER_RING` older, long stepped.) Returns whether
    /// it was kept.
    pub fn insert(&mut self, m: LeaderMsg) -> bool {
        let s = &mut self.slots[(m.tick % LEADER_RING as u64) as usize];
        if s.is_some_and(|o| o.tick > m.tick) {
            return false;
        }
        *s = Some(m);
        true
    }

    /// The sample for tick `k`, if here.
    pub fn get(&self, k: u64) -> Option<LeaderMsg> {
        self.slots[(k % LEADER_RING as u64) as usize].filter(|l| l.tick == k)
    }

    /// Take the sample for tick `k`, if here.
    pub fn take(&mut self, k: u64) -> Option<LeaderMsg> {
        let s = &mut self.slots[(k % LEADER_RING as u64) as usize];
        s.take_if(|l| l.tick == k)
    }

    /// Forget every sample after tick `k` (a dead leader's preview is not used).
    pub fn discard_after(&mut self, k: u64) {
        for s in &mut self.slots {
            if s.is_some_and(|l| l.tick > k) {
                *s = None;
            }
        }
    }
}

/// Leader → world and pinned agents: virtual leader (x0, v0, f0) at `tick`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LeaderMsg {
    pub version: u8,
    pub tick: u64,
    pub t: f64,
    pub pos: [f64; 3],
    pub vel: [f64; 3],
    pub acc: [f64; 3],
    /// Heading, rad (NED yaw).
    pub yaw: f64,
    pub phase: u16,
}

/// World → leader: publish the leader state for tick `want`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClockMsg {
    pub version: u8,
    pub want: u64,
}

/// Why the world ended the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum EndReason {
    Finished,
    Aborted,
}

/// World → everyone: the run is over.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EndMsg {
    pub version: u8,
    pub tick: u64,
    pub reason: EndReason,
}

/// What an agent observed about one of its links.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LinkEvent {
    /// The in-neighbour's liveliness token vanished: agent `agent` no longer hears `other`.
    EdgeDropped,
    /// The in-neighbour is back.
    EdgeRestored,
    /// The leader's token vanished; the agent dead-reckons its last leader state.
    LeaderLost,
}

/// Agent → world: an observation for `events.log`, stamped with the agent's wall clock.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EventMsg {
    pub version: u8,
    pub agent: u16,
    pub other: u16,
    pub wall_ms: u64,
    pub kind: LinkEvent,
}

/// What the launcher did to a process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FaultKind {
    Kill,
    Restart,
    Stop,
    Continue,
}

/// Target index of the leader in a [`FaultMsg`].
pub const FAULT_TARGET_LEADER: u16 = u16::MAX;

/// Launcher → world: a fault was injected (for `events.log`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FaultMsg {
    pub version: u8,
    pub wall_ms: u64,
    pub kind: FaultKind,
    /// Agent index, or [`FAULT_TARGET_LEADER`].
    pub target: u16,
}

/// Why a message was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    #[error("malformed")]
    Malformed,
    #[error("wrong_version")]
    WrongVersion,
    #[error("encode")]
    Encode,
}

/// Encode into a caller-owned buffer, returning the used prefix (no allocation).
pub fn encode<'a, T: Serialize>(msg: &T, buf: &'a mut [u8]) -> Result<&'a mut [u8], WireError> {
    postcard::to_slice(msg, buf).map_err(|_| WireError::Encode)
}

/// Encode a state frame: the header followed by `shares`, into a caller-owned buffer.
pub fn encode_frame(
    head: &StateMsg,
    shares: &[ShareMsg],
    buf: &mut [u8],
) -> Result<usize, WireError> {
    let mut off = postcard::to_slice(head, buf)
        .map_err(|_| WireError::Encode)?
        .len();
    for s in shares {
        off += postcard::to_slice(s, &mut buf[off..])
            .map_err(|_| WireError::Encode)?
            .len();
    }
    Ok(off)
}

/// Decode a state frame; the shares go into `shares` (cleared first, reused: no allocation
/// once it has grown).
pub fn decode_frame(bytes: &[u8], shares: &mut Vec<ShareMsg>) -> Result<StateMsg, WireError> {
    match bytes.first() {
        None => return Err(WireError::Malformed),
        Some(&v) if v != WIRE_VERSION => return Err(WireError::WrongVersion),
        _ => {}
    }
    let (head, mut rest) =
        postcard::take_from_bytes::<StateMsg>(bytes).map_err(|_| WireError::Malformed)?;
    shares.clear();
    for _ in 0..head.n_shares {
        let (s, r) =
            postcard::take_from_bytes::<ShareMsg>(rest).map_err(|_| WireError::Malformed)?;
        if s.version != WIRE_VERSION {
            return Err(WireError::WrongVersion);
        }
        shares.push(s);
        rest = r;
    }
    if !rest.is_empty() {
        return Err(WireError::Malformed);
    }
    Ok(head)
}

/// Decode and check the version byte.
pub fn decode<'a, T: Deserialize<'a>>(bytes: &'a [u8]) -> Result<T, WireError> {
    match bytes.first() {
        None => return Err(WireError::Malformed),
        Some(&v) if v != WIRE_VERSION => return Err(WireError::WrongVersion),
        _ => {}
    }
    postcard::from_bytes(bytes).map_err(|_| WireError::Malformed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leader_ring_keeps_previews_from_late_samples() {
        let at = |tick| LeaderMsg {
            version: WIRE_VERSION,
            tick,
            t: tick as f64 * 0.01,
            pos: [0.0; 3],
            vel: [0.0; 3],
            acc: [0.0; 3],
            yaw: 0.0,
            phase: 0,
        };
        let mut r = LeaderRing::default();
        // Answer for 10, its preview 18; a sample LEADER_RING late must not take 18's slot.
        assert!(r.insert(at(10)) && r.insert(at(10 + LEADER_PREVIEW)));
        assert!(!r.insert(at(10 + LEADER_PREVIEW - LEADER_RING as u64)));
        assert_eq!(r.get(18).map(|l| l.tick), Some(18));
        assert_eq!(r.get(2), None);
        assert_eq!(r.take(10).map(|l| l.tick), Some(10));
        assert_eq!(r.take(10), None);
        // A stepped tick's slot goes to the sample LEADER_RING ahead.
        assert!(r.insert(at(10 + LEADER_RING as u64)));
        r.discard_after(17);
        assert_eq!(r.get(18), None);
        assert_eq!(r.get(26), None);
    }

    #[test]
    fn roundtrip_and_rejects() {
        let mut s = AgentSet::default();
        s.insert(3);
        s.insert(200);
        let m = StateMsg {
            version: WIRE_VERSION,
            tick: 7,
            t: 0.07,
            phase: 1,
            leader_ok: true,
            contributed: s,
            sensed: RigidSensed {
                pos: [1.0, 2.0, -3.0],
                quat: [1.0, 0.0, 0.0, 0.0],
                ..Default::default()
            },
            leader: None,
            n_shares: 0,
            nearby: Nearby::default(),
            docked: false,
            agl: 10.0,
            cable: None,
            sensors: None,
            chain: None,
        };
        let mut buf = [0u8; MAX_MSG];
        let n = encode(&m, &mut buf).unwrap().len();
        let back: StateMsg = decode(&buf[..n]).unwrap();
        assert_eq!(back, m);
        assert!(back.contributed.contains(200) && !back.contributed.contains(4));
        assert_eq!(decode::<StateMsg>(&buf[..n / 2]), Err(WireError::Malformed));
        buf[0] = WIRE_VERSION + 1;
        assert_eq!(decode::<StateMsg>(&buf[..n]), Err(WireError::WrongVersion));
        assert_eq!(decode::<StateMsg>(&[]), Err(WireError::Malformed));
        // A frame with two shares round-trips; a truncated one is malformed.
        let sh = |a: u16| ShareMsg {
            version: WIRE_VERSION,
            tick: 6,
            agent: a,
            pos: [a as f64; 3],
            vel: [0.5; 3],
        };
        let head = StateMsg { n_shares: 2, ..m };
        let mut buf = [0u8; MAX_MSG];
        let n = encode_frame(&head, &[sh(1), sh(4)], &mut buf).unwrap();
        let mut out = Vec::new();
        assert_eq!(decode_frame(&buf[..n], &mut out).unwrap(), head);
        assert_eq!(out, vec![sh(1), sh(4)]);
        assert_eq!(
            decode_frame(&buf[..n - 3], &mut out),
            Err(WireError::Malformed)
        );
    }
}

//! WorldCore's tests: docks and releases, observation blocks, the wind reaching every body.

use super::*;
use crate::airship::Airship;
use skein_core::msg::{Actuation, CmdMsg, WIRE_VERSION};

fn airdrop() -> WorldCore {
    let p =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/demo/airdrop2.toml");
    WorldCore::new(Scenario::load(&p).expect("airdrop2 loads"), 1)
}

/// A release at a tick boundary conserves linear momentum: the host (rebuilt without its
/// guest) and the freed guest carry exactly what the combined body did, with the host
/// translating and turning (ω = 0.2 rad/s about all three axes), and the guest leaves
/// with the host's velocity at its dock.
#[test]
fn release_conserves_linear_momentum() {
    let mut w = airdrop();
    let h = w.airship_index().unwrap();
    let (m0, cg0) = {
        let a = w.airship_mut().unwrap();
        a.state_mut(h)
            .fixed_rows_mut::<3>(7)
            .copy_from(&Vec3::new(3.0, -1.0, 0.5));
        a.state_mut(h)
            .fixed_rows_mut::<3>(10)
            .copy_from(&Vec3::new(0.2, -0.2, 0.2));
        (a.model.p.mass, a.model.p.r_cg)
    };
    w.begin_tick(None);
    w.end_tick();
    let p0 = w.linear_momentum();
    let g = w.docks[0].guest;
    assert!(w.is_docked(g));
    assert!(w.release(g));
    assert!(!w.is_docked(g) && !w.release(g), "released once");
    let p1 = w.linear_momentum();
    let rel = (p1 - p0).norm() / p0.norm();
    assert!(rel < 1e-12, "momentum {p0} -> {p1} (rel {rel:e})");
    let a = w.airship().unwrap();
    assert!(
        (m0 - a.model.p.mass - w.scn.vehicle.mass).abs() < 1e-12,
        "host mass rebuilt"
    );
    assert!((a.model.p.r_cg - cg0).norm() > 1e-3, "host CG moved back");
    // The guest's velocity is the host's at the dock.
    let v = Airship::view(a.state(h));
    let want = Airship::inertial_velocity(&v, &w.wind_at(h)) + v.q * v.omega.cross(&w.docks[0].r);
    let got = w.body(g).vel;
    assert!((got - want).norm() < 1e-12, "{got} vs {want}");
}

/// Docked guests ride along: they are not integrated (no fall), sit at their docks, and
/// only the host may release them.
#[test]
fn docked_guests_ride_and_only_the_host_releases() {
    let mut w = airdrop();
    let h = w.airship_index().unwrap();
    let g = w.docks[1].guest;
    let z0 = w.body(g).pos.z;
    w.begin_tick(None);
    w.end_tick();
    let z1 = w.body(g).pos.z;
    let zh = Airship::view(w.airship().unwrap().state(h)).pos.z;
    assert!(
        (z1 - zh - w.docks[1].r.z).abs() < 0.05,
        "guest at its dock: {z1} vs host {zh}"
    );
    assert!(
        (z1 - z0).abs() < 0.01,
        "a docked guest does not fall: {z0} -> {z1}"
    );
    let mut cmd = CmdMsg {
        version: WIRE_VERSION,
        tick: w.tick,
        agent: w.docks[0].guest as u16,
        act: Actuation::Rotors([0.0; 4]),
        share: skein_core::msg::ShareMsg::new(w.tick, w.docks[0].guest as u16, [0.0; 3], [0.0; 3]),
        report: Default::default(),
        request: skein_core::msg::Request::Release(g as u16),
        tag: 0,
    };
    w.begin_tick(None);
    w.accept(w.docks[0].guest, &cmd).unwrap();
    w.end_tick();
    assert!(w.is_docked(g), "a guest cannot release another");
    assert!(w
        .events
        .iter()
        .any(|e| e.text.starts_with("request_rejected")));
    cmd.agent = h as u16;
    cmd.tick = w.tick;
    cmd.act = Actuation::Airship(skein_core::msg::AirshipAct {
        act: [0.0; 12],
        mode: 0,
        leg: 0,
    });
    w.begin_tick(None);
    w.accept(h, &cmd).unwrap();
    assert!(w.is_docked(g), "a release waits for the tick boundary");
    w.end_tick();
    assert!(!w.is_docked(g), "the host released it");
}

/// The observation blocks: a vehicle on a cable senses its last link (straight down at the
/// start) and the payload 1 m below; every vehicle senses its height above the terrain.
#[test]
fn cable_and_height_observations() {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/demo/mixed.toml");
    let mut w = WorldCore::new(Scenario::load(&p).expect("mixed loads"), 1);
    let agent = |w: &WorldCore, id: &str| w.scn.topology.nodes.iter().position(|n| n == id);
    let load = agent(&w, "load").unwrap();
    let st = w.sense(load);
    let c = st.cable.expect("the load vehicle senses its cable");
    assert!((Vec3::from(c.direction) - Vec3::new(0.0, 0.0, 1.0)).norm() < 1e-9);
    assert!((Vec3::from(c.attachment) - Vec3::new(0.0, 0.0, 1.0)).norm() < 1e-9);
    // At rest the last link carries the payload and the 9.5 links below its centre:
    // (0.5 + 9.5 × 0.01) kg × g.
    let t = (0.5 + 9.5 * 0.01) * skein_core::math::GRAVITY;
    let team = w.cable_teams().find(|t| t.agents.contains(&load)).unwrap();
    let ci = team.agents.iter().position(|&a| a == load).unwrap();
    let tension = team.tens[team.sys.last_link(ci)];
    assert!((tension - t).abs() < 1e-6 * t, "tension {tension} vs {t}");
    assert!(Vec3::from(c.rate).norm() < 1e-12);
    assert!((Vec3::from(c.payload_pos) - Vec3::new(0.0, 40.0, -19.0)).norm() < 1e-9);
    assert_eq!(c.payload_quat, [1.0, 0.0, 0.0, 0.0]);
    assert!((st.agl - 20.0).abs() < 1e-9, "agl {}", st.agl);
    let uav1 = agent(&w, "uav1").unwrap();
    let st = w.sense(uav1);
    assert!(st.cable.is_none());
    // On the ground: resting a hair into it (the contact spring's static compression).
    assert!(st.agl.abs() < 0.01, "agl {}", st.agl);
}

/// Turbulence reaches every kind (the cable team's multi-rotor, the airship), is drawn
/// from the seed, and is the same for two worlds built alike; without it the world is
/// the steady one.
#[test]
fn turbulence_wind_is_seeded_and_reaches_every_vehicle() {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/demo/mixed.toml");
    let src = std::fs::read_to_string(&p).unwrap();
    let gusty = src.clone()
        + "\n[wind.turbulence]\nmodel = \"dryden\"\nintensity = \"severe\"\n\
           altitude = 20.0\nairspeed = 5.0\n";
    let run = |src: &str, seed| {
        let mut w = WorldCore::new(Scenario::parse(src, &p).unwrap(), seed);
        for _ in 0..50 {
            w.begin_tick(None);
            w.end_tick();
        }
        let rows: Vec<_> = (0..w.n()).map(|i| w.mr_state(i)).collect();
        let ship = *w.airship().unwrap().state(w.airship_index().unwrap());
        (rows, ship)
    };
    let a = run(&gusty, 1);
    assert_eq!(a, run(&gusty, 1));
    let (b, steady) = (run(&gusty, 2), run(&src, 1));
    // uav1..uav4 rest on the ground with their rotors stopped; the rest fly.
    let flying = [0, 5];
    for i in flying {
        assert_ne!(a.0[i], b.0[i], "agent {i}: the seed draws the gusts");
        assert_ne!(a.0[i], steady.0[i], "agent {i} feels the gusts");
    }
    assert_ne!(a.1, steady.1);
}

//! Physics and control micro-benchmarks (divan): one 10 ms world control tick for 8 agents
//! (sense + accept + end_tick = 10 RK4 substeps per vehicle), one flight-software update and
//! one 1 ms RK4 step of the multirotor model.
//!
//! All three start from the hover equilibrium at 10 m (rotors at hover speed, level, no
//! wind), so the state stays physical however many iterations divan runs, and no ground
//! contact is involved. Run with `cargo bench --features bench --bench physics`.

use std::path::Path;

use divan::{black_box, Bencher};
use skein_agent::MultirotorFlight;
use skein_core::msg::{Actuation, CmdMsg, ShareMsg, WIRE_VERSION};
use skein_core::scenario::Scenario;
use skein_leader::LeaderCore;
use skein_world::dynamics::{MrInput, MrState, Multirotor};
use skein_world::integrators::rk4_step;
use skein_world::sim::AgentStatus;
use skein_world::WorldCore;

fn main() {
    divan::main();
}

/// The 8-agent demo on the full graph (uav1 pinned).
fn scenario() -> Scenario {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/demo/hover8.toml");
    Scenario::load(&p).expect("scenarios/demo/hover8.toml loads")
}

/// Level hover at `pos` (NED, z < 0 is up) with the rotors already at `rpm`.
fn hover_state(model: &Multirotor, pos: [f64; 3], rpm: f64) -> MrState {
    let mut x = model.rest_state(pos, 0.0);
    for k in 13..17 {
        x[k] = rpm;
    }
    x
}

/// A world with every vehicle hovering 10 m above its start point, all agents alive.
fn hovering_world(scn: &Scenario) -> WorldCore {
    let mut w = WorldCore::new(scn.clone(), 1);
    let hover = w.hover_rpm();
    for i in 0..w.n() {
        w.set_status(i, AgentStatus::Alive);
        let v = Multirotor::view(&w.bodies[i]);
        w.bodies[i] = hover_state(&w.model, [v.pos.x, v.pos.y, -10.0], hover);
        w.applied[i] = [hover; 4];
    }
    w.events.clear();
    w
}

/// One lockstep control tick of the world core for 8 agents: leader in, 8 sensed states out,
/// 8 hover commands validated and applied, 10 × 1 ms RK4 substeps per vehicle.
#[divan::bench]
fn world_control_tick_8_agents(bencher: Bencher) {
    let scn = scenario();
    assert_eq!(scn.n_agents(), 8);
    let leader = LeaderCore::new(&scn);
    let mut w = hovering_world(&scn);
    let hover = w.hover_rpm();
    bencher.bench_local(|| {
        let k = w.tick;
        w.begin_tick(Some(leader.sample(k)));
        for i in 0..w.n() {
            black_box(w.sense(i));
        }
        for i in 0..w.n() {
            let cmd = CmdMsg {
                version: WIRE_VERSION,
                tick: k,
                agent: i as u16,
                act: Actuation::Rotors(black_box([hover; 4])),
                share: ShareMsg {
                    version: WIRE_VERSION,
                    tick: k,
                    agent: i as u16,
                    pos: [0.0; 3],
                    vel: [0.0; 3],
                },
                report: Default::default(),
                request: skein_core::msg::Request::None,
                tag: 0,
            };
            let _ = black_box(w.accept(i, &cmd));
        }
        w.end_tick();
        black_box(&w.bodies);
    });
}

/// One control step of uav1's flight software (pinned, 7 in-neighbours on the full graph):
/// consensus + SE(3) attitude control + rotor allocation.
#[divan::bench]
fn flight_software_update(bencher: Bencher) {
    let scn = scenario();
    let leader = LeaderCore::new(&scn);
    let mut w = hovering_world(&scn);
    let lm = leader.sample(0);
    w.begin_tick(Some(lm));
    let states: Vec<_> = (0..w.n()).map(|i| w.sense(i)).collect();
    let mut fsws: Vec<MultirotorFlight> =
        (0..w.n()).map(|i| MultirotorFlight::new(&scn, i)).collect();
    // Shares of tick 0 from every agent, as the agents would publish them.
    let shares: Vec<ShareMsg> = fsws
        .iter_mut()
        .zip(&states)
        .map(|(f, st)| f.update(st, &[], f.pinned(0).then_some(&lm)).1)
        .collect();
    let mut st = states[0];
    st.tick = 1;
    let lm1 = leader.sample(1);
    let fsw = &mut fsws[0];
    assert!(fsw.pinned(0));
    bencher.bench_local(|| {
        black_box(fsw.update(
            black_box(&st),
            black_box(&shares[1..]),
            Some(black_box(&lm1)),
        ))
    });
}

/// One 1 ms RK4 step of the 17-state multirotor model (4 derivative evaluations + projection).
#[divan::bench]
fn multirotor_rk4_step(bencher: Bencher) {
    let scn = scenario();
    let model = Multirotor::new(scn.vehicle, true);
    let w = WorldCore::new(scn, 1);
    let hover = w.hover_rpm();
    let x = hover_state(&model, [0.0, 0.0, -10.0], hover);
    let u = MrInput {
        rpm_cmd: [hover * 1.01, hover, hover * 0.99, hover],
        wind: [1.0, 0.5, 0.0].into(),
    };
    bencher.bench_local(|| {
        black_box(rk4_step(
            black_box(&model),
            black_box(0.0),
            black_box(&x),
            black_box(&u),
            black_box(1e-3),
        ))
    });
}

/// The world's per-tick bookkeeping on the lockstep critical path: `Outputs::record` for 8
/// agents (one metrics.csv row of 9 + 12·8 numbers, buffered; no rerun).
#[divan::bench]
fn outputs_record_8_agents(bencher: Bencher) {
    let scn = scenario();
    let leader = LeaderCore::new(&scn);
    let mut w = hovering_world(&scn);
    w.begin_tick(Some(leader.sample(0)));
    let dir = std::env::temp_dir().join(format!("skein-bench-outputs-{}", std::process::id()));
    let mut out =
        skein_world::outputs::Outputs::create(&dir, &w, None).expect("temp outputs folder");
    bencher.bench_local(|| out.record(black_box(&mut w)));
    drop(out);
    let _ = std::fs::remove_dir_all(&dir);
}

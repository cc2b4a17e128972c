//! Cable physics micro-benchmarks (divan): one 1 ms step of the Lie-group VI and of RK4 for
//! the Table 4.1 system (4 vehicles, 5-link cables, rigid plate) and for the single vehicle
//! with 1, 10, 20 and 40 links (h = 1 ms; 0.1 ms for 20 and 0.05 ms for 40 links). Each benchmark keeps stepping its own state, which stays on a
//! bounded open-loop trajectory. Run with `cargo bench --features bench --bench cable`; `skein bench --cable`
//! prints the same cases as a table with the VI/RK4 ratios and the real-time factor.

use divan::Bencher;
use skein_core::math::GRAVITY;
use skein_world::dynamics::chain::CableSystem;
use skein_world::dynamics::{coop_rigid, slung};
use skein_world::integrators::lie_vi::{
    rk4_cable_step, vi_step, Rk4Workspace, ViSettings, ViWorkspace,
};

fn main() {
    divan::main();
}

/// 1 ms, or 0.1 ms for 20 and 0.05 ms for 40 links (see `skein bench --cable`: the lumped-mass chain's
/// zig-zag mode is too stiff at 1 ms there).
fn step(n: usize) -> f64 {
    match n {
        0..=19 => 1e-3,
        20..=39 => 1e-4,
        _ => 5e-5,
    }
}

fn bench_vi(b: Bencher, (sys, s0): (CableSystem, nalgebra::DVector<f64>), h: f64) {
    let u = slung::hover_inputs(&sys);
    let mut s = s0;
    let mut vw = ViWorkspace::new(&sys);
    let set = ViSettings::default();
    b.bench_local(|| vi_step(&sys, &mut s, &u, &u, h, &set, &mut vw).expect("VI step"));
}

fn bench_rk4(b: Bencher, (sys, s0): (CableSystem, nalgebra::DVector<f64>), h: f64) {
    let u = slung::hover_inputs(&sys);
    let mut s = s0;
    let mut rw = Rk4Workspace::new(&sys);
    b.bench_local(|| rk4_cable_step(&sys, &mut s, &u, h, &mut rw).expect("RK4 step"));
}

#[divan::bench]
fn rigid4x5_vi(b: Bencher) {
    bench_vi(b, coop_rigid::table_4_1(GRAVITY), 1e-3);
}

#[divan::bench]
fn rigid4x5_rk4(b: Bencher) {
    bench_rk4(b, coop_rigid::table_4_1(GRAVITY), 1e-3);
}

#[divan::bench(args = [1, 10, 20, 40])]
fn single_vi(b: Bencher, n: usize) {
    bench_vi(b, slung::dissertation_single(n, GRAVITY), step(n));
}

#[divan::bench(args = [1, 10, 20, 40])]
fn single_rk4(b: Bencher, n: usize) {
    bench_rk4(b, slung::dissertation_single(n, GRAVITY), step(n));
}

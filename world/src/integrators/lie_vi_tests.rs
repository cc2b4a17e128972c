//! Tests of the cable models and integrators (short horizons; the long runs are scenarios).

use nalgebra::DVector;
use skein_core::math::{Mat3, Vec3, GRAVITY};

use super::lie_vi::*;
use crate::dynamics::chain::CableSystem;
use crate::dynamics::slung::{self, CableParams, VehicleMass};

fn vehicle() -> VehicleMass {
    VehicleMass {
        mass: 1.2,
        inertia: Mat3::from_diagonal(&Vec3::new(1.367e-2, 1.367e-2, 2.586e-2)),
    }
}

fn single(n: usize) -> (CableSystem, DVector<f64>) {
    let c = CableParams {
        links: n,
        length: 1.0,
        link_mass: 0.005,
    };
    let sys = slung::system(&vehicle(), &c, 0.5, GRAVITY).unwrap();
    let s = slung::initial_state(&sys, Vec3::zeros(), 30f64.to_radians());
    (sys, s)
}

fn run(
    sys: &CableSystem,
    s0: &DVector<f64>,
    integ: CableIntegrator,
    h: f64,
    t: f64,
    mut each: impl FnMut(f64, &DVector<f64>),
) -> DVector<f64> {
    let u = slung::hover_inputs(sys);
    let mut s = s0.clone();
    let mut vw = ViWorkspace::new(sys);
    let mut rw = Rk4Workspace::new(sys);
    let n = (t / h).round() as usize;
    for k in 0..n {
        match integ {
            CableIntegrator::Vi => {
                vi_step(sys, &mut s, &u, &u, h, &ViSettings::default(), &mut vw).unwrap();
            }
            CableIntegrator::Rk4 => rk4_cable_step(sys, &mut s, &u, h, &mut rw).unwrap(),
        }
        each((k + 1) as f64 * h, &s);
    }
    s
}

#[test]
#[ignore]
fn probe() {
    let (sys, s0) = single(10);
    let u = slung::hover_inputs(&sys);
    let e0 = sys.diagnostics(&s0, &u).energy;
    let scale = sys.total_mass() * GRAVITY * 1.0;
    for integ in [CableIntegrator::Vi, CableIntegrator::Rk4] {
        let t0 = std::time::Instant::now();
        let mut maxe: f64 = 0.0;
        let mut maxq: f64 = 0.0;
        let s = run(&sys, &s0, integ, 1e-3, 20.0, |_, s| {
            let d = sys.diagnostics(s, &u);
            maxe = maxe.max((d.energy - e0).abs() / scale);
            maxq = maxq.max(d.q_norm_err);
        });
        let d = sys.diagnostics(&s, &u);
        println!(
            "{integ:?}: {:.2} us/step, max dE {maxe:.3e}, q {maxq:.3e}, mom {:?}",
            t0.elapsed().as_secs_f64() / 20000.0 * 1e6,
            d.momentum
        );
    }
}

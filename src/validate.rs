//! `skein chain` (hidden): one of the cable cross-check cases run through Skein's own chain
//! model and integrators, the free end's trajectory printed as CSV — the Skein side of
//! `validation/mujoco_chain.py`, which builds the same chain in MuJoCo and compares.
//!
//! - `a`: a fixed support, 10 links of 0.1 m and 0.005 kg, a 0.5 kg end mass, released
//!   straight at 30° from the vertical, at rest;
//! - `b`: the same with a 0.05 kg end mass, the straight cable turning at 2 rad/s about the
//!   vertical.
//!
//! NED, z down, g = 9.80665 m/s²; the end carries no force.

use anyhow::{bail, Result};
use clap::Args;
use skein_core::math::{Vec3, GRAVITY};
use skein_world::dynamics::chain::{Base, CableSpec, CableSystem, EndInput};
use skein_world::integrators::lie_vi::{
    rk4_cable_step, vi_step, Rk4Workspace, ViSettings, ViWorkspace,
};

#[derive(Args, Debug)]
pub struct ChainArgs {
    /// `a` or `b`.
    #[arg(long)]
    pub case: String,
    /// `vi` or `rk4`.
    #[arg(long, default_value = "rk4")]
    pub integrator: String,
    /// Step, s.
    #[arg(long, default_value_t = 1e-4)]
    pub h: f64,
    /// Duration, s.
    #[arg(long, default_value_t = 2.0)]
    pub duration: f64,
    /// Print every this many steps.
    #[arg(long, default_value_t = 100)]
    pub every: usize,
}

pub fn run(a: ChainArgs) -> Result<u8> {
    let (end_mass, spin) = match a.case.as_str() {
        "a" => (0.5, 0.0),
        "b" => (0.05, 2.0),
        c => bail!("unknown case {c:?}; known: a, b"),
    };
    let n = 10;
    let sys = CableSystem::new(
        Base::Fixed {
            origin: Vec3::zeros(),
        },
        vec![CableSpec {
            attach: Vec3::zeros(),
            links: n,
            link_length: 0.1,
            link_mass: 0.005,
            end_mass,
            end_inertia: None,
            joint_damping: 0.0,
        }],
        GRAVITY,
    )?;
    // q points from the support toward the free end: down, 30° off the vertical toward +x.
    let th = 30f64.to_radians();
    let mut s = sys.straight_state(Vec3::zeros(), &[Vec3::new(th.sin(), 0.0, th.cos())]);
    for g in 0..n {
        sys.set_link_rate(&mut s, g, &Vec3::new(0.0, 0.0, -spin));
    }
    let u = [EndInput::default()];
    let mut vw = ViWorkspace::new(&sys);
    let mut rw = Rk4Workspace::new(&sys);
    let steps = (a.duration / a.h).round() as usize;
    println!("t,x,y,z,energy");
    let print = |k: usize, s: &nalgebra::DVector<f64>| {
        let p = sys.end_position(s, 0);
        let e = sys.diagnostics(s, &u).energy;
        println!(
            "{:.9},{:.15e},{:.15e},{:.15e},{:.15e}",
            k as f64 * a.h,
            p.x,
            p.y,
            p.z,
            e
        );
    };
    print(0, &s);
    for k in 1..=steps {
        match a.integrator.as_str() {
            "vi" => {
                vi_step(&sys, &mut s, &u, &u, a.h, &ViSettings::default(), &mut vw)?;
            }
            "rk4" => rk4_cable_step(&sys, &mut s, &u, a.h, &mut rw)?,
            i => bail!("unknown integrator {i:?}; known: vi, rk4"),
        }
        if k % a.every == 0 {
            print(k, &s);
        }
    }
    Ok(0)
}

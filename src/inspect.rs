//! `skein inspect airship`: the airship's parameters, the chosen ones, and the coefficients the
//! §2.1.4.3.2 formulas give next to dissertation Table 2.4.

use anyhow::{bail, Result};
use skein_world::airship::{Airship, AirshipParams, HullCoefficients};

/// Table 2.4 values.
const TABLE: [(&str, f64); 7] = [
    ("i1", 0.2518),
    ("i3", -0.2973),
    ("j1", 2.0915),
    ("j2", 0.0762),
    ("k1", 0.0904),
    ("k2", 0.8469),
    ("k3", 0.5743),
];

pub fn run(what: &str) -> Result<u8> {
    if what != "airship" {
        bail!("unknown vehicle {what:?}; known: airship");
    }
    let p = AirshipParams::default();
    let c = HullCoefficients::from_geometry(&p);
    let m = Airship::new(p, true)?;
    println!("airship (dissertation §2.1.4, Tables 2.1-2.4; body origin at the nose, FRD)");
    println!(
        "  L {} m, a1 {} m, a2 {} m, b {} m",
        p.length, p.a1, p.a2, p.b
    );
    println!(
        "  V {} m^3, S_H = V^(2/3) {:.4} m^2, l_h {} m, l_Gz {} m",
        p.volume, p.s_h, p.lh, p.lgz
    );
    println!(
        "  m_T {} kg, buoyancy rho V {:.3} kg: heavy by {:.3} kg",
        p.mass,
        skein_world::airship::geometry::RHO_AIR * p.volume,
        p.mass - skein_world::airship::geometry::RHO_AIR * p.volume
    );
    println!("chosen (not in the dissertation):");
    println!(
        "  CG {:?} m, COV {:?} m, aero centre {:?} m",
        p.r_cg.as_slice(),
        p.r_cov.as_slice(),
        p.r_aero.as_slice()
    );
    for (k, r) in ["FL", "FR", "BL", "BR"].iter().zip(&p.r_motor) {
        println!("  motor {k} at {:?} m", r.as_slice());
    }
    println!(
        "  thrust limit {} N (reversible), tilt limit {:.0} deg, fin limit {:.0} deg",
        p.thrust_max,
        p.tilt_max.to_degrees(),
        p.fin_max.to_degrees()
    );
    println!(
        "  fin chords {} + {} m, span {} m; actuators tau motor {} s, fin {} s",
        p.fin_chord_fixed, p.fin_chord_ctrl, p.fin_span, p.tau_motor, p.tau_fin
    );
    println!(
        "  fin CL polynomial c0..c5 = {:?}",
        m.fins.cl.map(|x| (x * 1e4).round() / 1e4)
    );
    println!("derived coefficients (formula vs Table 2.4):");
    for ((name, v), (_, t)) in c.named().iter().zip(TABLE) {
        println!(
            "  {name:<3} {v:>9.4}  table {t:>8.4}  rel {:>+7.3}%",
            100.0 * (v - t) / t
        );
    }
    Ok(0)
}

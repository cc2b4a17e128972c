//! Classical fourth-order Runge–Kutta on a flat state, followed by the model's projection.

use nalgebra::SVector;

use super::OdeModel;

/// One RK4 step of size `h` with the input held constant (zero-order hold).
#[must_use]
pub fn rk4_step<M: OdeModel<N>, const N: usize>(
    model: &M,
    t: f64,
    x: &SVector<f64, N>,
    u: &M::Input,
    h: f64,
) -> SVector<f64, N> {
    let k1 = model.deriv(t, x, u);
    let k2 = model.deriv(t + 0.5 * h, &(x + k1 * (0.5 * h)), u);
    let k3 = model.deriv(t + 0.5 * h, &(x + k2 * (0.5 * h)), u);
    let k4 = model.deriv(t + h, &(x + k3 * h), u);
    let mut next = x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    model.project(&mut next);
    next
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Osc;
    impl OdeModel<2> for Osc {
        type Input = ();
        fn deriv(&self, _t: f64, x: &SVector<f64, 2>, _u: &()) -> SVector<f64, 2> {
            SVector::<f64, 2>::new(x[1], -x[0])
        }
    }

    #[test]
    fn fourth_order_on_harmonic_oscillator() {
        let err = |h: f64| {
            let mut x = SVector::<f64, 2>::new(1.0, 0.0);
            let n = (1.0 / h).round() as usize;
            for k in 0..n {
                x = rk4_step(&Osc, k as f64 * h, &x, &(), h);
            }
            (x[0] - 1f64.cos()).abs()
        };
        let ratio = err(0.02) / err(0.01);
        assert!((ratio - 16.0).abs() < 1.0, "order ratio {ratio}");
    }
}

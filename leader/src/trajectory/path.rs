//! A timed path: the leader passes `[t, north, east, altitude]` points in order, at constant
//! velocity between two of them (a step velocity input at each point, as §4.2.4.3's), and
//! hovers at the last one. Before the first point it waits there.

use skein_core::math::Vec3;

use super::Trajectory;

#[derive(Debug, Clone)]
pub struct Path {
    /// (t, NED position).
    points: Vec<(f64, Vec3)>,
}

impl Path {
    /// `points` as validated with the scenario: times strictly increasing, at least one.
    pub fn new(points: &[[f64; 4]]) -> Self {
        Self {
            points: points
                .iter()
                .map(|p| (p[0], Vec3::new(p[1], p[2], -p[3])))
                .collect(),
        }
    }
}

impl Trajectory for Path {
    fn sample(&self, t: f64) -> (Vec3, Vec3, Vec3) {
        let k = self.points.partition_point(|p| p.0 <= t);
        match k {
            0 => (self.points[0].1, Vec3::zeros(), Vec3::zeros()),
            k if k == self.points.len() => (self.points[k - 1].1, Vec3::zeros(), Vec3::zeros()),
            k => {
                let (t0, a) = self.points[k - 1];
                let (t1, b) = self.points[k];
                let v = (b - a) / (t1 - t0);
                (a + v * (t - t0), v, Vec3::zeros())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_velocity_between_points_and_hover_after() {
        let p = Path::new(&[[10.0, 0.0, 0.0, 30.0], [20.0, 100.0, 0.0, 20.0]]);
        let (x, v, _) = p.sample(5.0);
        assert_eq!((x, v), (Vec3::new(0.0, 0.0, -30.0), Vec3::zeros()));
        let (x, v, _) = p.sample(15.0);
        assert!((x - Vec3::new(50.0, 0.0, -25.0)).norm() < 1e-12);
        assert!((v - Vec3::new(10.0, 0.0, 1.0)).norm() < 1e-12);
        let (x, v, _) = p.sample(30.0);
        assert_eq!((x, v), (Vec3::new(100.0, 0.0, -20.0), Vec3::zeros()));
    }
}

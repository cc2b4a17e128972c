//! Drawing cables into a rerun recording, for the world's viewer (`viz.rs`) and the
//! catenary analysis: cables as line strips through their joints, link masses as points
//! coloured by tension (blue slack → red at the reference tension), the payload as a box (a
//! plate for the rigid payload). The scene is NED (`ViewCoordinates::FRD`).

use nalgebra::DVector;
use skein_core::SkeinError;

use crate::dynamics::catenary::Catenary;
use crate::dynamics::chain::{Base, CableSystem, EndInput, Workspace};

fn rr_err(e: impl std::fmt::Display) -> SkeinError {
    SkeinError::Other(format!("rerun: {e}"))
}

/// Blue → red as `x` goes 0 → 1.
fn heat(x: f64) -> rerun::Color {
    let x = x.clamp(0.0, 1.0);
    rerun::Color::from_rgb(
        (40.0 + 215.0 * x) as u8,
        (80.0 * (1.0 - x)) as u8,
        (255.0 * (1.0 - x)) as u8,
    )
}

/// A recording of static cable shapes (the catenary analysis), scene in NED.
pub struct StaticRecording(rerun::RecordingStream);

impl StaticRecording {
    pub fn create(path: &std::path::Path, name: &str) -> Result<Self, SkeinError> {
        let rec = rerun::RecordingStreamBuilder::new("skein")
            .recording_name(name.to_string())
            .save(path)
            .map_err(rr_err)?;
        rec.log_static("world", &rerun::ViewCoordinates::FRD())
            .map_err(rr_err)?;
        Ok(Self(rec))
    }

    /// A static N-link shape with its catenary (catenary scenario).
    pub fn log_static_cable(
        &self,
        case: usize,
        n: usize,
        joints: &[skein_core::math::Vec3],
        link_tension: &[f64],
        cat: &Catenary,
    ) -> Result<(), SkeinError> {
        let p = |v: &skein_core::math::Vec3| [v.x as f32, v.y as f32, v.z as f32];
        let (t1, t2) = cat.end_tensions();
        let tmax = t1.max(t2);
        let base = format!("world/case{case}/n{n}");
        self.0
            .log_static(
                format!("{base}/cable"),
                &rerun::LineStrips3D::new([joints.iter().map(p).collect::<Vec<_>>()])
                    .with_radii([0.004])
                    .with_colors([rerun::Color::from_rgb(200, 200, 200)]),
            )
            .map_err(rr_err)?;
        let centres: Vec<[f32; 3]> = joints
            .windows(2)
            .map(|w| p(&((w[0] + w[1]) * 0.5)))
            .collect();
        self.0
            .log_static(
                format!("{base}/masses"),
                &rerun::Points3D::new(centres)
                    .with_radii([0.01])
                    .with_colors(link_tension.iter().map(|t| heat(t / tmax))),
            )
            .map_err(rr_err)?;
        let curve: Vec<[f32; 3]> = cat.shape(200).iter().map(|(v, _)| p(v)).collect();
        self.0
            .log_static(
                format!("world/case{case}/catenary"),
                &rerun::LineStrips3D::new([curve])
                    .with_radii([0.002])
                    .with_colors([rerun::Color::from_rgb(255, 255, 255)]),
            )
            .map_err(rr_err)?;
        Ok(())
    }

    /// Flush to disk and close.
    pub fn finish(self) -> Result<(), SkeinError> {
        self.0.flush_blocking().map_err(rr_err)
    }
}

/// Scratch for drawing a dynamic team (tensions need a solve of the coupled system).
#[derive(Default)]
pub struct CableDraw {
    ws: Option<(usize, Workspace, DVector<f64>)>,
    tens: Vec<f64>,
    joints: Vec<crate::dynamics::chain::JointBuf>,
    t_ref: Option<f64>,
}

impl CableDraw {
    /// One frame of a team under `base` (its cables, link masses and payload).
    pub fn log_team(
        &mut self,
        rec: &rerun::RecordingStream,
        base: &str,
        sys: &CableSystem,
        s: &DVector<f64>,
        u: &[EndInput],
    ) -> Result<(), SkeinError> {
        let p = |v: &skein_core::math::Vec3| [v.x as f32, v.y as f32, v.z as f32];
        if self.ws.as_ref().is_none_or(|(d, _, _)| *d != sys.dim()) {
            self.ws = Some((sys.dim(), sys.workspace(), DVector::zeros(sys.state_len())));
        }
        let (_, ws, sd) = self.ws.as_mut().expect("set above");
        if sys.link_tensions(s, u, ws, sd, &mut self.tens).is_err() {
            return Ok(());
        }
        let t_ref = *self
            .t_ref
            .get_or_insert_with(|| sys.total_mass() * sys.gravity / sys.cables.len() as f64);
        self.joints.resize_with(sys.cables.len(), Vec::new);
        let mut strips = Vec::with_capacity(sys.cables.len());
        let mut centres = Vec::with_capacity(sys.n_links());
        let mut colors = Vec::with_capacity(sys.n_links());
        let mut g = 0;
        for c in 0..sys.cables.len() {
            let jb = &mut self.joints[c];
            sys.joints(s, c, jb);
            strips.push(jb.iter().map(p).collect::<Vec<_>>());
            for w in jb.windows(2) {
                centres.push(p(&((w[0] + w[1]) * 0.5)));
                colors.push(heat(self.tens[g] / t_ref));
                g += 1;
            }
        }
        rec.log(
            format!("{base}/cables"),
            &rerun::LineStrips3D::new(strips)
                .with_radii([0.005])
                .with_colors([rerun::Color::from_rgb(180, 180, 180)]),
        )
        .map_err(rr_err)?;
        rec.log(
            format!("{base}/link_masses"),
            &rerun::Points3D::new(centres)
                .with_radii([0.015])
                .with_colors(colors),
        )
        .map_err(rr_err)?;
        let x = sys.base_x(s);
        let (half, rot) = match sys.base {
            Base::Rigid { .. } => {
                let side = 2.0 * sys.cables[0].attach.xy().norm() / std::f64::consts::SQRT_2;
                let q = nalgebra::UnitQuaternion::from_rotation_matrix(
                    &nalgebra::Rotation3::from_matrix_unchecked(sys.base_r(s)),
                );
                ([0.5 * side as f32, 0.5 * side as f32, 0.02], q)
            }
            _ => ([0.06f32, 0.06, 0.06], nalgebra::UnitQuaternion::identity()),
        };
        rec.log(
            format!("{base}/payload"),
            &rerun::Boxes3D::from_centers_and_half_sizes([p(&x)], [half])
                .with_quaternions([rerun::Quaternion::from_xyzw([
                    rot.i as f32,
                    rot.j as f32,
                    rot.k as f32,
                    rot.w as f32,
                ])])
                .with_colors([rerun::Color::from_rgb(230, 160, 40)]),
        )
        .map_err(rr_err)?;
        Ok(())
    }

    /// The payload controller's intent beside the truth (`[payload_control]` runs): the
    /// desired payload position, each carrier's desired catenary from its attachment point to
    /// its desired place (x_Qd = x_Q − e_x, as the carrier reports its error), and the tension
    /// each cable pulls its attachment point with (the axial force of its payload-end link,
    /// as an arrow, 0.1 m per N).
    #[allow(clippy::too_many_arguments)]
    pub fn log_intent(
        &mut self,
        rec: &rerun::RecordingStream,
        base: &str,
        sys: &CableSystem,
        s: &DVector<f64>,
        x_pd: skein_core::math::Vec3,
        x_qd: &[skein_core::math::Vec3],
        axial: &[f64],
    ) -> Result<(), SkeinError> {
        let p = |v: &skein_core::math::Vec3| [v.x as f32, v.y as f32, v.z as f32];
        rec.log(
            format!("{base}/payload_desired"),
            &rerun::Points3D::new([p(&x_pd)])
                .with_radii([0.04])
                .with_colors([rerun::Color::from_rgb(255, 255, 255)]),
        )
        .map_err(rr_err)?;
        let x = sys.base_x(s);
        let r = sys.base_r(s);
        let mut curves = Vec::with_capacity(sys.cables.len());
        let (mut origins, mut vectors) = (Vec::new(), Vec::new());
        for (c, spec) in sys.cables.iter().enumerate() {
            let att = x + r * spec.attach;
            let l = spec.links as f64 * spec.link_length;
            let w0 = spec.link_mass / spec.link_length * sys.gravity;
            if let Some(xq) = x_qd.get(c) {
                if let Ok(cat) = Catenary::between(att, *xq, l, w0) {
                    curves.push(cat.shape(40).iter().map(|(v, _)| p(v)).collect::<Vec<_>>());
                } else {
                    curves.push(vec![p(&att), p(xq)]);
                }
            }
            let first = sys.first_link(c);
            if let Some(t) = axial.get(first) {
                origins.push(p(&att));
                vectors.push(p(&(sys.link_q(s, first) * (0.1 * t))));
            }
        }
        rec.log(
            format!("{base}/desired_catenaries"),
            &rerun::LineStrips3D::new(curves)
                .with_radii([0.003])
                .with_colors([rerun::Color::from_rgb(255, 255, 255)]),
        )
        .map_err(rr_err)?;
        rec.log(
            format!("{base}/tensions"),
            &rerun::Arrows3D::from_vectors(vectors)
                .with_origins(origins)
                .with_colors([rerun::Color::from_rgb(255, 80, 80)]),
        )
        .map_err(rr_err)?;
        Ok(())
    }
}

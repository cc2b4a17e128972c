//! Everything that touches rerun. The 3-D scene is NED (`ViewCoordinates::FRD` on `world`):
//! vehicles with attitude, the leader, a wind arrow and the live communication graph (edges
//! between live neighbours of the current phase). Time series go under `plots/…`.
//!
//! All processes of a run share one recording id, so agents can log into the same recording.

use std::path::PathBuf;

use skein_core::SkeinError;

use crate::bodies::{BodyKind, Roles};
use crate::sim::{AgentStatus, WorldCore};

/// Where the recording goes.
#[derive(Debug, Clone, Default)]
pub struct VizConfig {
    pub enabled: bool,
    /// `recording.rrd` path.
    pub save: Option<PathBuf>,
    /// Live viewer URL, e.g. `rerun+http://127.0.0.1:9876/proxy`.
    pub connect: Option<String>,
    /// Shared recording id (the run id).
    pub recording_id: String,
    /// Write the RRD footer (a manifest of every chunk, for random access). Its index is held
    /// in memory until the end and grows with wall-clock time (a chunk per entity per 200 ms
    /// flush, ~1 kB each here: +190 MB over a 10-minute real-time soak), so paced runs, which
    /// may fly for hours, stream without it; `rerun rrd optimize` adds one afterwards.
    pub footer: bool,
}

pub struct Viz {
    rec: rerun::RecordingStream,
    every: u64,
    ids: Vec<String>,
    /// Per phase: undirected edge list (i, j), i < j, or directed (j → i).
    edges: Vec<Vec<(usize, usize)>>,
    strips: Vec<[[f32; 3]; 2]>,
    strip_colors: Vec<rerun::Color>,
    /// Per agent, built once: transform, altitude and rotor-speed paths.
    paths: Vec<[rerun::EntityPath; 3]>,
    /// Scratch: positions this tick.
    pos: Vec<[f32; 3]>,
    /// Per agent, built once (airship runs): thrust, fins, and the four fin-angle series.
    airship_paths: Vec<[rerun::EntityPath; 6]>,
    cable: crate::viz_cable::CableDraw,
}

fn rr_err(e: impl std::fmt::Display) -> SkeinError {
    SkeinError::Other(format!("rerun: {e}"))
}

const PALETTE: [[u8; 3]; 8] = [
    [230, 25, 75],
    [60, 180, 75],
    [255, 225, 25],
    [0, 130, 200],
    [245, 130, 48],
    [145, 30, 180],
    [70, 240, 240],
    [240, 50, 230],
];

fn color(i: usize) -> rerun::Color {
    let c = PALETTE[i % PALETTE.len()];
    rerun::Color::from_rgb(c[0], c[1], c[2])
}

fn ids_paths(ids: &[String]) -> Vec<[rerun::EntityPath; 3]> {
    ids.iter()
        .map(|id| {
            [
                format!("world/vehicles/{id}").into(),
                format!("plots/altitude/{id}").into(),
                format!("plots/rotor_rpm/{id}").into(),
            ]
        })
        .collect()
}

/// Default layout: the 3-D scene large with events below, `series` (title, entity origin)
/// stacked beside it.
fn blueprint(scene: &str, series: &[(&str, &str)]) -> rerun::blueprint::Blueprint {
    use rerun::blueprint::{
        Blueprint, Horizontal, Spatial3DView, TextLogView, TimeSeriesView, Vertical,
    };
    Blueprint::new(
        Horizontal::new([
            Vertical::new([
                Spatial3DView::new(scene).with_origin("/world").into(),
                TextLogView::new("events").with_origin("/events").into(),
            ])
            .with_row_shares([4.0f32, 1.0])
            .into(),
            Vertical::new(
                series
                    .iter()
                    .map(|(title, origin)| TimeSeriesView::new(*title).with_origin(*origin).into()),
            )
            .into(),
        ])
        .with_column_shares([3.0f32, 2.0]),
    )
}

/// Some body has every role of `r`.
fn any_has(world: &WorldCore, r: Roles) -> bool {
    world.bodies().with_role(r).next().is_some()
}

/// The default blueprint, composed from the roles present: a plot only for a role some body
/// has.
fn layout(world: &WorldCore) -> rerun::blueprint::Blueprint {
    let mut plots: Vec<(&str, &str)> = Vec::new();
    let formation = any_has(world, Roles::FORMATION);
    let airship = any_has(world, Roles::AIRSHIP);
    if formation {
        plots.push(("formation error [m]", "/plots/formation_error"));
    }
    plots.push(("altitude [m]", "/plots/altitude"));
    if any_has(world, Roles::ROTORS) {
        plots.push(("mean rotor speed [rpm]", "/plots/rotor_rpm"));
    }
    if airship {
        plots.push(("fin deflection [deg]", "/plots/fins"));
    }
    if any_has(world, Roles::PAYLOAD) {
        plots.push((
            "cable: log10 max |‖q‖ − 1|",
            "/plots/cable/log10_q_norm_err",
        ));
    }
    let swarm = world
        .bodies()
        .ids()
        .any(|b| world.bodies().kind(b) == BodyKind::Multirotor);
    let title = match (swarm, airship) {
        (true, true) => "airship and swarm (NED)",
        (false, true) => "airship (NED)",
        _ if formation => "swarm (NED)",
        _ => "cable team (NED)",
    };
    blueprint(title, &plots)
}

impl Viz {
    pub fn new(cfg: &VizConfig, world: &WorldCore) -> Result<Self, SkeinError> {
        let builder = rerun::RecordingStreamBuilder::new("skein")
            .recording_id(cfg.recording_id.clone())
            .send_properties(true)
            .recording_name(world.scn.raw.name.clone())
            .with_default_blueprint(layout(world));
        // A gRPC sink with nobody listening fills its queue and then blocks logging, which
        // would stall the lockstep: check the viewer is there first, else record to file only.
        let connect = cfg.connect.as_ref().filter(|url| {
            let up = skein_core::url_reachable(url);
            if !up {
                tracing::warn!("no rerun viewer at {url}; recording to file only");
            }
            up
        });
        let rec = match (&cfg.save, connect) {
            (Some(path), Some(url)) => {
                let uri: rerun::external::re_uri::ProxyUri = url.parse().map_err(rr_err)?;
                let opts = rerun::sink::FileSinkOptions {
                    write_footer: cfg.footer,
                };
                let file = rerun::sink::FileSink::with_options(path, opts).map_err(rr_err)?;
                builder
                    .set_sinks((file, rerun::sink::GrpcSink::new(uri)))
                    .map_err(rr_err)?
            }
            (Some(path), None) => {
                let opts = rerun::sink::FileSinkOptions {
                    write_footer: cfg.footer,
                };
                let file = rerun::sink::FileSink::with_options(path, opts).map_err(rr_err)?;
                builder.set_sinks((file,)).map_err(rr_err)?
            }
            (None, Some(url)) => builder.connect_grpc_opts(url.clone()).map_err(rr_err)?,
            (None, None) => builder.buffered().map_err(rr_err)?,
        };
        let scn = &world.scn;
        let ids = scn.topology.nodes.clone();
        let edges = scn
            .phase_topologies
            .iter()
            .map(|t| {
                let mut e = Vec::new();
                for (i, l) in t.in_nbrs.iter().enumerate() {
                    for &(j, _) in l {
                        if !t.undirected || j < i {
                            e.push((j, i));
                        }
                    }
                }
                e
            })
            .collect();
        let v = Self {
            rec,
            every: scn.raw.recording.every,
            ids,
            edges,
            strips: Vec::new(),
            strip_colors: Vec::new(),
            paths: ids_paths(&scn.topology.nodes),
            pos: Vec::with_capacity(scn.n_agents()),
            cable: Default::default(),
            airship_paths: scn
                .topology
                .nodes
                .iter()
                .map(|id| {
                    let f = |k: &str| rerun::EntityPath::from(format!("plots/fins/{id}/{k}"));
                    [
                        format!("world/vehicles/{id}/thrust").into(),
                        format!("world/vehicles/{id}/fins").into(),
                        f("tl"),
                        f("tr"),
                        f("bl"),
                        f("br"),
                    ]
                })
                .collect(),
        };
        v.log_static(world).map_err(rr_err)?;
        Ok(v)
    }

    fn log_static(&self, world: &WorldCore) -> rerun::RecordingStreamResult<()> {
        let rec = &self.rec;
        rec.log_static("world", &rerun::ViewCoordinates::FRD())?;
        if let Some(g) = &world.scn.terrain {
            // The height field as a mesh, NED (up is −z), shaded by height.
            let (nx, ny) = (g.heights.len(), g.heights[0].len());
            let (lo, hi) = g.height_range();
            let mut pos = Vec::with_capacity(nx * ny);
            let mut col = Vec::with_capacity(nx * ny);
            for (i, row) in g.heights.iter().enumerate() {
                for (j, &h) in row.iter().enumerate() {
                    let x = g.origin[0] + i as f64 * g.spacing;
                    let y = g.origin[1] + j as f64 * g.spacing;
                    pos.push([x as f32, y as f32, -h as f32]);
                    let f = ((h - lo) / (hi - lo).max(1e-9)) as f32;
                    col.push(rerun::Color::from_rgb(
                        (70.0 + 110.0 * f) as u8,
                        (110.0 + 60.0 * f) as u8,
                        (60.0 + 40.0 * f) as u8,
                    ));
                }
            }
            let mut tri = Vec::with_capacity(2 * (nx - 1) * (ny - 1));
            for i in 0..nx - 1 {
                for j in 0..ny - 1 {
                    let k = |a: usize, b: usize| (a * ny + b) as u32;
                    tri.push([k(i, j), k(i + 1, j), k(i + 1, j + 1)]);
                    tri.push([k(i, j), k(i + 1, j + 1), k(i, j + 1)]);
                }
            }
            rec.log_static(
                "world/terrain",
                &rerun::Mesh3D::new(pos)
                    .with_triangle_indices(tri)
                    .with_vertex_colors(col),
            )?;
        }
        if let Some(a) = world.airship() {
            self.log_static_airship(&a.model.p, world)?;
            if world.multirotors().next().is_none() {
                return Ok(());
            }
        }
        let l = world.model.p.arm_length as f32;
        for (i, id) in self.ids.iter().enumerate() {
            if world.bodies().kind(world.body_of(i)) != BodyKind::Multirotor {
                continue;
            }
            // Body: a flat box spanning the arms, plus a nose arrow so heading is visible.
            rec.log_static(
                format!("world/vehicles/{id}/body"),
                &rerun::Boxes3D::from_half_sizes([(l, l, 0.03)])
                    .with_colors([color(i)])
                    .with_labels([id.as_str()]),
            )?;
            rec.log_static(
                format!("world/vehicles/{id}/nose"),
                &rerun::Arrows3D::from_vectors([(l * 1.5, 0.0, 0.0)]).with_colors([color(i)]),
            )?;
        }
        // A preview of the leader's path.
        let l = &world.scn.raw.leader;
        let path: Vec<[f32; 3]> = if l.trajectory == "path" {
            l.points
                .iter()
                .map(|p| [p[1] as f32, p[2] as f32, -p[3] as f32])
                .collect()
        } else {
            let s = l.start;
            let top = [s[0], s[1], -l.altitude];
            let h = l.heading_deg.to_radians();
            let d = l.speed * l.forward_time.unwrap_or(100.0);
            let end = [top[0] + d * h.cos(), top[1] + d * h.sin(), top[2]];
            [s, top, end]
                .iter()
                .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32])
                .collect()
        };
        // The leader's path is the formation's: drawn when some body flies a slot on it.
        if any_has(world, Roles::FORMATION) && path.len() > 1 {
            rec.log_static(
                "world/leader_path",
                &rerun::LineStrips3D::new([path])
                    .with_colors([rerun::Color::from_rgb(255, 255, 255)])
                    .with_radii([0.05]),
            )?;
        }
        let w = world.wind_at(0);
        rec.log_static(
            "world/wind",
            &rerun::Arrows3D::from_vectors([(w.x as f32, w.y as f32, w.z as f32)])
                .with_origins([(0.0, 0.0, -1.0)])
                .with_colors([rerun::Color::from_rgb(120, 120, 255)])
                .with_labels([format!("wind {:.1} m/s", w.norm())]),
        )?;
        Ok(())
    }

    /// Airship hull: the double ellipsoid as its two ellipsoids (front a1, rear a2, common
    /// radius b, joined at x = −a1 behind the nose), in the vehicle's body frame.
    fn log_static_airship(
        &self,
        p: &crate::airship::AirshipParams,
        world: &WorldCore,
    ) -> rerun::RecordingStreamResult<()> {
        let rec = &self.rec;
        rec.log_static("world", &rerun::ViewCoordinates::FRD())?;
        let (a1, a2, b) = (p.a1 as f32, p.a2 as f32, p.b as f32);
        for (i, id) in self.ids.iter().enumerate() {
            if !world.is_airship(i) {
                continue;
            }
            rec.log_static(
                format!("world/vehicles/{id}/hull"),
                &rerun::Ellipsoids3D::from_centers_and_half_sizes(
                    [(-a1, 0.0, 0.0), (-a1, 0.0, 0.0)],
                    [(a1, b, b), (a2, b, b)],
                )
                .with_colors([color(i), color(i)])
                .with_labels([id.as_str(), ""]),
            )?;
        }
        let w = world.wind_at(world.airship_index().unwrap_or(0));
        rec.log_static(
            "world/wind",
            &rerun::Arrows3D::from_vectors([(
                2.0 * w.x as f32,
                2.0 * w.y as f32,
                2.0 * w.z as f32,
            )])
            .with_origins([(0.0, 0.0, -5.0)])
            .with_colors([rerun::Color::from_rgb(120, 120, 255)])
            .with_labels([format!("wind {:.1} m/s", w.norm())]),
        )?;
        Ok(())
    }

    /// Airship actuators in the body frame: thrust vectors (0.2 m/N) at the motors and each
    /// fin's control surface drawn at its deflection; fin angles also as time series.
    fn log_airship(&self, world: &WorldCore) -> rerun::RecordingStreamResult<()> {
        let Some(a) = world.airship() else {
            return Ok(());
        };
        let p = &a.model.p;
        for (i, paths) in self.airship_paths.iter().enumerate() {
            if !world.is_airship(i) {
                continue;
            }
            let v = crate::airship::Airship::view(a.state(i));
            let origins: Vec<[f32; 3]> = p
                .r_motor
                .iter()
                .map(|r| r.map(|c| c as f32).into())
                .collect();
            let vecs: Vec<[f32; 3]> = (0..4)
                .map(|k| {
                    (crate::airship::motors::thrust_dir(v.tilt[k]) * (0.2 * v.thrust[k]))
                        .map(|c| c as f32)
                        .into()
                })
                .collect();
            self.rec.log(
                paths[0].clone(),
                &rerun::Arrows3D::from_vectors(vecs)
                    .with_origins(origins)
                    .with_colors([rerun::Color::from_rgb(255, 140, 0)]),
            )?;
            // Control surfaces: from the hinge (fixed chord behind the fin leading edge, at
            // mid-span) along the deflected chord, drawn 3x long.
            let chord = p.fin_chord_fixed + p.fin_chord_ctrl;
            let x_hinge = -(p.lh - p.fin_chord_ctrl);
            let r_mid =
                crate::airship::geometry::hull_radius(p, p.lh - 0.5 * chord) + 0.5 * p.fin_span;
            let mut strips = Vec::with_capacity(4);
            for (k, phi) in crate::airship::fins::FIN_PHI_DEG.iter().enumerate() {
                let (sp, cp) = phi.to_radians().sin_cos();
                let span_dir = skein_core::math::Vec3::new(0.0, sp, -cp);
                let hinge = skein_core::math::Vec3::new(x_hinge, 0.0, 0.0) + span_dir * r_mid;
                let (sd, cd) = v.fin[k].sin_cos();
                // Chord direction −e1 turned by ψ about the span axis.
                let n = skein_core::math::Vec3::new(0.0, cp, sp);
                let tip =
                    hinge + (-cd * skein_core::math::Vec3::x() - sd * n) * (3.0 * p.fin_chord_ctrl);
                strips.push(vec![
                    hinge.map(|c| c as f32).into(),
                    <[f32; 3]>::from(tip.map(|c| c as f32)),
                ]);
                self.rec.log(
                    paths[2 + k].clone(),
                    &rerun::Scalars::single(v.fin[k].to_degrees()),
                )?;
            }
            self.rec.log(
                paths[1].clone(),
                &rerun::LineStrips3D::new(strips)
                    .with_colors([rerun::Color::from_rgb(30, 200, 30)])
                    .with_radii([0.05]),
            )?;
        }
        Ok(())
    }

    /// Log the current tick: transforms, leader, graph, time series.
    pub fn log_tick(&mut self, world: &WorldCore) {
        if !self.due(world) {
            return;
        }
        if let Err(e) = self.try_log_tick(world) {
            tracing::warn!("rerun log failed: {e}");
        }
    }

    fn try_log_tick(&mut self, world: &WorldCore) -> rerun::RecordingStreamResult<()> {
        let rec = &self.rec;
        rec.set_time_sequence("tick", world.tick as i64);
        rec.set_duration_secs("sim_time", world.t());
        self.pos.clear();
        for (i, paths) in self.paths.iter().enumerate() {
            let v = world.body(i);
            let p = [v.pos.x as f32, v.pos.y as f32, v.pos.z as f32];
            self.pos.push(p);
            let q = v.q;
            rec.log(
                paths[0].clone(),
                &rerun::Transform3D::from_translation_rotation(
                    p,
                    rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
                ),
            )?;
            rec.log(paths[1].clone(), &rerun::Scalars::single(-v.pos.z))?;
            // Rotor speeds only for a body with rotors (not the airship, not a lumped one).
            if let Some(rpm) = world
                .rotor_rpm(i)
                .filter(|_| world.roles(i).has(Roles::ROTORS))
            {
                rec.log(paths[2].clone(), &rerun::Scalars::single(rpm.mean()))?;
            }
        }
        self.log_airship(world)?;
        // On-board estimators: each one's position error against the truth beside its own 3σ.
        for (i, id) in self.ids.iter().enumerate() {
            let r = &world.reports[i];
            if r.est_var.iter().all(|v| *v == 0.0) {
                continue;
            }
            let v = world.body(i);
            let e = (skein_core::math::Vec3::new(r.est[0], r.est[1], r.est[2]) - v.pos).norm();
            let s3 = 3.0 * (r.est_var[0] + r.est_var[1] + r.est_var[2]).sqrt();
            rec.log(
                format!("plots/estimation/{id}/pos_error"),
                &rerun::Scalars::single(e),
            )?;
            rec.log(
                format!("plots/estimation/{id}/pos_3sigma"),
                &rerun::Scalars::single(s3),
            )?;
        }
        for (k, t) in world.cable_teams().enumerate() {
            let cp = &t.copies[0];
            if let Err(e) =
                self.cable
                    .log_team(rec, &format!("world/teams/{k}"), &t.sys, &cp.s, &cp.cmd)
            {
                tracing::warn!("rerun: {e}");
            }
            if let Some(pc) = &world.scn.raw.payload_control {
                let xd = pc.trajectory.sample(world.t()).x;
                let xqd: Vec<_> = t
                    .agents
                    .iter()
                    .enumerate()
                    .map(|(c, &i)| {
                        t.sense(c).position - skein_core::math::Vec3::from(world.reports[i].e_x)
                    })
                    .collect();
                if let Err(e) = self.cable.log_intent(
                    rec,
                    &format!("world/teams/{k}"),
                    &t.sys,
                    &cp.s,
                    xd,
                    &xqd,
                    &t.tens,
                ) {
                    tracing::warn!("rerun: {e}");
                }
            }
            for cp in t.copies.iter().filter(|c| c.alive) {
                let q = t.sys.diagnostics(&cp.s, &cp.cmd).q_norm_err;
                rec.log(
                    format!("plots/cable/log10_q_norm_err/{k}/{}", cp.name),
                    &rerun::Scalars::single(q.max(1e-17).log10()),
                )?;
            }
        }
        if let Some(l) = world.leader_state().filter(|_| world.flies_on_graph()) {
            rec.log(
                "world/leader",
                &rerun::Points3D::new([[l.pos[0] as f32, l.pos[1] as f32, l.pos[2] as f32]])
                    .with_radii([0.15])
                    .with_colors([rerun::Color::from_rgb(255, 255, 255)])
                    .with_labels(["leader"]),
            )?;
        }
        // Live graph, coloured by link state: green while both ends are alive and were heard
        // last tick, orange when a share went missing (a lossy or late link), red once an
        // end's agent is lost. Edges to a docked vehicle are not drawn.
        self.strips.clear();
        self.strip_colors.clear();
        if !world.flies_on_graph() {
            return Ok(());
        }
        let phase = world.phase().min(self.edges.len() - 1);
        for &(j, i) in &self.edges[phase] {
            if world.is_docked(i) || world.is_docked(j) {
                continue;
            }
            let lost = |k: usize| world.status[k] == AgentStatus::Lost;
            let heard = |k: usize| world.contributed.contains(k);
            let c = if lost(i) || lost(j) {
                rerun::Color::from_rgb(200, 40, 40)
            } else if heard(j) && heard(i) {
                rerun::Color::from_rgb(120, 210, 120)
            } else {
                rerun::Color::from_rgb(240, 160, 40)
            };
            self.strips.push([self.pos[j], self.pos[i]]);
            self.strip_colors.push(c);
        }
        rec.log(
            "world/graph",
            &rerun::LineStrips3D::new(self.strips.iter().map(|s| s.to_vec()))
                .with_colors(self.strip_colors.iter().copied())
                .with_radii([0.02]),
        )?;
        Ok(())
    }

    /// This tick is logged (`[recording] every`).
    pub fn due(&self, world: &WorldCore) -> bool {
        world.tick.is_multiple_of(self.every)
    }

    /// One sample of a time series at the current tick (the metrics plug-ins' plots).
    pub fn scalar(&self, path: &rerun::EntityPath, v: f64) {
        if let Err(e) = self.rec.log(path.clone(), &rerun::Scalars::single(v)) {
            tracing::warn!("rerun log failed: {e}");
        }
    }

    /// The recording's event panel, for the run's one event path (`outputs::EventLog`).
    pub fn event_panel(&self) -> EventPanel {
        EventPanel(self.rec.clone())
    }

    pub fn flush(&self) {
        let _ = self.rec.flush_blocking();
    }
}

/// The recording's `/events` text log. Only `outputs::EventLog` writes to it, so an event
/// reaches the viewer exactly when it reaches `events.log`.
pub struct EventPanel(rerun::RecordingStream);

impl EventPanel {
    pub fn log(&self, t: f64, text: &str) {
        self.0.set_duration_secs("sim_time", t);
        if let Err(e) = self.0.log("events", &rerun::TextLog::new(text)) {
            tracing::warn!("rerun log failed: {e}");
        }
    }
}

impl Drop for Viz {
    fn drop(&mut self) {
        let _ = self.rec.flush_blocking();
    }
}

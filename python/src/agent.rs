//! Python flight software as a real agent process of a distributed run: `skein run
//! scenario.toml --external uav3` starts everything but uav3, and `run_agent(run_dir, "uav3",
//! update)` joins over zenoh through `skein_agent::process::run_with` — the subscriptions,
//! lockstep, postcard codec, command keys and liveliness token of every Rust agent.
//!
//! Each tick the Python `update(state, shares, leader)` returns an action, flown through the
//! vehicle's own control stack ([`ExternalFlight`]). A Python exception in `update` ends the
//! process with its traceback, as a crashed flight computer would: the world detects the loss.

use std::path::{Path, PathBuf};

use numpy::IntoPyArray;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde::Deserialize;
use skein_agent::flight::external::{ActionKind, ExternalFlight};
use skein_agent::guidance::consensus::Neighbourhood;
use skein_agent::Flight;
use skein_core::bus::BusConfig;
use skein_core::msg::{CmdMsg, LeaderMsg, ShareMsg, StateMsg};
use skein_core::scenario::Scenario;

/// What the launcher writes for anyone joining the run (`run.toml`).
#[derive(Deserialize)]
struct RunFile {
    run_id: String,
    zenoh: String,
    lowlatency: bool,
    scenario: PathBuf,
    #[serde(default)]
    realtime: bool,
    #[serde(default)]
    secure: bool,
    /// `--tls` runs: the folder of the run's CA and its certificates.
    #[serde(default)]
    tls_dir: Option<PathBuf>,
}

/// An external agent's zenoh credentials in a `--secure` run (`external/<id>.toml`).
#[derive(Deserialize)]
struct Credentials {
    user: String,
    password: String,
}

fn read_toml<T: serde::de::DeserializeOwned>(path: &Path) -> PyResult<T> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| PyValueError::new_err(format!("{}: {e}", path.display())))?;
    toml::from_str(&text).map_err(|e| PyValueError::new_err(format!("{}: {e}", path.display())))
}

fn run_file(run_dir: &Path) -> PyResult<(RunFile, Scenario)> {
    let run: RunFile = read_toml(&run_dir.join("run.toml"))?;
    let scn = skein_runner::load::load(&run.scenario, None)
        .map_err(|e| PyValueError::new_err(format!("{e:#}")))?;
    Ok((run, scn))
}

struct PyFlight {
    ext: ExternalFlight,
    update: Py<PyAny>,
    ids: Vec<String>,
}

fn vec3<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, numpy::PyArray1<f64>> {
    v.to_vec().into_pyarray(py)
}

impl PyFlight {
    fn call(
        &self,
        py: Python<'_>,
        nav: &StateMsg,
        shares: &[ShareMsg],
        leader: Option<&LeaderMsg>,
    ) -> PyResult<Vec<f64>> {
        py.check_signals()?;
        let s = &nav.sensed;
        let st = PyDict::new(py);
        st.set_item("t", nav.t)?;
        st.set_item("tick", nav.tick)?;
        st.set_item("phase", nav.phase)?;
        st.set_item("pos", vec3(py, &s.pos))?;
        st.set_item("vel", vec3(py, &s.vel))?;
        st.set_item("quat", vec3(py, &s.quat))?;
        st.set_item("omega", vec3(py, &s.omega))?;
        st.set_item("agl", nav.agl)?;
        let sh = PyList::empty(py);
        for m in shares {
            let d = PyDict::new(py);
            d.set_item("agent", self.ids.get(m.agent as usize).map(String::as_str))?;
            d.set_item("index", m.agent)?;
            d.set_item("tick", m.tick)?;
            d.set_item("pos", vec3(py, &m.pos))?;
            d.set_item("vel", vec3(py, &m.vel))?;
            sh.append(d)?;
        }
        let ld = match leader {
            Some(l) => {
                let d = PyDict::new(py);
                d.set_item("t", l.t)?;
                d.set_item("pos", vec3(py, &l.pos))?;
                d.set_item("vel", vec3(py, &l.vel))?;
                d.set_item("acc", vec3(py, &l.acc))?;
                d.into_any()
            }
            None => py.None().into_bound(py),
        };
        let out = self.update.call1(py, (st, sh, ld))?;
        out.extract::<Vec<f64>>(py)
    }
}

impl Flight for PyFlight {
    fn update(
        &mut self,
        st: &StateMsg,
        shares: &[ShareMsg],
        leader: Option<&LeaderMsg>,
    ) -> (CmdMsg, ShareMsg) {
        let nav = *self.ext.observe(st);
        let action = Python::attach(|py| {
            self.call(py, &nav, shares, leader).inspect_err(|e| {
                e.print(py);
            })
        });
        let r = match action {
            Ok(a) => self.ext.act(&a).map_err(|e| e.to_string()),
            Err(e) => Err(format!("update() raised {e}")),
        };
        match r {
            Ok(c) => c,
            Err(e) => {
                // A crashed flight computer: the world sees the liveliness token vanish.
                eprintln!("skein agent (python): {e}; exiting");
                std::process::exit(1);
            }
        }
    }
}

/// Join the run in `run_dir` as agent `id`, flying `update(state, shares, leader) -> action`
/// until the world ends the run. Returns how it ended: "finished", "world_lost" or
/// "no_world".
#[pyfunction]
#[pyo3(signature = (run_dir, id, update, action = "acceleration"))]
pub fn run_agent(
    py: Python<'_>,
    run_dir: PathBuf,
    id: String,
    update: Py<PyAny>,
    action: &str,
) -> PyResult<&'static str> {
    let (run, scn) = run_file(&run_dir)?;
    let index = skein_agent::process::index_of(&scn, &id)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let kind = ActionKind::parse(action).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let ext =
        ExternalFlight::new(&scn, index, kind).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let mut bus = BusConfig::client(&run.zenoh, run.lowlatency);
    let cred = run_dir.join("external").join(format!("{id}.toml"));
    if let Some(dir) = &run.tls_dir {
        // Mutual TLS: this agent's certificate is its identity.
        bus.tls = Some(skein_core::bus::TlsFiles {
            ca: dir.join("ca.pem"),
            cert: dir.join(format!("{id}.pem")),
            key: dir.join(format!("{id}.key")),
        });
    } else if run.secure {
        if !cred.exists() {
            return Err(PyValueError::new_err(format!(
                "{}: a --secure run, and no zenoh user for {id}: was it started with --external {id}?",
                cred.display()
            )));
        }
        let c: Credentials = read_toml(&cred)?;
        bus.credentials = Some((c.user, c.password));
    }
    let secrets = run_dir.join("secrets.toml");
    let key = if secrets.exists() {
        skein_core::auth::load_keys(&secrets)
            .map_err(|e| PyValueError::new_err(e.to_string()))?
            .get(&id)
            .copied()
    } else {
        None
    };
    let realtime = run.realtime || scn.raw.time.mode == skein_core::scenario::Mode::Realtime;
    let flight = Box::new(PyFlight {
        ext,
        update,
        ids: scn.topology.nodes.clone(),
    });
    let args = skein_agent::process::AgentArgs {
        telemetry: skein_agent::telemetry::TelemetryConfig {
            save: None,
            connect: None,
            recording_id: run.run_id.clone(),
            every: 2,
        },
        scenario: scn,
        id,
        run_id: run.run_id,
        bus,
        realtime,
        key,
        nan_at: None,
        // Launched beside the world on one machine: its loss is final.
        rejoin: std::time::Duration::ZERO,
    };
    let exit = py
        .detach(|| skein_agent::process::run_with(args, flight))
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    use skein_agent::process::AgentExit;
    Ok(match exit {
        AgentExit::Finished => "finished",
        AgentExit::WorldLost => "world_lost",
        AgentExit::NoWorld => "no_world",
    })
}

/// What agent `id` of the run in `run_dir` knows from its own parameter set: its index, the
/// control time step, the consensus gains, and per phase its in-neighbours with their weights,
/// its pinning gain and every vehicle's formation offset (NED).
#[pyfunction]
pub fn agent_info<'py>(
    py: Python<'py>,
    run_dir: PathBuf,
    id: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let (_, scn) = run_file(&run_dir)?;
    let index = skein_agent::process::index_of(&scn, id)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let nbhd = Neighbourhood::new(&scn, index);
    let d = PyDict::new(py);
    d.set_item("index", index)?;
    d.set_item("agents", scn.topology.nodes.clone())?;
    d.set_item("dt", scn.raw.time.control_dt)?;
    let c = &scn.raw.control;
    d.set_item("k_x", c.k_x)?;
    d.set_item("k_v", c.k_v)?;
    d.set_item("a_max", c.a_max)?;
    let phases = PyList::empty(py);
    for p in 0..scn.phases.len() {
        let ph = PyDict::new(py);
        let nb: Vec<(String, f64)> = nbhd
            .in_neighbours(p)
            .iter()
            .map(|&(j, a)| (scn.topology.nodes[j].clone(), a))
            .collect();
        ph.set_item("neighbours", nb)?;
        ph.set_item("pin", nbhd.pin(p))?;
        let offs: Vec<[f64; 3]> = scn.offsets_ned(p).iter().map(|o| [o.x, o.y, o.z]).collect();
        ph.set_item("offsets", offs)?;
        phases.append(ph)?;
    }
    d.set_item("phases", phases)?;
    Ok(d)
}

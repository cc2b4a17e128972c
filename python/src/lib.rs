//! `skein._skein`, the extension under the `skein` Python package:
//! - `World`: one in-process world stepped tick by tick (the PettingZoo and Gymnasium layers
//!   in `python/skein/env.py` sit on it);
//! - `VecWorld`: many worlds stepped in parallel in Rust, one thread per core;
//! - `run_agent`: Python flight software joining a distributed run over zenoh as a real agent
//!   process, with the Rust codec, lockstep, keys and liveliness.
//!
//! The GIL is released while the world steps. Observations reach NumPy without a copy (each
//! is a Rust `Vec` moved into its array).

mod agent;
mod env;

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray3};
use pyo3::exceptions::{PyIndexError, PyValueError};
use pyo3::prelude::*;
use skein_agent::flight::external::ActionKind;
use skein_core::scenario::{Scenario, VehicleKind};
use std::sync::{mpsc, Arc, Mutex, PoisonError};

use env::{Env, EnvError};

fn value_err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

impl From<EnvError> for PyErr {
    fn from(e: EnvError) -> Self {
        value_err(e)
    }
}

/// A scenario file, as `skein run` loads it, with an optional duration override (s).
fn load(path: &str, duration: Option<f64>) -> PyResult<Scenario> {
    skein_runner::load::load(std::path::Path::new(path), duration).map_err(|e| value_err(format!("{e:#}")))
}

/// One in-process world whose `agents` (node ids; all when None) are flown by `action`s:
/// "acceleration", "thrust_rates" or "rotors".
#[pyclass(module = "skein._skein")]
struct World {
    // A Mutex only to make the class Sync (Python may share it between threads); every
    // method takes &mut self, so it is never contended.
    env: Mutex<Env>,
}

#[pymethods]
impl World {
    #[new]
    #[pyo3(signature = (scenario, action = "acceleration", agents = None, seed = None, duration = None))]
    fn new(
        scenario: &str,
        action: &str,
        agents: Option<Vec<String>>,
        seed: Option<u64>,
        duration: Option<f64>,
    ) -> PyResult<Self> {
        let scn = load(scenario, duration)?;
        let kind = ActionKind::parse(action).map_err(value_err)?;
        let seed = seed.unwrap_or(scn.raw.seed);
        Ok(Self {
            env: Mutex::new(Env::new(scn, kind, agents.as_deref(), seed)?),
        })
    }

    /// Every vehicle of the topology, in node order.
    #[getter]
    fn agents(&mut self) -> Vec<String> {
        self.e().scn.topology.nodes.clone()
    }

    /// The vehicles flown by actions, in the order of `step`'s actions.
    #[getter]
    fn controlled(&mut self) -> Vec<String> {
        let env = self.e();
        let nodes = &env.scn.topology.nodes;
        env.controlled.iter().map(|&i| nodes[i].clone()).collect()
    }

    /// Each controlled vehicle's kind: "multirotor" or "airship".
    #[getter]
    fn kinds(&mut self) -> Vec<&'static str> {
        let env = self.e();
        env.controlled
            .iter()
            .map(|&i| match env.scn.kinds[i] {
                VehicleKind::Airship => "airship",
                _ => "multirotor",
            })
            .collect()
    }

    #[getter]
    fn dt(&mut self) -> f64 {
        self.e().scn.raw.time.control_dt
    }

    #[getter]
    fn duration(&mut self) -> f64 {
        self.e().scn.raw.duration
    }

    #[getter]
    fn t(&mut self) -> f64 {
        self.e().t()
    }

    #[getter]
    fn seed(&mut self) -> u64 {
        self.e().seed
    }

    /// Length of controlled agent `c`'s observation.
    fn obs_dim(&mut self, c: usize) -> PyResult<usize> {
        let i = self.index(c)?;
        Ok(self.e().obs_dim(i))
    }

    /// Controlled agent `c`'s action bounds `(low, high)`.
    #[allow(clippy::type_complexity)]
    fn action_bounds<'py>(
        &mut self,
        py: Python<'py>,
        c: usize,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
        let i = self.index(c)?;
        let (l, h) = self.e().act_bounds(i);
        Ok((l.into_pyarray(py), h.into_pyarray(py)))
    }

    #[getter]
    fn state_dim(&mut self) -> usize {
        self.e().state_dim()
    }

    /// Start over; the same seed replays the same episode bit for bit.
    fn reset(&mut self, py: Python<'_>, seed: u64) -> PyResult<()> {
        let env = self.e();
        py.detach(|| env.reset(seed)).map_err(Into::into)
    }

    /// Every controlled agent's observation this tick.
    fn observe<'py>(&mut self, py: Python<'py>) -> Vec<Bound<'py, PyArray1<f64>>> {
        let env = self.e();
        (0..env.controlled.len())
            .map(|c| {
                let i = env.controlled[c];
                let mut v = vec![0.0; env.obs_dim(i)];
                env.observe(i, &mut v);
                v.into_pyarray(py)
            })
            .collect()
    }

    /// One tick with one action per controlled agent. Returns the next observations, the
    /// default rewards, each agent's end ("crash", "collision", "terrain" or None) and whether
    /// the duration is up.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: Vec<PyReadonlyArray1<'py, f64>>,
    ) -> PyResult<(
        Vec<Bound<'py, PyArray1<f64>>>,
        Bound<'py, PyArray1<f64>>,
        Vec<Option<&'static str>>,
        bool,
    )> {
        let slices: Vec<&[f64]> = actions
            .iter()
            .map(|a| a.as_slice().map_err(value_err))
            .collect::<PyResult<_>>()?;
        {
            let env = self.e();
            py.detach(|| env.step(&slices))?;
        }
        let env = self.e();
        let rewards: Vec<f64> = env.controlled.iter().map(|&i| env.reward(i)).collect();
        let ended = env
            .controlled
            .iter()
            .map(|&i| env.ended[i].map(|e| e.as_str()))
            .collect();
        let truncated = env.truncated();
        Ok((self.observe(py), rewards.into_pyarray(py), ended, truncated))
    }

    /// The global truth (per vehicle pos, vel, quat, rates; the leader; the time).
    fn state<'py>(&mut self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let env = self.e();
        let mut v = vec![0.0; env.state_dim()];
        env.state(&mut v);
        v.into_pyarray(py)
    }
}

impl World {
    fn e(&mut self) -> &mut Env {
        self.env.get_mut().unwrap_or_else(PoisonError::into_inner)
    }

    fn index(&mut self, c: usize) -> PyResult<usize> {
        self.e()
            .controlled
            .get(c)
            .copied()
            .ok_or_else(|| PyIndexError::new_err(format!("no controlled agent {c}")))
    }
}

/// One thread's share of a [`VecWorld`]: its worlds, its actions in, its outputs out.
struct Group {
    envs: Vec<Env>,
    /// A world's next-episode seed, when it starts over this step.
    seeds: Vec<Option<u64>>,
    acts: Vec<f64>,
    obs: Vec<f64>,
    rew: Vec<f64>,
    term: Vec<bool>,
    trunc: Vec<bool>,
    /// (controlled agents, action size, observation size)
    dims: (usize, usize, usize),
    err: Option<String>,
}

impl Group {
    /// Step (or restart) every world, then write its observations, rewards and ends.
    fn run(&mut self) {
        let (nc, na, no) = self.dims;
        self.err = None;
        for (m, env) in self.envs.iter_mut().enumerate() {
            self.rew[m * nc..(m + 1) * nc].fill(0.0);
            self.term[m * nc..(m + 1) * nc].fill(false);
            self.trunc[m] = false;
            let r = match self.seeds[m] {
                Some(s) => env.reset(s),
                None => {
                    let acts: Vec<&[f64]> = (0..nc)
                        .map(|c| &self.acts[(m * nc + c) * na..(m * nc + c + 1) * na])
                        .collect();
                    env.step(&acts).map(|()| {
                        for (c, &i) in env.controlled.iter().enumerate() {
                            self.rew[m * nc + c] = env.reward(i);
                            self.term[m * nc + c] = env.ended[i].is_some();
                        }
                        self.trunc[m] = env.truncated();
                    })
                }
            };
            if let Err(e) = r {
                self.err = Some(e.0);
                return;
            }
            for c in 0..nc {
                let i = env.controlled[c];
                let k = (m * nc + c) * no;
                env.observe(i, &mut self.obs[k..k + no]);
            }
        }
    }
}

fn lock(g: &Mutex<Group>) -> std::sync::MutexGuard<'_, Group> {
    g.lock().unwrap_or_else(PoisonError::into_inner)
}

/// `num_envs` worlds of one scenario, each with the same controlled agents (whose
/// observations and actions must have one size), stepped in parallel in Rust: the calling
/// thread steps the first group of worlds, one persistent worker thread per further core
/// steps each other group (woken per step; spawning threads per step cost more than a small
/// batch's work on these VMs). A world whose episode ended (every controlled agent ended, or
/// the duration is up) starts the next episode on the following step, with the next seed
/// (gymnasium's next-step autoreset).
#[pyclass(module = "skein._skein")]
struct VecWorld {
    groups: Vec<Arc<Mutex<Group>>>,
    /// Wakes worker k (group k + 1) for one step.
    wake: Vec<mpsc::Sender<()>>,
    done: Mutex<mpsc::Receiver<()>>,
    num_envs: usize,
    n_ctrl: usize,
    needs_reset: Vec<bool>,
    next_seed: u64,
    obs_dim: usize,
    act_dim: usize,
}

#[pymethods]
impl VecWorld {
    #[new]
    #[pyo3(signature = (scenario, num_envs, action = "acceleration", agents = None, seed = 0, duration = None, threads = None))]
    fn new(
        scenario: &str,
        num_envs: usize,
        action: &str,
        agents: Option<Vec<String>>,
        seed: u64,
        duration: Option<f64>,
        threads: Option<usize>,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(value_err("num_envs must be at least 1"));
        }
        let scn = load(scenario, duration)?;
        let kind = ActionKind::parse(action).map_err(value_err)?;
        let mut envs = (0..num_envs)
            .map(|e| Env::new(scn.clone(), kind, agents.as_deref(), seed + e as u64))
            .collect::<Result<Vec<_>, _>>()?;
        let first = &mut envs[0];
        let dims: Vec<(usize, usize)> = first
            .controlled
            .clone()
            .into_iter()
            .map(|i| (first.obs_dim(i), first.act_bounds(i).0.len()))
            .collect();
        if dims.is_empty() {
            return Err(value_err("VecWorld needs at least one controlled agent"));
        }
        if dims.windows(2).any(|w| w[0] != w[1]) {
            return Err(value_err(format!(
                "VecWorld needs controlled agents with one observation and action size; got {dims:?}"
            )));
        }
        let (nc, (no, na)) = (dims.len(), dims[0]);
        let threads = threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
            .clamp(1, num_envs);
        let chunk = num_envs.div_ceil(threads);
        let mut groups = Vec::new();
        while !envs.is_empty() {
            let rest = envs.split_off(chunk.min(envs.len()));
            let m = envs.len();
            groups.push(Arc::new(Mutex::new(Group {
                envs: std::mem::replace(&mut envs, rest),
                seeds: vec![None; m],
                acts: vec![0.0; m * nc * na],
                obs: vec![0.0; m * nc * no],
                rew: vec![0.0; m * nc],
                term: vec![false; m * nc],
                trunc: vec![false; m],
                dims: (nc, na, no),
                err: None,
            })));
        }
        let (done_tx, done) = mpsc::channel();
        let mut wake = Vec::new();
        for g in groups.iter().skip(1) {
            let (tx, rx) = mpsc::channel::<()>();
            let (g, done_tx) = (g.clone(), done_tx.clone());
            // Ends when the VecWorld is dropped (its sender with it).
            std::thread::Builder::new()
                .name("skein-vecworld".into())
                .spawn(move || {
                    while rx.recv().is_ok() {
                        lock(&g).run();
                        if done_tx.send(()).is_err() {
                            break;
                        }
                    }
                })
                .map_err(value_err)?;
            wake.push(tx);
        }
        Ok(Self {
            groups,
            wake,
            done: Mutex::new(done),
            num_envs,
            n_ctrl: nc,
            needs_reset: vec![false; num_envs],
            next_seed: seed + num_envs as u64,
            obs_dim: no,
            act_dim: na,
        })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.num_envs
    }

    #[getter]
    fn num_agents(&self) -> usize {
        self.n_ctrl
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    #[getter]
    fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// Controlled agent 0's action bounds (every controlled agent has the same kind).
    #[allow(clippy::type_complexity)]
    fn action_bounds<'py>(
        &mut self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let mut g = lock(&self.groups[0]);
        let env = &mut g.envs[0];
        let i = env.controlled[0];
        let (l, h) = env.act_bounds(i);
        (l.into_pyarray(py), h.into_pyarray(py))
    }

    /// Reset every world, world e with seed `seed + e`; observations (E, C, O).
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let mut e = 0;
        for g in &self.groups {
            let mut g = lock(g);
            for s in g.seeds.iter_mut() {
                *s = Some(seed + e);
                e += 1;
            }
        }
        self.next_seed = seed + self.num_envs as u64;
        self.needs_reset.fill(false);
        self.run_all(py)?;
        Ok(self.gather().0.into_pyarray(py))
    }

    /// One tick of every world: actions (E, C, A). Returns observations (E, C, O), rewards
    /// (E, C), terminated (E, C) and truncated (E,).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray3<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray3<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<bool>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let (ne, nc, na) = (self.num_envs, self.n_ctrl, self.act_dim);
        let a = actions.as_array();
        if a.shape() != [ne, nc, na] {
            return Err(value_err(format!(
                "actions have shape {:?}, expected ({ne}, {nc}, {na})",
                a.shape()
            )));
        }
        let copy;
        let flat = match a.as_slice() {
            Some(f) => f,
            None => {
                copy = a.as_standard_layout().into_owned();
                copy.as_slice().expect("standard layout")
            }
        };
        // Each group gets its worlds' actions, and the seeds of those that ended last step.
        let mut e = 0;
        for g in &self.groups {
            let mut g = lock(g);
            let m = g.envs.len();
            g.acts
                .copy_from_slice(&flat[e * nc * na..(e + m) * nc * na]);
            for k in 0..m {
                g.seeds[k] = self.needs_reset[e + k].then(|| {
                    self.next_seed += 1;
                    self.next_seed - 1
                });
            }
            e += m;
        }
        self.run_all(py)?;
        let (obs, rew, term, trunc) = self.gather();
        let mut e = 0;
        for g in &self.groups {
            let g = lock(g);
            for (m, env) in g.envs.iter().enumerate() {
                self.needs_reset[e + m] = g.seeds[m].is_none()
                    && (g.trunc[m] || env.controlled.iter().all(|&i| env.ended[i].is_some()));
            }
            e += g.envs.len();
        }
        Ok((
            obs.into_pyarray(py),
            rew.into_pyarray(py),
            term.into_pyarray(py),
            trunc.into_pyarray(py),
        ))
    }
}

impl VecWorld {
    /// One step of every group: the workers' in parallel with group 0 on this thread.
    fn run_all(&mut self, py: Python<'_>) -> PyResult<()> {
        let (groups, wake, done) = (&self.groups, &self.wake, &self.done);
        let err = py.detach(|| {
            for w in wake {
                let _ = w.send(());
            }
            lock(&groups[0]).run();
            let done = done.lock().unwrap_or_else(PoisonError::into_inner);
            for _ in wake {
                if done.recv().is_err() {
                    return Some("a VecWorld worker died".to_string());
                }
            }
            groups.iter().find_map(|g| lock(g).err.clone())
        });
        match err {
            Some(e) => Err(value_err(e)),
            None => Ok(()),
        }
    }

    /// The groups' outputs, in world order.
    fn gather(&self) -> (Array3<f64>, Array2<f64>, Array2<bool>, Vec<bool>) {
        let (ne, nc, no) = (self.num_envs, self.n_ctrl, self.obs_dim);
        let mut obs = Vec::with_capacity(ne * nc * no);
        let mut rew = Vec::with_capacity(ne * nc);
        let mut term = Vec::with_capacity(ne * nc);
        let mut trunc = Vec::with_capacity(ne);
        for g in &self.groups {
            let g = lock(g);
            obs.extend_from_slice(&g.obs);
            rew.extend_from_slice(&g.rew);
            term.extend_from_slice(&g.term);
            trunc.extend_from_slice(&g.trunc);
        }
        (
            Array3::from_shape_vec((ne, nc, no), obs).expect("sizes"),
            Array2::from_shape_vec((ne, nc), rew).expect("sizes"),
            Array2::from_shape_vec((ne, nc), term).expect("sizes"),
            trunc,
        )
    }
}

#[pymodule]
fn _skein(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // A Python agent's zenoh gets a Rust agent's thread pools, the queued form: it may join a
    // --secure or --tls run.
    skein_core::bus::init_runtime(false);
    m.add_class::<World>()?;
    m.add_class::<VecWorld>()?;
    m.add_function(wrap_pyfunction!(agent::run_agent, m)?)?;
    m.add_function(wrap_pyfunction!(agent::agent_info, m)?)?;
    Ok(())
}

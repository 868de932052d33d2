//! `hpr_sim._core`: the simulation core (`sim::env`) for Python. The Python package
//! (`python/hpr_sim`) builds the PettingZoo and Gymnasium environments on it; this module is
//! its engine and is not meant to be used alone.
//!
//! - [`PyScenario`] (`Scenario`): a scenario loaded, parsed, generated or built in;
//! - [`Batch`]: K runs stepped together; [`Batch::step`] plays one step of every run on the
//!   machine's cores with the GIL released, and [`Batch::observations`] builds observations the
//!   same way;
//! - [`run`]: a whole run of built-in agents, as `hpr run --in-process` makes it.
//!
//! Arrays cross as little-endian `bytes` (`numpy.frombuffer` reads them without a copy); every
//! error is a `ValueError` naming what was wrong, never a crash of the interpreter.

use pyo3::exceptions::{PyIndexError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use rayon::prelude::*;
use scenarios::generate::{try_generate, GeneratorConfig};
use scenarios::Scenario;
use sim::env::{Env, EnvOptions, MapCursor, Observation, Stepped};
use sim::RunOptions;
use std::sync::{Arc, Mutex, MutexGuard};

/// A scenario: the true graph, the robot types and the robots.
#[pyclass(module = "hpr_sim._core", name = "Scenario", frozen)]
#[derive(Clone)]
struct PyScenario {
    inner: Arc<Scenario>,
}

fn bad<E: std::fmt::Display>(error: E) -> PyErr {
    PyValueError::new_err(error.to_string())
}

#[pymethods]
impl PyScenario {
    /// Loads a scenario file (`.toml`, or a TCGRE instance `.json`).
    #[staticmethod]
    fn load(path: &str) -> PyResult<PyScenario> {
        let scenario = scenarios::load(std::path::Path::new(path)).map_err(bad)?;
        Ok(PyScenario { inner: Arc::new(scenario) })
    }

    /// Parses a scenario's TOML text; `origin` names it in errors.
    #[staticmethod]
    #[pyo3(signature = (text, origin = "<string>"))]
    fn parse(text: &str, origin: &str) -> PyResult<PyScenario> {
        let scenario = scenarios::parse_toml(text, origin).map_err(bad)?;
        Ok(PyScenario { inner: Arc::new(scenario) })
    }

    /// A scenario shipped with hpr (`default`, `support-pays`, `three-types`).
    #[staticmethod]
    fn builtin(name: &str) -> PyResult<PyScenario> {
        let scenario = scenarios::builtin(name).ok_or_else(|| {
            let names: Vec<&str> = scenarios::BUILTIN.iter().map(|(n, _)| *n).collect();
            PyValueError::new_err(format!("no built-in scenario {name:?} (there are {})", names.join(", ")))
        })?;
        Ok(PyScenario { inner: Arc::new(scenario) })
    }

    /// A generated scenario: `config` is the generator's settings as JSON (the fields of
    /// `hpr generate`: `n_nodes`, `family`, `edge_prob`, `n_robots`, `n_types`, `seed`, ...,
    /// and `params`, the run parameters it changes: `{"sensing_factor": 0.1}`).
    #[staticmethod]
    fn generate(config: &str) -> PyResult<PyScenario> {
        let invalid = |e: serde_json::Error| PyValueError::new_err(format!("generate: {e}"));
        let mut value: serde_json::Value = serde_json::from_str(config).map_err(invalid)?;
        // `params` names only the run parameters it changes; the others keep their defaults.
        if let Some(params) = value.get_mut("params").and_then(|p| p.as_object_mut()) {
            let defaults = serde_json::to_value(scenarios::RunParams::default()).map_err(invalid)?;
            let serde_json::Value::Object(mut merged) = defaults else { unreachable!("a struct is an object") };
            for (key, given) in std::mem::take(params) {
                if !merged.contains_key(&key) {
                    let known: Vec<&str> = merged.keys().map(String::as_str).collect();
                    return Err(PyValueError::new_err(format!(
                        "generate: unknown run parameter {key:?} in params (there are {})",
                        known.join(", ")
                    )));
                }
                merged.insert(key, given);
            }
            *params = merged;
        }
        let config: GeneratorConfig = serde_json::from_value(value).map_err(invalid)?;
        let scenario = try_generate(&config).map_err(|e| PyValueError::new_err(format!("generate: {e}")))?;
        Ok(PyScenario { inner: Arc::new(scenario) })
    }

    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    #[getter]
    fn n_nodes(&self) -> usize {
        self.inner.n_nodes
    }

    #[getter]
    fn n_edges(&self) -> usize {
        self.inner.edges.len()
    }

    #[getter]
    fn n_robots(&self) -> usize {
        self.inner.robots.len()
    }

    #[getter]
    fn n_types(&self) -> usize {
        self.inner.types.len()
    }

    /// The run seed the scenario carries.
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.params.seed
    }

    /// The largest number of edges at one node.
    #[getter]
    fn max_degree(&self) -> usize {
        let mut degree = vec![0usize; self.inner.n_nodes];
        for edge in &self.inner.edges {
            degree[edge.u] += 1;
            degree[edge.v] += 1;
        }
        degree.into_iter().max().unwrap_or(0)
    }

    /// The robots as `(type, start, goal)`.
    fn robots(&self) -> Vec<(usize, usize, usize)> {
        self.inner.robots.iter().map(|r| (r.robot_type, r.start, r.goal)).collect()
    }

    /// The scenario as TOML (what `hpr run` reads).
    fn to_toml(&self) -> String {
        scenarios::to_toml(&self.inner)
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}: {} nodes, {} edges, {} robots of {} types)",
            self.inner.name,
            self.inner.n_nodes,
            self.inner.edges.len(),
            self.inner.robots.len(),
            self.inner.types.len()
        )
    }
}

fn run_options(algo: &str, solver: &str, seed: Option<u64>, maps: sim::MapRecording) -> PyResult<RunOptions> {
    let entry = agent::algorithms::find(algo).ok_or_else(|| {
        PyValueError::new_err(format!("unknown algorithm {algo:?} (there are {})", agent::algorithms::names()))
    })?;
    if tcgre::solvers::find(solver).is_none() {
        return Err(PyValueError::new_err(format!(
            "unknown solver {solver:?} (there are {})",
            tcgre::solvers::names()
        )));
    }
    Ok(RunOptions { algo: entry.spec(), solver: solver.to_string(), seed, maps, ..RunOptions::default() })
}

/// A run to start: `(k, scenario, driven, seed, group_plans, auto_supports, record)`.
type ResetRow = (usize, PyScenario, Vec<bool>, Option<u64>, bool, bool, bool);

/// An asked robot as Python sees it: `(robot, node, options, advice)`.
type AskedRow = (usize, u32, Vec<u32>, u32);

/// One run's moves: `(robot, node to move to or None to stay)`.
type Moves = Vec<(usize, Option<protocol::NodeId>)>;

/// K runs stepped together (K = 1 for one environment).
#[pyclass(module = "hpr_sim._core")]
struct Batch {
    /// Each run behind a lock of its own: a run's agents are `Send`, not `Sync`, and Python may
    /// share the batch between threads. `step` takes `&mut self` and needs no locking.
    envs: Vec<Mutex<Option<Env>>>,
    algo: String,
    solver: String,
}

/// One run's step as Python receives it.
struct StepOut {
    costs: Vec<f64>,
    supports_given: Vec<u32>,
    supports_received: Vec<u32>,
    positions: Vec<u32>,
    steps: Vec<u32>,
    violations: Vec<(u32, u32, String)>,
}

impl StepOut {
    fn of(stepped: &Stepped, n_robots: usize) -> StepOut {
        let mut out = StepOut {
            costs: vec![0.0; n_robots],
            supports_given: vec![0; n_robots],
            supports_received: vec![0; n_robots],
            positions: Vec::new(),
            steps: Vec::new(),
            violations: stepped.violations.iter().map(|v| (v.step, v.robot, v.what.clone())).collect(),
        };
        for event in &stepped.events {
            for (r, cost) in event.costs.iter().enumerate() {
                out.costs[r] += cost;
            }
            for support in &event.supports {
                out.supports_given[support.supporter as usize] += 1;
                out.supports_received[support.receiver as usize] += 1;
            }
            out.positions.clone_from(&event.next_positions);
            out.steps.push(event.step);
        }
        out
    }
}

impl Batch {
    /// Run k, locked (a poisoned lock is a run whose step panicked: it is given as it is).
    fn env(&self, k: usize) -> PyResult<EnvRef<'_>> {
        let slot = self
            .envs
            .get(k)
            .ok_or_else(|| PyIndexError::new_err(format!("no run {k} in a batch of {}", self.envs.len())))?;
        let guard = slot.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if guard.is_none() {
            return Err(PyRuntimeError::new_err(format!("run {k} was not reset")));
        }
        Ok(EnvRef(guard))
    }
}

/// A locked run that is known to exist.
struct EnvRef<'a>(MutexGuard<'a, Option<Env>>);

impl std::ops::Deref for EnvRef<'_> {
    type Target = Env;
    fn deref(&self) -> &Env {
        self.0.as_ref().expect("checked by Batch::env")
    }
}

impl std::ops::DerefMut for EnvRef<'_> {
    fn deref_mut(&mut self) -> &mut Env {
        self.0.as_mut().expect("checked by Batch::env")
    }
}

#[pymethods]
impl Batch {
    /// `n` runs of the built-in algorithm `algo` (with TCGRE solver `solver` inside Alg. 2).
    #[new]
    fn new(n: usize, algo: &str, solver: &str) -> PyResult<Batch> {
        run_options(algo, solver, None, sim::MapRecording::None)?;
        Ok(Batch { envs: (0..n).map(|_| Mutex::new(None)).collect(), algo: algo.into(), solver: solver.into() })
    }

    fn __len__(&self) -> usize {
        self.envs.len()
    }

    /// Starts runs anew: `runs[i] = (k, scenario, driven, seed, group_plans, auto_supports,
    /// record)`, `driven[r]` whether robot r's moves come from Python, `seed` the run's seed
    /// (`None`: the scenario's), the flags `sim::env::EnvOptions`'s (a recorded run records
    /// the robots' maps for the replay as `hpr run --maps auto` does). Built on the machine's
    /// cores, without the GIL.
    fn reset(&mut self, py: Python<'_>, runs: Vec<ResetRow>) -> PyResult<()> {
        for (k, ..) in &runs {
            if *k >= self.envs.len() {
                return Err(PyIndexError::new_err(format!("no run {k} in a batch of {}", self.envs.len())));
            }
        }
        let (algo, solver) = (self.algo.clone(), self.solver.clone());
        let built: Vec<(usize, Result<Env, String>)> = py.detach(|| {
            runs.into_par_iter()
                .map(|(k, scenario, driven, seed, group_plans, auto_supports, record)| {
                    let env_options = EnvOptions { group_plans, auto_supports, record };
                    let maps = if record { sim::MapRecording::Auto } else { sim::MapRecording::None };
                    let made = run_options(&algo, &solver, seed, maps).map_err(|e| e.to_string()).and_then(|options| {
                        Env::with_options(&scenario.inner, &options, &driven, env_options).map_err(|e| e.to_string())
                    });
                    (k, made)
                })
                .collect()
        });
        for (k, made) in built {
            *self.envs[k].get_mut().unwrap_or_else(std::sync::PoisonError::into_inner) =
                Some(made.map_err(PyValueError::new_err)?);
        }
        Ok(())
    }

    /// Run k's robots that must act: `(robot, node, options, advice)`, `advice` an index into
    /// `options` plus one (0: stay).
    fn asked(&self, k: usize) -> PyResult<Vec<AskedRow>> {
        let env = self.env(k)?;
        Ok(env
            .asked()
            .iter()
            .map(|a| {
                let options: Vec<u32> = a.options.iter().map(|n| n.0).collect();
                (a.robot, a.node.0, options, a.advice_index().unwrap_or(0))
            })
            .collect())
    }

    fn is_over(&self, k: usize) -> PyResult<bool> {
        Ok(self.env(k)?.is_over())
    }

    /// The step run k is in.
    fn step_index(&self, k: usize) -> PyResult<u32> {
        Ok(self.env(k)?.step())
    }

    fn n_robots(&self, k: usize) -> PyResult<usize> {
        Ok(self.env(k)?.n_robots())
    }

    fn is_failed(&self, k: usize, robot: usize) -> PyResult<bool> {
        let env = self.env(k)?;
        check_robots(&env, &[robot])?;
        Ok(env.is_failed(robot))
    }

    /// Hands robots of run k back to their built-in agents (`sim::env::Env::release`): the
    /// robots of agents that are done. Plays on, without the GIL, when nobody driven is left
    /// asked.
    fn release(&self, py: Python<'_>, k: usize, robots: Vec<usize>) -> PyResult<()> {
        let mut guard = self.env(k)?;
        let env: &mut Env = &mut guard;
        check_robots(env, &robots)?;
        py.detach(move || env.release(&robots));
        Ok(())
    }

    /// Observations of `robots` in run k (built without the GIL, across the cores): one dict
    /// each, arrays as bytes (`python/hpr_sim/_obs.py` reads them). `held[i]`: the robot's map
    /// as the caller holds it, `(version, nodes, edges, sensed)` (`map_size` of its last
    /// observation); the map's arrays then hold only what it gained since (`map_from`), nothing
    /// when it did not grow. With `advice`, the built-in agents of the asked ones are asked for
    /// theirs first.
    fn observations<'py>(
        &self,
        py: Python<'py>,
        k: usize,
        robots: Vec<usize>,
        held: Vec<Option<(u64, usize, usize, usize)>>,
        advice: bool,
    ) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let mut guard = self.env(k)?;
        // A `&mut` (which is `Send`) crosses into the GIL-free section; the run is not `Sync`.
        let env: &mut Env = &mut guard;
        if robots.len() != held.len() {
            return Err(PyValueError::new_err("robots and held differ in length"));
        }
        let since: Vec<Option<MapCursor>> = held
            .iter()
            .map(|h| h.map(|(version, nodes, edges, sensed)| MapCursor { version, nodes, edges, sensed }))
            .collect();
        check_robots(env, &robots)?;
        let built: Vec<Option<Observation>> = py.detach(move || {
            if advice {
                env.advise(&robots);
            }
            env.observations(&robots, &since)
        });
        built
            .into_iter()
            .map(|obs| {
                let obs = obs.ok_or_else(|| PyRuntimeError::new_err("a robot without its setup"))?;
                observation_dict(py, &obs)
            })
            .collect()
    }

    /// Plays one step of every run named: `moves[i] = (k, [(robot, node), ...])`, node -1 to
    /// stay; an asked robot left out follows its built-in agent. Runs are played across the
    /// cores without the GIL. Returns one dict per run: `costs`, `supports_given`,
    /// `supports_received` (per robot, summed over the steps played), `positions` (after),
    /// `steps` (played), `violations` (`(step, robot, what)`), `over`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        moves: Vec<(usize, Vec<(usize, i64)>)>,
    ) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let mut seen = vec![false; self.envs.len()];
        for (k, _) in &moves {
            self.env(*k)?;
            if std::mem::replace(&mut seen[*k], true) {
                return Err(PyValueError::new_err(format!("run {k} named twice")));
            }
        }
        let mut wanted: Vec<Option<Moves>> = vec![None; self.envs.len()];
        for (k, list) in moves {
            let mut converted = Vec::with_capacity(list.len());
            for (robot, node) in list {
                let to = match node {
                    -1 => None,
                    n if (0..i64::from(u32::MAX)).contains(&n) => Some(protocol::NodeId(n as u32)),
                    n => return Err(PyValueError::new_err(format!("robot {robot}: {n} is not a node (-1 stays)"))),
                };
                converted.push((robot, to));
            }
            wanted[k] = Some(converted);
        }
        let results: Vec<Option<Result<(StepOut, bool), String>>> = py.detach(|| {
            self.envs
                .par_iter_mut()
                .zip(wanted.into_par_iter())
                .map(|(env, moves)| {
                    let env = env.get_mut().unwrap_or_else(std::sync::PoisonError::into_inner);
                    let (env, moves) = (env.as_mut()?, moves?);
                    let n_robots = env.n_robots();
                    Some(env.act(&moves).map(|s| (StepOut::of(&s, n_robots), env.is_over())).map_err(|e| e.to_string()))
                })
                .collect()
        });
        let mut out = Vec::new();
        for result in results.into_iter().flatten() {
            let (step, over) = result.map_err(PyValueError::new_err)?;
            let dict = PyDict::new(py);
            dict.set_item("costs", step.costs)?;
            dict.set_item("supports_given", step.supports_given)?;
            dict.set_item("supports_received", step.supports_received)?;
            dict.set_item("positions", step.positions)?;
            dict.set_item("steps", step.steps)?;
            dict.set_item("violations", step.violations)?;
            dict.set_item("over", over)?;
            out.push(dict);
        }
        Ok(out)
    }

    /// Writes run k so far as a run folder (`scenario.toml`, `summary.json`, `events.jsonl`)
    /// for `hpr render`; the run must have been reset with `record`.
    fn write_run(&self, py: Python<'_>, k: usize, dir: std::path::PathBuf) -> PyResult<()> {
        let mut guard = self.env(k)?;
        let env: &mut Env = &mut guard;
        py.detach(move || env.write_run(&dir)).map_err(bad)
    }

    /// Run k's summary so far as JSON (`summary.json` of `hpr run`).
    fn summary_json(&self, k: usize) -> PyResult<String> {
        serde_json::to_string(&self.env(k)?.summary()).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }
}

/// Robot indices of a run, or an `IndexError` naming the first that is not one.
fn check_robots(env: &Env, robots: &[usize]) -> PyResult<()> {
    match robots.iter().find(|&&r| r >= env.n_robots()) {
        Some(robot) => Err(PyIndexError::new_err(format!("no robot {robot} (the run has {})", env.n_robots()))),
        None => Ok(()),
    }
}

fn le_bytes<T: Copy, const N: usize>(values: &[T], to_bytes: impl Fn(T) -> [u8; N]) -> Vec<u8> {
    let mut out = Vec::with_capacity(values.len() * N);
    for &v in values {
        out.extend_from_slice(&to_bytes(v));
    }
    out
}

fn ids<'py>(py: Python<'py>, values: &[u32]) -> Bound<'py, PyBytes> {
    PyBytes::new(py, &le_bytes(values, |v| i64::from(v).to_le_bytes()))
}

/// An observation as the package's reader expects it (`_obs.py`).
fn observation_dict<'py>(py: Python<'py>, obs: &Observation) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("robot", obs.robot)?;
    d.set_item("type", obs.robot_type)?;
    d.set_item("n_types", obs.n_types)?;
    d.set_item("step", obs.step)?;
    d.set_item("node", obs.node)?;
    d.set_item("goal", obs.goal)?;
    d.set_item("position", obs.position.to_vec())?;
    d.set_item("goal_position", obs.goal_position.to_vec())?;
    d.set_item("finished", obs.finished)?;
    d.set_item("options", ids(py, &obs.options))?;
    if let Some(advice) = obs.advice {
        d.set_item("advice", advice)?;
    }
    let size = obs.map_size;
    d.set_item("map_version", size.version)?;
    d.set_item("map_size", (size.version, size.nodes, size.edges, size.sensed))?;
    d.set_item("map_from", obs.map_from.map(|f| (f.nodes, f.edges, f.sensed)))?;
    d.set_item("heard", ids(py, &obs.heard))?;
    d.set_item("links", ids(py, &obs.links))?;
    d.set_item("group", ids(py, &obs.group))?;
    d.set_item("group_type", ids(py, &obs.group_type))?;
    d.set_item("group_node", ids(py, &obs.group_node))?;
    d.set_item("group_goal", ids(py, &obs.group_goal))?;
    d.set_item("group_finished", PyBytes::new(py, &obs.group_finished))?;
    if obs.map_from.is_some() {
        d.set_item("sensed_new", ids(py, &obs.sensed_new))?;
        d.set_item("map_nodes", ids(py, &obs.node_ids))?;
        d.set_item("map_xy", PyBytes::new(py, &le_bytes(&obs.node_xy, f64::to_le_bytes)))?;
        d.set_item("map_sensed", PyBytes::new(py, &obs.node_sensed))?;
        d.set_item("edge_ends", ids(py, &obs.edge_ends))?;
        let cost: Vec<f64> = obs.edge_cost.iter().map(|&c| tcgre::cost_to_f64(c)).collect();
        d.set_item("edge_cost", PyBytes::new(py, &le_bytes(&cost, f64::to_le_bytes)))?;
        d.set_item("edge_risky", PyBytes::new(py, &obs.edge_risky))?;
        let c_hat: Vec<f64> = obs.edge_c_hat.iter().map(|&c| tcgre::cost_to_f64(c)).collect();
        d.set_item("edge_c_hat", PyBytes::new(py, &le_bytes(&c_hat, f64::to_le_bytes)))?;
        d.set_item("support", ids(py, &obs.support))?;
    }
    Ok(d)
}

/// A whole run of built-in agents in this process (`hpr run --in-process`): its summary as
/// JSON.
#[pyfunction]
#[pyo3(signature = (scenario, algo = "hpr", solver = "rhoca", seed = None))]
fn run(py: Python<'_>, scenario: PyScenario, algo: &str, solver: &str, seed: Option<u64>) -> PyResult<String> {
    let options = run_options(algo, solver, seed, sim::MapRecording::None)?;
    let output = py.detach(|| sim::run_scenario(&scenario.inner, &options, |_| {})).map_err(bad)?;
    serde_json::to_string(&output.summary).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// The built-in algorithms: `(name, one line)`.
#[pyfunction]
fn algorithms() -> Vec<(&'static str, &'static str)> {
    agent::algorithms::all().map(|e| (e.name, e.summary)).collect()
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyScenario>()?;
    m.add_class::<Batch>()?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(algorithms, m)?)?;
    m.add("PROTOCOL_VERSION", protocol::PROTOCOL_VERSION)?;
    Ok(())
}

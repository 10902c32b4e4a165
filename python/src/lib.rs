//! `telerun._telerun`: the Python extension over the telerun library (without its rerun and
//! server features). The pure-Python package (`telerun/`) wraps it: Gymnasium environments,
//! `replay` returning a dict, the policy loader. Every method that steps a simulation releases
//! the GIL. Errors are `telerun.TelerunError` (a `ValueError`) with telerun's message, which
//! names the bad file, key or value.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use telerun::app::balance::{
    self, ActionMode, BalanceEnv as Env, BalanceTask, BalanceVec as Vec_, Rollout, TaskSpec,
    VecStepOut, OBSERVATION,
};
use telerun::app::describe;
use telerun::app::fit::{fit_recording, FitRequest};
use telerun::app::replay::{
    cpg_preset, default_robot, replay as play, replay_cpg, theta_with, ReplayRequest,
};
use telerun::config::{RobotDescription, Setting};
use telerun::fit::trajectory::{Theta, Trajectory as Traj};
use telerun::policy::Policy as Mlp;
use telerun::robot::sim::simulate;
use telerun::robot::{Robot as RobotTrait, RobotCommand, RobotState};

create_exception!(
    _telerun,
    TelerunError,
    PyValueError,
    "An error of telerun: a bad file, key or value (the message names it)."
);

/// The value behind `mutex` (a panic while it was held poisons nothing that matters: the
/// simulations check their inputs before they step). Methods that release the GIL lock inside
/// the released section, so a second Python thread waiting for the lock never holds the GIL
/// the first needs back.
fn locked<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(|p| p.into_inner())
}

/// Any of telerun's errors as a `TelerunError` with its causes.
fn error(e: impl std::error::Error) -> PyErr {
    TelerunError::new_err(describe(&e))
}

fn settings(set: Option<Vec<String>>) -> PyResult<Vec<Setting>> {
    set.unwrap_or_default()
        .iter()
        .map(|s| s.parse::<Setting>().map_err(TelerunError::new_err))
        .collect()
}

fn description(robot: &str, set: Option<Vec<String>>) -> PyResult<RobotDescription> {
    let source = RobotDescription::source(robot, &settings(set)?).map_err(error)?;
    RobotDescription::from_source(&source).map_err(error)
}

/// Θ's changes (name → value) in name order.
fn changes(theta: Option<HashMap<String, f64>>) -> Vec<(String, f64)> {
    let mut changes: Vec<_> = theta.unwrap_or_default().into_iter().collect();
    changes.sort_by(|a, b| a.0.cmp(&b.0));
    changes
}

/// A robot state as a dict of floats and numpy arrays (valid joints and feet only).
fn state_dict<'py>(py: Python<'py>, s: &RobotState) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n = s.joints;
    let vec = |v: &[f64]| PyArray1::from_slice(py, v);
    d.set_item("t", s.t)?;
    d.set_item("q_a", vec(&s.q_a[..n]))?;
    d.set_item("qd_a", vec(&s.qd_a[..n]))?;
    d.set_item("q_u", vec(&s.q_u[..n]))?;
    d.set_item("qd_u", vec(&s.qd_u[..n]))?;
    d.set_item("tau_j", vec(&s.tau_j[..n]))?;
    d.set_item("energy", s.energy)?;
    let b = &s.base;
    d.set_item("base_position", vec(b.position.as_slice()))?;
    d.set_item("base_velocity", vec(b.velocity.as_slice()))?;
    d.set_item("base_acceleration", vec(b.acceleration.as_slice()))?;
    d.set_item("gamma", b.gamma)?;
    d.set_item("gamma_rate", b.gamma_rate)?;
    let feet = &s.foot[..s.feet];
    d.set_item(
        "foot_contact",
        feet.iter().map(|f| f.contact).collect::<Vec<_>>(),
    )?;
    let rows = |f: fn(&telerun::robot::FootState) -> [f64; 2]| -> PyResult<_> {
        let flat: Vec<f64> = feet.iter().flat_map(f).collect();
        PyArray1::from_vec(py, flat).reshape([feet.len(), 2])
    };
    d.set_item("foot_force", rows(|f| [f.force[0], f.force[1]])?)?;
    d.set_item("foot_in_base", rows(|f| [f.in_base[0], f.in_base[1]])?)?;
    d.set_item("foot_in_world", rows(|f| [f.in_world[0], f.in_world[1]])?)?;
    d.set_item("com", vec(s.com.as_slice()))?;
    // A 3-D base (the quadruped): its lateral axis, attitude and balance.
    if s.spatial.is_filled() {
        let p = &s.spatial;
        d.set_item("base_y", vec(&p.y))?;
        d.set_item("orientation", vec(&p.orientation))?;
        d.set_item("angular_velocity", vec(&p.angular_velocity))?;
        d.set_item("roll_pitch_yaw", vec(&p.roll_pitch_yaw()))?;
        d.set_item("com_y", vec(&p.com_y))?;
        d.set_item("zmp", vec(&p.zmp))?;
        d.set_item("cop", vec(&p.cop))?;
        d.set_item("margin", p.margin)?;
        d.set_item(
            "foot_lateral",
            rows(|f| [f.lateral.force, f.lateral.in_world])?,
        )?;
    }
    Ok(d)
}

/// A simulated robot (the hopper, the biped or the quadruped), stepped one control tick at a
/// time.
#[pyclass(module = "telerun._telerun")]
struct Robot {
    description: RobotDescription,
    robot: Mutex<Box<dyn RobotTrait + Send>>,
}

#[pymethods]
impl Robot {
    /// A robot description by name (`hopper`, `biped`, `quadruped`) or path, with `set` keys changed
    /// (`"body.gamma_locked=false"`); standing at its start.
    #[new]
    #[pyo3(signature = (robot = "hopper", set = None))]
    fn new(robot: &str, set: Option<Vec<String>>) -> PyResult<Self> {
        let description = description(robot, set)?;
        let robot = Mutex::new(simulate(&description));
        Ok(Self { description, robot })
    }

    /// The description's name.
    #[getter]
    fn name(&self) -> String {
        self.description.name().to_string()
    }

    /// Joints (2, 6 or 12).
    #[getter]
    fn joints(&self) -> usize {
        self.description.joints()
    }

    /// The control period, s.
    #[getter]
    fn period(&self) -> f64 {
        1.0 / self.description.control_rate_hz()
    }

    /// A fresh robot standing at its start.
    fn reset(&self) {
        *locked(&self.robot) = simulate(&self.description);
    }

    /// One control tick with motor targets `targets` (rad, one per joint); `ticks` of them.
    #[pyo3(signature = (targets, ticks = 1))]
    fn step(&self, py: Python<'_>, targets: &Bound<'_, PyAny>, ticks: u32) -> PyResult<()> {
        let (q, _) = floats(targets)?;
        if q.len() != self.description.joints() {
            return Err(TelerunError::new_err(format!(
                "{} targets for a robot of {} joints",
                q.len(),
                self.description.joints()
            )));
        }
        if let Some(bad) = q.iter().find(|v| !v.is_finite()) {
            return Err(TelerunError::new_err(format!("a target of {bad}")));
        }
        py.detach(|| {
            let mut robot = locked(&self.robot);
            robot.command(&RobotCommand::targets(&q));
            (0..ticks).try_for_each(|_| robot.step().map(|_| ()))
        })
        .map_err(error)
    }

    /// The state: `t`, `q_a`, `qd_a`, `q_u`, `qd_u`, `tau_j`, `energy`, `base_position`,
    /// `base_velocity`, `base_acceleration`, `gamma`, `gamma_rate`, `foot_contact`,
    /// `foot_force`, `foot_in_base`, `foot_in_world`, `com` (SI units, rad); for a 3-D base
    /// (the quadruped) also `base_y` (y, ẏ, ÿ), `orientation` (w, x, y, z), `angular_velocity`,
    /// `roll_pitch_yaw`, `com_y`, `zmp`, `cop`, `margin` and `foot_lateral` (f_y, y_W per foot).
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        state_dict(py, locked(&self.robot).state())
    }
}

/// A periodic gait: Fourier series per channel and its parameters Θ (`telerun.trajectory/2`).
#[pyclass(module = "telerun._telerun", frozen)]
struct Trajectory {
    trajectory: Traj,
}

#[pymethods]
impl Trajectory {
    /// A trajectory file, or `thesis` (the thesis's gait of appendix B).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let trajectory = Traj::open(&path).map_err(error)?;
        Ok(Self { trajectory })
    }

    /// Θ's free parameters in order (A1…An, d1…dn, omega, phi2…phin).
    #[getter]
    fn names(&self) -> Vec<String> {
        self.trajectory.theta.names()
    }

    /// Θ's values, in the order of `names`.
    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.trajectory.theta.values())
    }

    /// The joints the channels drive, 1-based, in channel order.
    #[getter]
    fn joints(&self) -> Vec<usize> {
        self.trajectory.joints().map(|j| j + 1).collect()
    }

    /// The motor targets at times `t` (s, a number or an array): an array `len(t) ×
    /// channels`; Θ is the file's with `theta` (name → value) changed.
    #[pyo3(signature = (t, theta = None))]
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        theta: Option<HashMap<String, f64>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let theta = theta_with(&self.trajectory, &changes(theta)).map_err(error)?;
        let times = match t.extract::<f64>() {
            Ok(t) => vec![t],
            Err(_) => floats(t)?.0,
        };
        let n = self.trajectory.channels.len();
        let mut out = vec![0.0; times.len() * n];
        for (row, &t) in out.chunks_exact_mut(n).zip(&times) {
            for (j, v) in row.iter_mut().enumerate() {
                *v = self.trajectory.value(j, t, &theta);
            }
        }
        PyArray1::from_vec(py, out).reshape([times.len(), n])
    }

    /// The file's text (JSON).
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string_pretty(&self.trajectory).map_err(error)
    }

    fn __repr__(&self) -> String {
        format!(
            "Trajectory(joints={:?}, theta={{{}}})",
            self.joints(),
            theta_text(&self.trajectory.theta)
        )
    }
}

fn theta_text(theta: &Theta) -> String {
    theta
        .names()
        .iter()
        .zip(theta.values())
        .map(|(n, v)| format!("{n}: {v:.4}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Fits a periodic gait to the recording `csv` (as `telerun fit`) and writes its trajectory
/// file (`out`, default beside the recording); returns it.
#[pyfunction]
#[pyo3(signature = (csv, channels = None, window = None, order = None, out = None, force = false))]
fn fit(
    py: Python<'_>,
    csv: PathBuf,
    channels: Option<Vec<String>>,
    window: Option<(f64, f64)>,
    order: Option<usize>,
    out: Option<PathBuf>,
    force: bool,
) -> PyResult<Trajectory> {
    let request = FitRequest {
        channels: channels.unwrap_or_default(),
        window,
        order,
        out,
        force,
        ..FitRequest::new(csv)
    };
    let fitted = py.detach(|| fit_recording(&request)).map_err(error)?;
    Ok(Trajectory {
        trajectory: fitted.trajectory,
    })
}

/// `telerun replay`'s report as JSON text (`telerun.replay` parses it); a trajectory
/// `cpg:PRESET` plays a CPG gait on the quadruped (`robot` then defaults to it).
#[pyfunction]
#[pyo3(signature = (trajectory, theta = None, robot = None, set = None, transient = 5, periods = 20, v0 = None, episodes = 1, seed = 0, record = None, force = false))]
#[allow(clippy::too_many_arguments)]
fn replay_json(
    py: Python<'_>,
    trajectory: PathBuf,
    theta: Option<HashMap<String, f64>>,
    robot: Option<&str>,
    set: Option<Vec<String>>,
    transient: u32,
    periods: u32,
    v0: Option<f64>,
    episodes: u32,
    seed: u64,
    record: Option<PathBuf>,
    force: bool,
) -> PyResult<String> {
    let cpg = cpg_preset(&trajectory).map(str::to_string);
    let robot = robot.unwrap_or(default_robot(&trajectory));
    let request = ReplayRequest {
        theta: changes(theta),
        transient,
        periods,
        robot: robot.into(),
        set: settings(set)?,
        v0,
        episodes,
        seed,
        record,
        force,
        ..ReplayRequest::new(trajectory)
    };
    if let Some(preset) = cpg {
        let report = py.detach(|| replay_cpg(&request, &preset)).map_err(error)?;
        return serde_json::to_string(&report).map_err(error);
    }
    let report = py.detach(|| play(&request)).map_err(error)?;
    serde_json::to_string(&report).map_err(error)
}

/// The balance task from the Python options.
fn task(
    trajectory: PathBuf,
    theta: Option<HashMap<String, f64>>,
    start_s: Option<f64>,
    action: &str,
    vary_start: bool,
    robot: &str,
    set: Option<Vec<String>>,
) -> PyResult<BalanceTask> {
    let action = match action {
        "joints" => ActionMode::Joints,
        "polar" => ActionMode::Polar,
        other => {
            return Err(TelerunError::new_err(format!(
                "action = {other:?}: expected \"joints\" or \"polar\""
            )))
        }
    };
    let spec = TaskSpec {
        trajectory,
        theta: changes(theta),
        start_s,
        action,
        vary_start,
        robot: robot.into(),
        set: settings(set)?,
    };
    BalanceTask::open(&spec).map_err(error)
}

fn rollout_dict<'py>(py: Python<'py>, r: &Rollout) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("seconds", r.seconds)?;
    d.set_item("fell", r.fell)?;
    d.set_item("distance_m", r.distance_m)?;
    d.set_item("speed_m_s", r.speed_m_s)?;
    d.set_item("return", r.return_)?;
    d.set_item("steps", r.steps)?;
    Ok(d)
}

/// A numpy array of float64 or float32 (Stable-Baselines3's actions, the environments'
/// observations) as f64 values and its shape.
fn floats(array: &Bound<'_, PyAny>) -> PyResult<(Vec<f64>, Vec<usize>)> {
    if let Ok(a) = array.extract::<PyReadonlyArrayDyn<'_, f64>>() {
        return Ok((a.as_array().iter().copied().collect(), a.shape().to_vec()));
    }
    if let Ok(a) = array.extract::<PyReadonlyArrayDyn<'_, f32>>() {
        let values = a.as_array().iter().map(|&v| f64::from(v)).collect();
        return Ok((values, a.shape().to_vec()));
    }
    if let Ok(values) = array.extract::<Vec<f64>>() {
        let n = values.len();
        return Ok((values, vec![n]));
    }
    Err(TelerunError::new_err(format!(
        "expected a numpy array of float64 or float32, or a list of numbers, got {}",
        array.get_type().name()?
    )))
}

/// The balance task of thesis 3.5 on the simulated hopper with γ free (the core of
/// `telerun/HopperBalance-v0`).
#[pyclass(module = "telerun._telerun")]
struct BalanceEnv {
    env: Mutex<Env>,
}

#[pymethods]
impl BalanceEnv {
    /// The task: `trajectory` (a file, or `thesis`: 3.5.2's gait), Θ changed by `theta`
    /// (name → value), started at `start_s` (0.75 s), `action` `"joints"` (eq. 3.13) or
    /// `"polar"` (chapter 5), `vary_start` (seeded drops and pushes), the robot file.
    #[new]
    #[pyo3(signature = (trajectory = PathBuf::from("thesis"), theta = None, start_s = None, action = "joints", vary_start = false, robot = "hopper", set = None))]
    fn new(
        trajectory: PathBuf,
        theta: Option<HashMap<String, f64>>,
        start_s: Option<f64>,
        action: &str,
        vary_start: bool,
        robot: &str,
        set: Option<Vec<String>>,
    ) -> PyResult<Self> {
        let task = task(trajectory, theta, start_s, action, vary_start, robot, set)?;
        let env = Env::new(task).map_err(error)?;
        Ok(Self {
            env: Mutex::new(env),
        })
    }

    /// Values in an action.
    #[getter]
    fn action_size(&self) -> usize {
        locked(&self.env).task().action.size()
    }

    /// A new episode; its first observation (eq. 3.12).
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(&self, py: Python<'py>, seed: Option<u64>) -> Bound<'py, PyArray1<f64>> {
        let o = locked(&self.env).reset(seed);
        PyArray1::from_slice(py, &o)
    }

    /// One agent step (15 control ticks): `(observation, reward, terminated, truncated)`.
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, f64, bool, bool)> {
        let (a, _) = floats(action)?;
        let step = py.detach(|| locked(&self.env).step(&a)).map_err(error)?;
        Ok((
            PyArray1::from_slice(py, &step.observation),
            step.reward,
            step.terminated,
            step.truncated,
        ))
    }

    /// The hopper's state (as `Robot.state`).
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        state_dict(py, locked(&self.env).state())
    }

    /// Plays one episode from `reset(seed)` with `policy` (none: zero actions), in Rust:
    /// `seconds`, `fell`, `distance_m`, `speed_m_s`, `return`, `steps`.
    #[pyo3(signature = (policy = None, seed = None))]
    fn roll_out<'py>(
        &self,
        py: Python<'py>,
        policy: Option<&Policy>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let r = py
            .detach(|| {
                let mut env = locked(&self.env);
                let mut mlp = policy.map(|p| locked(&p.mlp));
                balance::roll_out(&mut env, mlp.as_deref_mut(), seed)
            })
            .map_err(error)?;
        rollout_dict(py, &r)
    }
}

/// `n` balance environments stepped together in Rust, with next-step autoreset (the core of
/// the vector environment).
#[pyclass(module = "telerun._telerun")]
struct BalanceVec {
    envs: Mutex<Vec_>,
}

#[pymethods]
impl BalanceVec {
    /// `n` environments of the task (the options of `BalanceEnv`).
    #[new]
    #[pyo3(signature = (n, trajectory = PathBuf::from("thesis"), theta = None, start_s = None, action = "joints", vary_start = false, robot = "hopper", set = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        n: usize,
        trajectory: PathBuf,
        theta: Option<HashMap<String, f64>>,
        start_s: Option<f64>,
        action: &str,
        vary_start: bool,
        robot: &str,
        set: Option<Vec<String>>,
    ) -> PyResult<Self> {
        let task = task(trajectory, theta, start_s, action, vary_start, robot, set)?;
        let envs = Vec_::new(&task, n).map_err(error)?;
        Ok(Self {
            envs: Mutex::new(envs),
        })
    }

    /// Environments.
    fn __len__(&self) -> usize {
        locked(&self.envs).len()
    }

    /// Resets all; observations `n × 17` (environment i seeded `seed + i`).
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let mut envs = locked(&self.envs);
        let mut o = vec![0.0; envs.len() * OBSERVATION];
        envs.reset(seed, &mut o);
        let n = envs.len();
        PyArray1::from_vec(py, o).reshape([n, OBSERVATION])
    }

    /// One step of all with `actions` (`n × action size`): observations, rewards,
    /// terminated, truncated.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let (a, _) = floats(actions)?;
        let n = locked(&self.envs).len();
        let mut o = vec![0.0; n * OBSERVATION];
        let mut r = vec![0.0; n];
        let mut term = vec![false; n];
        let mut trunc = vec![false; n];
        py.detach(|| {
            locked(&self.envs).step(
                &a,
                VecStepOut {
                    observations: &mut o,
                    rewards: &mut r,
                    terminated: &mut term,
                    truncated: &mut trunc,
                },
            )
        })
        .map_err(error)?;
        Ok((
            PyArray1::from_vec(py, o).reshape([n, OBSERVATION])?,
            PyArray1::from_vec(py, r),
            PyArray1::from_vec(py, term),
            PyArray1::from_vec(py, trunc),
        ))
    }

    /// Values in one environment's action.
    #[getter]
    fn action_size(&self) -> usize {
        locked(&self.envs).task().action.size()
    }
}

/// A learned policy (`telerun.policy/1`, safetensors): call it with an observation (or a
/// batch, one per row) for its deterministic action in [−1, 1].
#[pyclass(module = "telerun._telerun")]
struct Policy {
    mlp: Mutex<Mlp>,
}

#[pymethods]
impl Policy {
    /// Reads the policy file at `path`.
    #[new]
    fn new(path: PathBuf) -> PyResult<Self> {
        let mlp = Mlp::open(&path).map_err(error)?;
        Ok(Self {
            mlp: Mutex::new(mlp),
        })
    }

    /// The file's metadata.
    #[getter]
    fn metadata(&self) -> HashMap<String, String> {
        locked(&self.mlp).metadata().clone()
    }

    /// Values in an observation.
    #[getter]
    fn observation_size(&self) -> usize {
        locked(&self.mlp).observation_size()
    }

    /// Values in an action.
    #[getter]
    fn action_size(&self) -> usize {
        locked(&self.mlp).action_size()
    }

    fn __call__<'py>(
        &self,
        py: Python<'py>,
        observation: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let mut mlp = locked(&self.mlp);
        let (inputs, actions) = (mlp.observation_size(), mlp.action_size());
        let (o, shape) = floats(observation)?;
        let rows = match shape.as_slice() {
            [n] if *n == inputs => 1,
            [rows, n] if *n == inputs => *rows,
            _ => {
                return Err(TelerunError::new_err(format!(
                    "an observation of shape {shape:?}; the policy takes {inputs} values \
                     (or rows of them)"
                )))
            }
        };
        let mut out = vec![0.0; rows * actions];
        for (x, y) in o.chunks_exact(inputs).zip(out.chunks_exact_mut(actions)) {
            mlp.act(x, y).map_err(error)?;
        }
        let array = PyArray1::from_vec(py, out);
        Ok(if shape.len() == 1 {
            array.into_any()
        } else {
            array.reshape([rows, actions])?.into_any()
        })
    }
}

/// The names of the observation's values, in order (eq. 3.12).
#[pyfunction]
fn observation_names() -> Vec<&'static str> {
    balance::OBSERVATION_NAMES.to_vec()
}

#[pymodule]
fn _telerun(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("TelerunError", m.py().get_type::<TelerunError>())?;
    m.add("OBSERVATION", OBSERVATION)?;
    m.add("ACTION_RAD", balance::ACTION_RAD)?;
    m.add("TICKS_PER_ACTION", balance::TICKS_PER_ACTION)?;
    m.add("SIGMA", balance::SIGMA)?;
    m.add("MAX_GAMMA_RAD", balance::MAX_GAMMA_RAD)?;
    m.add("GROUND_M", balance::GROUND_M)?;
    m.add("SECONDS", balance::SECONDS)?;
    m.add_class::<Robot>()?;
    m.add_class::<Trajectory>()?;
    m.add_class::<BalanceEnv>()?;
    m.add_class::<BalanceVec>()?;
    m.add_class::<Policy>()?;
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    m.add_function(wrap_pyfunction!(replay_json, m)?)?;
    m.add_function(wrap_pyfunction!(observation_names, m)?)?;
    Ok(())
}

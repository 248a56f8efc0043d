//! limen from Python: the arm, the sampled boundary, the teleoperation tick and scripted
//! sessions, with numpy arrays in and out. The Python side is `python/limen/__init__.py`
//! (docstrings there and here; type stubs in `__init__.pyi`).

mod whole;

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use limen::arm::{ArmFile, ArmModel, DeviceDefaults, LoadedArm, LoadedWholeArm, UrdfArm};
use limen::haptics::{
    DevicePreset, Neighbourhood, ProxyParams, Renderer, RendererChoice, Teleoperator, TickConfig,
};
use limen::sampling::JointLimitCloud;
use nalgebra::{Point3, Vector3};
use numpy::ndarray::{ArrayView1, ArrayView2};
use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use whole::WholeArm;

pyo3::create_exception!(_limen, Error, PyException, "Every error limen raises.");
pyo3::create_exception!(
    _limen,
    InputError,
    Error,
    "A position or angle was NaN or infinite, or an array had the wrong shape."
);
pyo3::create_exception!(
    _limen,
    ArmError,
    Error,
    "An arm file or its URDF describes no arm limen can use (the message names the field)."
);
pyo3::create_exception!(
    _limen,
    ParameterError,
    Error,
    "A parameter (spacing, stiffness, renderer, device...) is out of range."
);
pyo3::create_exception!(
    _limen,
    FileError,
    Error,
    "A file could not be read or written, or is not a valid file of its kind."
);

/// The library's error as the Python exception of its kind, with its message.
fn to_py(e: limen::Error) -> PyErr {
    let message = e.to_string();
    match e {
        limen::Error::NonFinite { .. } => InputError::new_err(message),
        limen::Error::InvalidArm { .. } | limen::Error::Urdf { .. } => ArmError::new_err(message),
        limen::Error::InvalidSpacing { .. }
        | limen::Error::TooLarge { .. }
        | limen::Error::InvalidParameter { .. } => ParameterError::new_err(message),
        limen::Error::Format { .. } | limen::Error::Io { .. } => FileError::new_err(message),
        _ => Error::new_err(message),
    }
}

/// An error loading an arm file: a file that cannot be read is a FileError; one whose
/// contents describe no usable arm (its fields, its URDF) an ArmError.
pub(crate) fn arm_file_error(e: limen::Error) -> PyErr {
    match e {
        limen::Error::Format { .. } => ArmError::new_err(e.to_string()),
        other => to_py(other),
    }
}

/// An `N x 3` array's rows, read in place (numpy's memory, any strides), or an InputError
/// naming `what`.
fn rows3<'a>(
    a: &'a PyReadonlyArray2<'_, f64>,
    what: &str,
) -> PyResult<impl Iterator<Item = [f64; 3]> + 'a> {
    let view = a.as_array();
    if view.ncols() != 3 {
        return Err(InputError::new_err(format!(
            "{what} must be an N x 3 array, got {} x {}",
            view.nrows(),
            view.ncols()
        )));
    }
    Ok((0..view.nrows()).map(move |i| [view[[i, 0]], view[[i, 1]], view[[i, 2]]]))
}

/// `obj` as a float64 numpy array of `ndim` dimensions: the array itself when it is one
/// (no copy), else numpy's conversion (lists, integer arrays); anything else is an
/// InputError naming `what` and the `expected` shape.
fn float_array<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
    ndim: usize,
    expected: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let a = obj
        .py()
        .import("numpy")?
        .call_method1("asarray", (obj, "float64"))
        .map_err(|e| InputError::new_err(format!("{what} must be {expected} of numbers: {e}")))?;
    let got: usize = a.getattr("ndim")?.extract()?;
    if got != ndim {
        let shape: Vec<usize> = a.getattr("shape")?.extract()?;
        return Err(InputError::new_err(format!(
            "{what} must be {expected}, got an array of shape {shape:?}"
        )));
    }
    Ok(a)
}

/// `obj` as a 2-D float64 array ([`float_array`]).
pub(crate) fn rows_of<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
    expected: &str,
) -> PyResult<PyReadonlyArray2<'py, f64>> {
    Ok(float_array(obj, what, 2, expected)?
        .cast_into::<PyArray2<f64>>()?
        .readonly())
}

/// `obj` as a 1-D float64 array ([`float_array`]).
pub(crate) fn values_of<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
    expected: &str,
) -> PyResult<PyReadonlyArray1<'py, f64>> {
    Ok(float_array(obj, what, 1, expected)?
        .cast_into::<PyArray1<f64>>()?
        .readonly())
}

/// `obj` as three numbers (a position), or an InputError naming `what`.
pub(crate) fn point_of(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<[f64; 3]> {
    let a = values_of(obj, what, "3 numbers")?;
    match a.as_slice() {
        Ok([x, y, z]) => Ok([*x, *y, *z]),
        _ => Err(InputError::new_err(format!(
            "{what} must be 3 numbers (x, y, z in metres), got {}",
            a.len()
        ))),
    }
}

/// `rows` as an `N x 3` numpy array that takes over the vector's memory (no copy).
pub(crate) fn array3<'py>(py: Python<'py>, rows: Vec<[f64; 3]>) -> Bound<'py, PyArray2<f64>> {
    let n = rows.len();
    PyArray1::from_vec(py, rows.into_flattened())
        .reshape([n, 3])
        .expect("n x 3 elements reshape to n x 3")
}

/// A read-only numpy array of `rows` (`N x C`) that shares their memory: no copy. `owner`
/// holds the memory (a frozen object whose data never changes) and numpy keeps it alive
/// as the array's base for as long as the array lives.
fn shared_rows<'py, const C: usize>(
    owner: Bound<'py, PyAny>,
    rows: &[[f64; C]],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let view = ArrayView2::from_shape((rows.len(), C), rows.as_flattened())
        .expect("n x C elements make an n x C view");
    // SAFETY: `rows` lives in an `Arc` owned by `owner`, which never changes or frees it
    // while `owner` lives, and the array holds a reference to `owner`.
    let a = unsafe { PyArray2::borrow_from_array(&view, owner) };
    read_only(a.as_any())?;
    Ok(a)
}

/// Clear an array's WRITEABLE flag (numpy then refuses writes into memory it shares).
fn read_only(a: &Bound<'_, PyAny>) -> PyResult<()> {
    let kwargs = PyDict::new(a.py());
    kwargs.set_item("write", false)?;
    a.call_method("setflags", (), Some(&kwargs))?;
    Ok(())
}

/// A point's coordinates.
pub(crate) fn point3(p: Point3<f64>) -> [f64; 3] {
    [p.x, p.y, p.z]
}

/// A 3-vector as a numpy array.
pub(crate) fn vector<'py>(py: Python<'py>, v: Vector3<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, vec![v.x, v.y, v.z])
}

/// Inverse kinematics' answer: the joint values, and whether each is within every limit.
type Solutions<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<bool>>);

/// An arm: the built-in youBot or one from an arm file (docs/ARMS.md), positioned by three
/// joints. Joint values are the URDF's (radians) of the three positioning joints;
/// positions are metres in the arm's root frame.
#[pyclass(module = "limen", frozen)]
struct Arm {
    loaded: Arc<LoadedArm>,
}

#[pymethods]
impl Arm {
    /// The built-in KUKA youBot (the paper's arm).
    #[staticmethod]
    fn youbot() -> Arm {
        Arm {
            loaded: Arc::new(LoadedArm::youbot()),
        }
    }

    /// The arm of an arm file (TOML) positioned by three joints, and the URDF it names.
    #[staticmethod]
    fn from_file(path: PathBuf) -> PyResult<Arm> {
        match ArmFile::from_file(&path).map_err(arm_file_error)? {
            ArmFile::Positioned(loaded) => Ok(Arm {
                loaded: Arc::new(loaded),
            }),
            ArmFile::Whole(_) => Err(ArmError::new_err(format!(
                "{}: field `positioning` is \"all\": load this arm with limen.WholeArm.from_file (or limen.load_arm, which takes either kind)",
                path.display()
            ))),
        }
    }

    /// The arm's name.
    #[getter]
    fn name(&self) -> String {
        self.loaded.arm.name().to_string()
    }

    /// The three positioning joints' URDF names, in order.
    #[getter]
    fn positioning_joints(&self) -> Vec<String> {
        let arm = &self.loaded.arm;
        (0..3).map(|j| arm.joint_name(j).to_string()).collect()
    }

    /// Every moving joint of the chain, URDF names, in chain order (the columns of
    /// `joint_values`).
    #[getter]
    fn chain_joints(&self) -> Vec<String> {
        self.loaded.arm.moving_joint_names().to_vec()
    }

    /// The value of every moving joint of the chain (`N x len(chain_joints)`, URDF values,
    /// radians) at an `N x 3` array of positioning joint values: held joints at their
    /// values, coupled ones following.
    fn joint_values<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = rows_of(q, "q", "an N x 3 array")?;
        let arm = &self.loaded.arm;
        let m = arm.moving_joint_names().len();
        let mut flat = Vec::new();
        for row in rows3(&q, "q")? {
            if !row.iter().all(|v| v.is_finite()) {
                return Err(InputError::new_err(format!(
                    "q has a value that is not finite: {row:?}"
                )));
            }
            flat.extend_from_slice(&arm.chain_configuration(&row)[..m]);
        }
        let n = flat.len() / m.max(1);
        Ok(PyArray1::from_vec(py, flat)
            .reshape([n, m])
            .expect("n x m elements reshape to n x m"))
    }

    /// The limit surfaces: a list of `(code, name, label)`, the code being what `labels`
    /// of a cloud hold.
    #[getter]
    fn surfaces(&self) -> Vec<(u8, String, String)> {
        let table = self.loaded.arm.surfaces();
        table
            .surfaces()
            .map(|s| {
                (
                    s.code(),
                    table.name(s).to_string(),
                    table.label(s).to_string(),
                )
            })
            .collect()
    }

    /// Forward kinematics of an `N x 3` array of joint values (radians): `N x 3` positions.
    fn forward<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = rows_of(q, "q", "an N x 3 array")?;
        let arm = &self.loaded.arm;
        let mut out = Vec::with_capacity(q.as_array().nrows());
        for row in rows3(&q, "q")? {
            if !row.iter().all(|v| v.is_finite()) {
                return Err(InputError::new_err(format!(
                    "q has a value that is not finite: {row:?}"
                )));
            }
            out.push(point3(arm.forward(&row)));
        }
        Ok(array3(py, out))
    }

    /// Inverse kinematics of an `N x 3` array of positions (metres): the joint values on
    /// the arm's branch (`N x 3`, radians) and whether each is within every limit.
    fn inverse<'py>(
        &self,
        py: Python<'py>,
        positions: &Bound<'py, PyAny>,
    ) -> PyResult<Solutions<'py>> {
        let positions = rows_of(positions, "positions", "an N x 3 array")?;
        let arm = &self.loaded.arm;
        let n = positions.as_array().nrows();
        let (mut q, mut ok) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for row in rows3(&positions, "positions")? {
            let s = arm.inverse(&Point3::from(row)).map_err(to_py)?;
            q.push(s.angles.actuated());
            ok.push(s.violations.is_empty());
        }
        Ok((array3(py, q), PyArray1::from_vec(py, ok)))
    }

    /// Sample the joint-limit boundary at `spacing_m` (metres). The GIL is released while
    /// it runs.
    fn sample(&self, py: Python<'_>, spacing_m: f64) -> PyResult<Cloud> {
        let loaded = Arc::clone(&self.loaded);
        let cloud = py
            .detach(move || limen::sampling::sample_boundary(&loaded.arm, spacing_m))
            .map_err(to_py)?;
        Ok(Cloud::new(cloud))
    }
}

/// A sampled joint-limit boundary: arrays of positions, joint angles and surface labels.
/// Its arrays share the cloud's memory (read-only numpy arrays, no copy).
#[pyclass(module = "limen", frozen)]
struct Cloud {
    cloud: Arc<JointLimitCloud>,
    /// The surface codes, one per sample (the cloud keeps them as `Surface`s).
    labels: Vec<u8>,
}

impl Cloud {
    fn new(cloud: JointLimitCloud) -> Cloud {
        Cloud {
            labels: cloud.surfaces().iter().map(|s| s.code()).collect(),
            cloud: Arc::new(cloud),
        }
    }
}

#[pymethods]
impl Cloud {
    /// Number of samples.
    fn __len__(&self) -> usize {
        self.cloud.len()
    }

    /// The sample spacing w, metres.
    #[getter]
    fn spacing_m(&self) -> f64 {
        self.cloud.spacing_m()
    }

    /// `N x 3` positions, metres, root frame (read-only, shares the cloud's memory).
    #[getter]
    fn positions<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        shared_rows(slf.clone().into_any(), slf.get().cloud.positions())
    }

    /// `N x 4` joint angles of each sample, radians (read-only, shares the cloud's memory):
    /// the three positioning joints, then the limited joint that follows them (the youBot's
    /// A4; the wrist joint an arm file couples), URDF values. `joint_values` names every
    /// joint.
    #[getter]
    fn angles<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        shared_rows(slf.clone().into_any(), slf.get().cloud.angles())
    }

    /// `N` surface codes (see `labels_table`; read-only, shares the cloud's memory).
    #[getter]
    fn labels<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<u8>>> {
        let view = ArrayView1::from(slf.get().labels.as_slice());
        // SAFETY: the labels live in the frozen `Cloud`, never changed or freed while it
        // lives, and the array holds a reference to it.
        let a = unsafe { PyArray1::borrow_from_array(&view, slf.clone().into_any()) };
        read_only(a.as_any())?;
        Ok(a)
    }

    /// The names of the joint columns its files carry: `q_<joint>` for every moving joint
    /// of the chain, and the youBot's `theta1..theta4` (paper convention).
    #[getter]
    fn joint_columns(&self) -> Vec<String> {
        self.cloud
            .joint_columns()
            .iter()
            .map(|c| c.name.clone())
            .collect()
    }

    /// `N x len(joint_columns)`: every joint column's value at each sample, radians, as the
    /// files hold them (computed from `angles` when asked: a new array).
    #[getter]
    fn joint_values<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let (n, k) = (self.cloud.len(), self.cloud.joint_columns().len());
        let flat: Vec<f64> = (0..n)
            .flat_map(|i| (0..k).map(move |c| self.cloud.column_value(i, c)))
            .collect();
        PyArray1::from_vec(py, flat)
            .reshape([n, k])
            .expect("n x k elements reshape to n x k")
    }

    /// The surfaces: `{code: label}`.
    #[getter]
    fn labels_table(&self) -> std::collections::BTreeMap<u8, String> {
        let table = self.cloud.surface_table();
        table
            .surfaces()
            .map(|s| (s.code(), table.label(s).to_string()))
            .collect()
    }

    /// The paper's local retrieval for the command position `command_in_robot` (3 numbers,
    /// metres) and a contact ball of `radius_m`: a dict of `indices` (the samples fetched
    /// from the constant-time table) and `windows`, one `(surface code, clamped point)`
    /// per limit the command reaches: the command's configuration clamped onto that
    /// limit's face, whose window holds every sample of the surface within `radius_m` of
    /// the clamped point.
    fn local<'py>(
        &self,
        py: Python<'py>,
        arm: &Arm,
        command_in_robot: &Bound<'py, PyAny>,
        radius_m: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let command_in_robot = point_of(command_in_robot, "command_in_robot")?;
        if arm.loaded.arm.surfaces() != self.cloud.surface_table() {
            return Err(ParameterError::new_err(format!(
                "this cloud was not sampled from {}: its surfaces are {}; pass the arm it was sampled from",
                arm.loaded.arm.name(),
                self.cloud.surface_table().code_table()
            )));
        }
        let retrieval =
            limen::retrieval::LocalRetrieval::new(&arm.loaded.arm, &self.cloud, radius_m)
                .map_err(to_py)?;
        let local = retrieval
            .at_position(&Point3::from(command_in_robot))
            .map_err(to_py)?;
        let d = PyDict::new(py);
        d.set_item(
            "indices",
            PyArray1::from_vec(py, local.points(&self.cloud).map(|i| i as u64).collect()),
        )?;
        let windows: Vec<(u8, Bound<'py, PyArray1<f64>>)> = local
            .windows()
            .map(|w| {
                let p = w.clamped_point;
                (
                    w.surface.code(),
                    PyArray1::from_vec(py, vec![p.x, p.y, p.z]),
                )
            })
            .collect();
        d.set_item("windows", windows)?;
        Ok(d)
    }

    /// Write the cloud: PLY, PCD or CSV by the file's extension (binary PLY and PCD unless
    /// `ascii`). A failed write leaves nothing behind.
    #[pyo3(signature = (path, ascii = false))]
    fn write(&self, path: PathBuf, ascii: bool) -> PyResult<()> {
        let encoding = if ascii {
            limen::io::Encoding::Ascii
        } else {
            limen::io::Encoding::Binary
        };
        limen::io::write_cloud(&path, &self.cloud, encoding).map_err(to_py)
    }
}

/// Read a cloud written by limen (PLY, PCD or CSV), for any arm: a dict of `positions`
/// (`N x 3`, metres), `labels` (`N` surface codes), `joint_columns` (the file's joint
/// columns' names: `q_<joint>` for every moving joint, and the youBot's `theta1..theta4`)
/// and `joint_values` (`N x len(joint_columns)`, radians).
#[pyfunction]
fn read_cloud<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let file = limen::io::read_cloud_file(&path).map_err(to_py)?;
    let positions: Vec<[f64; 3]> = file.samples.iter().map(|s| point3(s.position)).collect();
    let labels: Vec<u8> = file.samples.iter().map(|s| s.surface.code()).collect();
    let (n, k) = (file.samples.len(), file.joint_columns.len());
    let d = PyDict::new(py);
    d.set_item("positions", array3(py, positions))?;
    d.set_item("labels", PyArray1::from_vec(py, labels))?;
    d.set_item("joint_columns", file.joint_columns)?;
    d.set_item(
        "joint_values",
        PyArray1::from_vec(py, file.joint_values)
            .reshape([n, k])
            .expect("n x k elements reshape to n x k"),
    )?;
    Ok(d)
}

/// The renderer of a name (the library's error, which lists the names, otherwise).
fn choice_of(renderer: &str) -> PyResult<RendererChoice> {
    RendererChoice::from_name(renderer).map_err(to_py)
}

fn device_of(device: &str) -> PyResult<DevicePreset> {
    DevicePreset::by_name(device).ok_or_else(|| {
        ParameterError::new_err(format!(
            "`{device}` is not a device; choose one of {}",
            DevicePreset::ALL.map(|d| d.name).join(", ")
        ))
    })
}

/// The tick's configuration for `device` and the arm file's mapping.
pub(crate) fn config_of(defaults: &DeviceDefaults, device: &str) -> PyResult<TickConfig> {
    TickConfig::for_arm(device_of(device)?, defaults).map_err(to_py)
}

type Tick = Teleoperator<'static, UrdfArm, Box<dyn Renderer + Send + 'static>>;

/// The teleoperation tick: `tick(hip_in_device)` maps the stylus (device frame, metres)
/// into the robot frame, renders the joint limits and returns the force for the device,
/// the joint command for the robot, the state and the active limits.
#[pyclass(module = "limen", name = "Teleoperator")]
struct Teleoperator_ {
    // Declared first: dropped before the arm and the cloud it borrows.
    tick: Mutex<Tick>,
    loaded: Arc<LoadedArm>,
    _cloud: Option<Arc<JointLimitCloud>>,
}

/// A renderer over `loaded` (and `cloud`), and its tick, borrowing them for as long as the
/// caller keeps the two `Arc`s alive.
fn make_tick(
    loaded: &Arc<LoadedArm>,
    cloud: Option<&Arc<JointLimitCloud>>,
    renderer: Option<&str>,
    device: &str,
) -> PyResult<Tick> {
    // The paper's renderer over a cloud, the exact one without.
    let choice = choice_of(renderer.unwrap_or(if cloud.is_some() { "cloud" } else { "exact" }))?;
    // SAFETY: the arm and the cloud are behind `Arc`s that the returned tick's owner keeps
    // (`Teleoperator_`, `simulate`) and drops after the tick: the references outlive it.
    let arm: &'static UrdfArm = unsafe { &(*Arc::as_ptr(loaded)).arm };
    let cloud: Option<&'static JointLimitCloud> = cloud.map(|c| unsafe { &*Arc::as_ptr(c) });
    if cloud.is_none() && choice.needs_cloud() {
        return Err(ParameterError::new_err(format!(
            "the {} renderer needs a cloud: pass cloud=arm.sample(0.002)",
            choice.name()
        )));
    }
    let spacing = cloud.map_or(0.002, |c| c.spacing_m());
    let params = ProxyParams {
        neighbourhood: Neighbourhood::Table,
        ..ProxyParams::for_spacing(spacing)
    };
    let r = choice.build(arm, cloud, &params).map_err(to_py)?;
    Teleoperator::new(arm, r, config_of(&loaded.device, device)?).map_err(to_py)
}

#[pymethods]
impl Teleoperator_ {
    /// A teleoperator for `arm` with `renderer` (`cloud`, `cloud-tree`, `cloud-kdtree`:
    /// these need `cloud`; `exact` needs none; default `cloud` when a cloud is given, else
    /// `exact`) and `device` (`omni` or `touch`). The robot starts at rest at the arm's
    /// home; `line_up` moves it under the stylus.
    #[new]
    #[pyo3(signature = (arm, cloud = None, renderer = None, device = "omni"))]
    fn new(
        arm: &Arm,
        cloud: Option<&Cloud>,
        renderer: Option<&str>,
        device: &str,
    ) -> PyResult<Self> {
        let loaded = Arc::clone(&arm.loaded);
        let cloud = cloud.map(|c| Arc::clone(&c.cloud));
        let tick = make_tick(&loaded, cloud.as_ref(), renderer, device)?;
        Ok(Teleoperator_ {
            tick: Mutex::new(tick),
            loaded,
            _cloud: cloud,
        })
    }

    /// Put the robot at rest where the stylus at `hip_in_device` (3 numbers, device frame,
    /// metres) maps to, moved into the limits, as `simulate` does before its first tick:
    /// the proxy starts there and the forces switch on at once.
    fn line_up(&self, hip_in_device: &Bound<'_, PyAny>) -> PyResult<()> {
        let hip = Point3::from(point_of(hip_in_device, "hip_in_device")?);
        let mut t = self
            .tick
            .lock()
            .map_err(|_| Error::new_err("the teleoperator was poisoned by an earlier panic"))?;
        let at = t.config().mapping.robot_from_device(&hip);
        if !at.coords.iter().all(|c| c.is_finite()) {
            return Err(InputError::new_err(format!(
                "hip_in_device {:?} maps to a position that is not finite",
                [hip.x, hip.y, hip.z]
            )));
        }
        t.place_robot(&limen::arm::feasible_configuration_near(
            &self.loaded.arm,
            &at,
        ));
        Ok(())
    }

    /// One servo tick for the stylus at `hip_in_device` (3 numbers, device frame, metres):
    /// a dict of `force_in_device_n` (3, newtons), `proxy_in_robot` (3, metres),
    /// `command_rad` (the limited joints, radians), `command_driver_rad` (every commanded
    /// joint, the controller's convention, as `WholeTeleoperator.tick` names it;
    /// `command_joints_rad` is the same, its name before 0.2), `state`, `active` (surface labels),
    /// `force_scale` and `input_valid`. A NaN or infinite position is a dropout: the robot
    /// holds, the force is zero and `input_valid` false.
    fn tick<'py>(
        &self,
        py: Python<'py>,
        hip_in_device: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let hip_in_device = point_of(hip_in_device, "hip_in_device")?;
        let mut t = self
            .tick
            .lock()
            .map_err(|_| Error::new_err("the teleoperator was poisoned by an earlier panic"))?;
        let out = t.tick(&Point3::from(hip_in_device));
        let arm = &self.loaded.arm;
        let table = arm.surfaces();
        let d = PyDict::new(py);
        let f = out.force_in_device_n;
        d.set_item(
            "force_in_device_n",
            PyArray1::from_vec(py, vec![f.x, f.y, f.z]),
        )?;
        let p = out.proxy_in_robot;
        d.set_item(
            "proxy_in_robot",
            PyArray1::from_vec(py, vec![p.x, p.y, p.z]),
        )?;
        d.set_item(
            "command_rad",
            PyArray1::from_vec(py, out.command.theta_rad[..arm.joint_count()].to_vec()),
        )?;
        let driver = &out.command_joints_rad[..arm.command_joints().len()];
        d.set_item(
            "command_driver_rad",
            PyArray1::from_vec(py, driver.to_vec()),
        )?;
        d.set_item(
            "command_joints_rad",
            PyArray1::from_vec(py, driver.to_vec()),
        )?;
        d.set_item("state", out.state.name())?;
        d.set_item(
            "active",
            out.active
                .iter()
                .map(|s| table.label(s).to_string())
                .collect::<Vec<_>>(),
        )?;
        d.set_item("force_scale", out.force_scale)?;
        d.set_item("input_valid", out.input_valid)?;
        Ok(d)
    }
}

/// Either kind of arm, as `simulate` and `native_tick_rate` take it.
#[derive(FromPyObject)]
enum AnyArm<'py> {
    Positioned(PyRef<'py, Arm>),
    Whole(PyRef<'py, WholeArm>),
}

/// A tick over either kind of arm, owning what it borrows.
enum AnyTick {
    Positioned {
        tick: Box<Tick>,
        loaded: Arc<LoadedArm>,
        _cloud: Option<Arc<JointLimitCloud>>,
    },
    Whole {
        tick: Box<whole::WholeTeleoperatorTick>,
        loaded: Arc<LoadedWholeArm>,
    },
}

impl AnyTick {
    /// The tick for `arm`: a three-joint arm's with `renderer` (default `cloud`) over
    /// `cloud`; a whole arm's joint-space proxy, which takes neither.
    fn new(
        arm: &AnyArm<'_>,
        cloud: Option<&Cloud>,
        renderer: Option<&str>,
        device: &str,
    ) -> PyResult<AnyTick> {
        match arm {
            AnyArm::Positioned(arm) => {
                let loaded = Arc::clone(&arm.loaded);
                let cloud = cloud.map(|c| Arc::clone(&c.cloud));
                let tick = make_tick(&loaded, cloud.as_ref(), renderer, device)?;
                Ok(AnyTick::Positioned {
                    tick: Box::new(tick),
                    loaded,
                    _cloud: cloud,
                })
            }
            AnyArm::Whole(arm) => {
                if cloud.is_some() || renderer.is_some() {
                    return Err(ParameterError::new_err(
                        "a WholeArm is rendered by the joint-space proxy, which needs no cloud and has no other renderer: pass neither `cloud` nor `renderer`",
                    ));
                }
                let loaded = Arc::clone(&arm.loaded);
                Ok(AnyTick::Whole {
                    tick: Box::new(whole::make_whole_tick(&loaded, device)?),
                    loaded,
                })
            }
        }
    }

    /// Tick `hips` as `limen simulate` does, its CSV tick log. The three-joint robot
    /// starts at rest lined up with the first usable row; a whole arm at home.
    fn simulate(&mut self, hips: &[[f64; 3]]) -> std::io::Result<Vec<u8>> {
        let mut out = Vec::new();
        match self {
            AnyTick::Positioned { tick, loaded, .. } => {
                let mapping = tick.config().mapping.clone();
                if let Some(first) = hips
                    .iter()
                    .map(|h| mapping.robot_from_device(&Point3::from(*h)))
                    .find(|p| p.coords.iter().all(|c| c.is_finite()))
                {
                    tick.place_robot(&limen::arm::feasible_configuration_near(
                        &loaded.arm,
                        &first,
                    ));
                }
                let ticks: Vec<_> = hips.iter().map(|h| tick.tick(&Point3::from(*h))).collect();
                let period = tick.config().period_s;
                limen::simulation::write_ticks_csv(&mut out, &loaded.arm, &ticks, period)?;
            }
            AnyTick::Whole { tick, loaded } => {
                let ticks: Vec<_> = hips.iter().map(|h| tick.tick(&Point3::from(*h))).collect();
                let period = tick.config().period_s;
                limen::simulation::write_whole_ticks_csv(&mut out, &loaded.arm, &ticks, period)?;
            }
        }
        Ok(out)
    }

    /// Ticks per second over `hips`.
    fn rate(&mut self, hips: &[[f64; 3]]) -> f64 {
        let started = std::time::Instant::now();
        for h in hips {
            match self {
                AnyTick::Positioned { tick, .. } => {
                    std::hint::black_box(tick.tick(&Point3::from(*h)));
                }
                AnyTick::Whole { tick, .. } => {
                    std::hint::black_box(tick.tick(&Point3::from(*h)));
                }
            }
        }
        hips.len() as f64 / started.elapsed().as_secs_f64().max(1e-12)
    }
}

/// A stylus path's rows, copied once: the GIL is released while they are ticked, and
/// numpy's memory could change under another thread meanwhile.
fn path_rows(path: &Bound<'_, PyAny>) -> PyResult<Vec<[f64; 3]>> {
    let path = rows_of(path, "path", "an N x 3 array")?;
    let rows = rows3(&path, "path")?.collect();
    Ok(rows)
}

/// Run a stylus path (an `N x 3` array, device frame, metres, one row per servo tick)
/// through the tick, as `limen simulate` does: a dict of arrays with the columns of its
/// CSV (numbers as float arrays, `state` and `active` as lists of strings). A three-joint
/// arm's robot starts at rest lined up with the first row; a whole arm starts at home.
/// The GIL is released while it runs.
#[pyfunction]
#[pyo3(signature = (arm, path, cloud = None, renderer = None, device = "omni"))]
fn simulate<'py>(
    py: Python<'py>,
    arm: AnyArm<'py>,
    path: &Bound<'py, PyAny>,
    cloud: Option<&Cloud>,
    renderer: Option<&str>,
    device: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let hips = path_rows(path)?;
    let mut tick = AnyTick::new(&arm, cloud, renderer, device)?;
    let csv = py.detach(|| tick.simulate(&hips));
    drop(tick);
    let csv = csv.map_err(|e| Error::new_err(e.to_string()))?;
    columns(py, &csv)
}

/// The same loop as ticking `path` from Python, run in Rust (the GIL released): ticks
/// per second, to compare with the Python loop's in one run.
#[pyfunction]
#[pyo3(signature = (arm, path, cloud = None, renderer = None, device = "omni"))]
fn native_tick_rate(
    py: Python<'_>,
    arm: AnyArm<'_>,
    path: &Bound<'_, PyAny>,
    cloud: Option<&Cloud>,
    renderer: Option<&str>,
    device: &str,
) -> PyResult<f64> {
    let hips = path_rows(path)?;
    let mut tick = AnyTick::new(&arm, cloud, renderer, device)?;
    let rate = py.detach(|| tick.rate(&hips));
    drop(tick);
    Ok(rate)
}

/// The arm of an arm file of either kind: an `Arm` (three positioning joints) or a
/// `WholeArm` (`positioning = "all"`).
#[pyfunction]
fn load_arm(py: Python<'_>, path: PathBuf) -> PyResult<Py<PyAny>> {
    Ok(match ArmFile::from_file(&path).map_err(arm_file_error)? {
        ArmFile::Positioned(loaded) => Py::new(
            py,
            Arm {
                loaded: Arc::new(loaded),
            },
        )?
        .into_any(),
        ArmFile::Whole(loaded) => Py::new(
            py,
            WholeArm {
                loaded: Arc::new(loaded),
            },
        )?
        .into_any(),
    })
}

/// A CSV (header row, then rows) as a dict of columns.
fn columns<'py>(py: Python<'py>, csv: &[u8]) -> PyResult<Bound<'py, PyDict>> {
    let text = std::str::from_utf8(csv).map_err(|e| Error::new_err(e.to_string()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let mut numbers: Vec<Vec<f64>> = vec![Vec::new(); header.len()];
    let mut words: Vec<Vec<String>> = vec![Vec::new(); header.len()];
    for line in lines {
        for (k, cell) in line.split(',').enumerate().take(header.len()) {
            match cell.parse::<f64>() {
                Ok(v) if words[k].is_empty() => numbers[k].push(v),
                _ => words[k].push(cell.to_string()),
            }
        }
    }
    let d = PyDict::new(py);
    for (k, name) in header.iter().enumerate() {
        if words[k].is_empty() {
            d.set_item(
                *name,
                PyArray1::from_vec(py, std::mem::take(&mut numbers[k])),
            )?;
        } else {
            d.set_item(*name, std::mem::take(&mut words[k]))?;
        }
    }
    Ok(d)
}

/// The native part of the `limen` package.
#[pymodule]
fn _limen(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<Arm>()?;
    m.add_class::<Cloud>()?;
    m.add_class::<Teleoperator_>()?;
    m.add_class::<WholeArm>()?;
    m.add_class::<whole::WholeTeleoperator>()?;
    m.add_function(wrap_pyfunction!(load_arm, m)?)?;
    m.add_function(wrap_pyfunction!(read_cloud, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(native_tick_rate, m)?)?;
    m.add("Error", py.get_type::<Error>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("ArmError", py.get_type::<ArmError>())?;
    m.add("ParameterError", py.get_type::<ParameterError>())?;
    m.add("FileError", py.get_type::<FileError>())?;
    Ok(())
}

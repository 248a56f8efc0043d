//! Arms positioned by all their joints (`positioning = "all"`, docs/ARMS.md): the arm's
//! kinematics and the joint-space proxy's tick, with numpy arrays in and out.

use std::sync::{Arc, Mutex};

use limen::arm::{ChainConfiguration, LoadedWholeArm, Orientation, MAX_CHAIN_JOINTS};
use limen::haptics::{JointSpaceParams, WholeArmTeleoperator, WholeTickOutput};
use nalgebra::Point3;
use numpy::ndarray::ArrayView1;
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{config_of, point3, rows_of, to_py, values_of, vector, Error, InputError};

/// An arm positioned by every moving joint of its chain (an arm file with
/// `positioning = "all"`): joint values are `N x dof` arrays, URDF values in radians, in
/// chain order (`joints`); positions are metres in the root frame.
#[pyclass(module = "limen", frozen)]
pub(crate) struct WholeArm {
    pub(crate) loaded: Arc<LoadedWholeArm>,
}

impl WholeArm {
    /// One configuration from `dof` values, or an InputError naming `what`.
    fn configuration(&self, row: ArrayView1<'_, f64>, what: &str) -> PyResult<ChainConfiguration> {
        let arm = &self.loaded.arm;
        if row.len() != arm.dof() {
            return Err(InputError::new_err(format!(
                "{what} must have {} values (one per joint of {}: {}), got {}",
                arm.dof(),
                arm.name(),
                self.joint_names().join(", "),
                row.len()
            )));
        }
        let mut c = [0.0; MAX_CHAIN_JOINTS];
        for (k, v) in row.iter().enumerate() {
            if !v.is_finite() {
                return Err(InputError::new_err(format!(
                    "{what} has a value that is not finite: {v} for joint {}",
                    arm.joints()[k].name
                )));
            }
            c[k] = *v;
        }
        Ok(c)
    }

    /// The rows of an `N x dof` array as configurations, read in place.
    fn configurations(
        &self,
        q: &PyReadonlyArray2<'_, f64>,
        what: &str,
    ) -> PyResult<Vec<ChainConfiguration>> {
        let view = q.as_array();
        let dof = self.loaded.arm.dof();
        if view.ncols() != dof {
            return Err(InputError::new_err(format!(
                "{what} must be an N x {dof} array (one column per joint of {}: {}), got {} x {}",
                self.loaded.arm.name(),
                self.joint_names().join(", "),
                view.nrows(),
                view.ncols()
            )));
        }
        view.rows()
            .into_iter()
            .map(|row| self.configuration(row, what))
            .collect()
    }

    /// `q` as an `N x dof` float64 array.
    fn rows<'py>(&self, q: &Bound<'py, PyAny>) -> PyResult<PyReadonlyArray2<'py, f64>> {
        rows_of(q, "q", &format!("an N x {} array", self.loaded.arm.dof()))
    }

    fn joint_names(&self) -> Vec<String> {
        self.loaded
            .arm
            .joints()
            .iter()
            .map(|j| j.name.clone())
            .collect()
    }

    /// One value per joint, as a numpy array.
    fn per_joint<'py>(
        &self,
        py: Python<'py>,
        f: impl Fn(usize) -> f64,
    ) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, (0..self.loaded.arm.dof()).map(f).collect())
    }
}

#[pymethods]
impl WholeArm {
    /// The arm of an arm file with `positioning = "all"` and the URDF it names.
    #[staticmethod]
    fn from_file(path: std::path::PathBuf) -> PyResult<WholeArm> {
        match limen::arm::ArmFile::from_file(&path).map_err(crate::arm_file_error)? {
            limen::arm::ArmFile::Whole(loaded) => Ok(WholeArm {
                loaded: Arc::new(loaded),
            }),
            limen::arm::ArmFile::Positioned(_) => Err(crate::ArmError::new_err(format!(
                "{}: this arm file positions with three joints: load it with limen.Arm.from_file (or limen.load_arm, which takes either kind)",
                path.display()
            ))),
        }
    }

    /// The arm's name.
    #[getter]
    fn name(&self) -> String {
        self.loaded.arm.name().to_string()
    }

    /// Number of joints (the columns of every joint array).
    #[getter]
    fn dof(&self) -> usize {
        self.loaded.arm.dof()
    }

    /// Every moving joint of the chain, URDF names, in chain order.
    #[getter]
    fn joints(&self) -> Vec<String> {
        self.joint_names()
    }

    /// Lower limits, radians (`-inf` for a joint without a range).
    #[getter]
    fn lower_rad<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.per_joint(py, |k| self.loaded.arm.joints()[k].lower_rad)
    }

    /// Upper limits, radians (`+inf` for a joint without a range).
    #[getter]
    fn upper_rad<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.per_joint(py, |k| self.loaded.arm.joints()[k].upper_rad)
    }

    /// Velocity limits, radians per second.
    #[getter]
    fn velocity_rad_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.per_joint(py, |k| self.loaded.arm.joints()[k].rate.max_velocity_rad_s)
    }

    /// Acceleration limits, radians per second squared.
    #[getter]
    fn acceleration_rad_s2<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.per_joint(py, |k| {
            self.loaded.arm.joints()[k].rate.max_acceleration_rad_s2
        })
    }

    /// Which joints the arm file holds at their home value.
    #[getter]
    fn held<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_vec(
            py,
            self.loaded.arm.joints().iter().map(|j| j.held).collect(),
        )
    }

    /// Where the arm starts, radians.
    #[getter]
    fn home_rad<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.per_joint(py, |k| self.loaded.arm.home()[k])
    }

    /// The commanded point in the tip link's frame, metres.
    #[getter]
    fn point_in_tip<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vector(py, self.loaded.arm.point_in_tip().coords)
    }

    /// `("held", tolerance_rad)` when the tool's orientation is held at home's within the
    /// tolerance, `("free", None)` when only the point is positioned.
    #[getter]
    fn orientation(&self) -> (&'static str, Option<f64>) {
        match self.loaded.arm.orientation() {
            Orientation::Held { tolerance_rad } => ("held", Some(tolerance_rad)),
            Orientation::Free => ("free", None),
        }
    }

    /// The commanded point of an `N x dof` array of joint values: `N x 3`, metres.
    fn forward<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<[f64; 3]> = self
            .configurations(&self.rows(q)?, "q")?
            .iter()
            .map(|c| point3(self.loaded.arm.point_in_root(c)))
            .collect();
        Ok(crate::array3(py, rows))
    }

    /// The tool frame of an `N x dof` array of joint values: `N x 4 x 4` homogeneous
    /// transforms (the tip link's orientation, at the commanded point), root frame.
    fn tool_pose<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let configurations = self.configurations(&self.rows(q)?, "q")?;
        let flat: Vec<f64> = configurations
            .iter()
            .flat_map(|c| {
                let m = self.loaded.arm.tool_in_root(c).to_homogeneous();
                // Row-major, as numpy reads it.
                let mut out = [0.0; 16];
                for r in 0..4 {
                    for col in 0..4 {
                        out[4 * r + col] = m[(r, col)];
                    }
                }
                out
            })
            .collect();
        Ok(PyArray1::from_vec(py, flat)
            .reshape([configurations.len(), 4, 4])
            .expect("n x 16 elements reshape to n x 4 x 4"))
    }

    /// The geometric Jacobian at one configuration (`dof` values): `6 x dof`, the rows the
    /// commanded point's linear velocity (metres per radian) and the tool's angular
    /// velocity (radians per radian), root frame.
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = values_of(q, "q", &format!("{} numbers", self.loaded.arm.dof()))?;
        let c = self.configuration(q.as_array(), "q")?;
        let mut j = [[0.0; 6]; MAX_CHAIN_JOINTS];
        self.loaded.arm.jacobian(&c, &mut j);
        let dof = self.loaded.arm.dof();
        let flat: Vec<f64> = (0..6)
            .flat_map(|r| j[..dof].iter().map(move |column| column[r]))
            .collect();
        Ok(PyArray1::from_vec(py, flat)
            .reshape([6, dof])
            .expect("6 x dof elements reshape to 6 x dof"))
    }

    /// Whether each row of an `N x dof` array is within every joint's range (held joints
    /// at their values).
    fn within_limits<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let rows = self.configurations(&self.rows(q)?, "q")?;
        Ok(PyArray1::from_vec(
            py,
            rows.iter()
                .map(|c| self.loaded.arm.within_limits(c))
                .collect(),
        ))
    }
}

/// The whole-arm tick's output as a dict.
pub(crate) fn tick_dict<'py>(
    py: Python<'py>,
    arm: &limen::arm::WholeArm,
    out: &WholeTickOutput,
) -> PyResult<Bound<'py, PyDict>> {
    let n = arm.dof();
    let joints = |c: &ChainConfiguration| PyArray1::from_vec(py, c[..n].to_vec());
    let d = PyDict::new(py);
    d.set_item("force_in_device_n", vector(py, out.force_in_device_n))?;
    d.set_item("proxy_in_robot", vector(py, out.proxy_in_robot.coords))?;
    d.set_item("proxy_rad", joints(&out.proxy_q_rad))?;
    d.set_item("command_rad", joints(&out.command_rad))?;
    d.set_item("command_driver_rad", joints(&out.command_driver_rad))?;
    d.set_item(
        "command_velocity_rad_s",
        joints(&out.command_velocity_rad_s),
    )?;
    d.set_item("state", out.state.name())?;
    // As the tick log's `active` column: the joint limits, then `orientation` and `speed`
    // when those hold the proxy back, `reach` when only the arm's reach does.
    let active = limen::simulation::active_label(arm, out);
    d.set_item("active", limen::simulation::label_words(&active))?;
    d.set_item("input_valid", out.input_valid)?;
    d.set_item("speed_limited", out.speed_limited)?;
    d.set_item("orientation_limited", out.orientation_limited)?;
    d.set_item("orientation_error_rad", out.orientation_error_rad)?;
    d.set_item("lag_m", out.lag_m)?;
    d.set_item("penetration_m", out.penetration_m)?;
    d.set_item("force_scale", out.force_scale)?;
    Ok(d)
}

/// The whole-arm tick, borrowing an arm its owner keeps alive.
pub(crate) type WholeTeleoperatorTick = WholeArmTeleoperator<'static>;

/// The whole-arm tick for `loaded` and `device`, borrowing the arm for as long as the
/// caller keeps the `Arc` alive.
pub(crate) fn make_whole_tick(
    loaded: &Arc<LoadedWholeArm>,
    device: &str,
) -> PyResult<WholeTeleoperatorTick> {
    // SAFETY: the arm is behind an `Arc` that the returned tick's owner keeps
    // (`WholeTeleoperator`, `simulate`) and drops after the tick: the reference outlives it.
    let arm: &'static limen::arm::WholeArm = unsafe { &(*Arc::as_ptr(loaded)).arm };
    let config = config_of(&loaded.device, device)?;
    let params = JointSpaceParams {
        period_s: config.period_s,
        ..JointSpaceParams::default()
    };
    WholeArmTeleoperator::new(arm, params, config).map_err(to_py)
}

/// The teleoperation tick of an arm positioned by all its joints (the joint-space proxy):
/// `tick(hip_in_device)` returns the force for the device and the joint command for every
/// joint, within every joint's range, velocity and acceleration limits.
#[pyclass(module = "limen")]
pub(crate) struct WholeTeleoperator {
    // Declared first: dropped before the arm it borrows.
    tick: Mutex<WholeTeleoperatorTick>,
    loaded: Arc<LoadedWholeArm>,
}

#[pymethods]
impl WholeTeleoperator {
    /// A teleoperator for `arm` (a `WholeArm`) and `device` (`omni` or `touch`), the robot
    /// at rest at home.
    #[new]
    #[pyo3(signature = (arm, device = "omni"))]
    fn new(arm: &WholeArm, device: &str) -> PyResult<Self> {
        let loaded = Arc::clone(&arm.loaded);
        Ok(WholeTeleoperator {
            tick: Mutex::new(make_whole_tick(&loaded, device)?),
            loaded,
        })
    }

    /// One servo tick for the stylus at `hip_in_device` (3 numbers, device frame, metres):
    /// a dict of `force_in_device_n`, `proxy_in_robot`, `proxy_rad`, `command_rad`,
    /// `command_driver_rad`, `command_velocity_rad_s`, `state`, `active` (joint limits as
    /// `name:min` / `name:max`, then `orientation`, `speed`, or `reach` when nothing else
    /// holds the proxy back), `speed_limited`, `orientation_limited`,
    /// `orientation_error_rad`, `lag_m`, `penetration_m`, `force_scale` and `input_valid`.
    fn tick<'py>(
        &self,
        py: Python<'py>,
        hip_in_device: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let hip_in_device = crate::point_of(hip_in_device, "hip_in_device")?;
        let mut t = self
            .tick
            .lock()
            .map_err(|_| Error::new_err("the teleoperator was poisoned by an earlier panic"))?;
        let out = t.tick(&Point3::from(hip_in_device));
        tick_dict(py, &self.loaded.arm, &out)
    }
}

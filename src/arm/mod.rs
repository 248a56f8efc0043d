//! The arm model: forward and inverse kinematics, joint limits, conventions.
//!
//! [`ArmModel`] is what the sampling and retrieval stages need; [`LevelledArm`] is the
//! paper's 3-DOF-constrained youBot (and any arm of its shape), loadable from TOML.

mod arm_file;
mod chain;
mod config;
mod driver;
mod joints;
mod levelled;
mod limit;
mod model;
mod projection;
mod surface;
mod urdf_arm;
mod whole_arm;
mod yaw_pitch;

pub use arm_file::{
    ArmFile, DeviceDefaults, LoadedArm, LoadedWholeArm, DEFAULT_ORIENTATION_TOLERANCE_DEG,
    YOUBOT_ARM_FILE, YOUBOT_URDF,
};
pub use chain::{Chain, ChainJoint, JointMotion};
pub use joints::{deg, Actuated, DriverAngles, Interval, JointAngles, JointBox};
pub use levelled::{
    Geometry, JointSpec, LevelledArm, AXIS_CLEARANCE_M, JOINT_NAMES, STRETCH_SNAP_M,
};
pub use limit::{Limit, Violations};
pub use model::{
    actuated_box, actuated_from_columns, Affine, ArmModel, IkSolution, JointColumn, RateLimit,
};
pub(crate) use projection::within_limits;
pub use projection::{feasible_configuration_near, home_configuration, project_to_limits};
pub use surface::{Side, Surface, SurfaceEntry, SurfaceKind, SurfaceSet, SurfaceTable};
pub use urdf_arm::{
    column_word, ArmSpec, Branch, Coupling, JointSettings, PaperJoint, UrdfArm, AXIS_TOLERANCE_RAD,
    MAX_CHAIN_JOINTS, MAX_LIMITED_JOINTS,
};
pub use whole_arm::{ChainConfiguration, Orientation, WholeArm, WholeJoint, WholeSpec};
pub use yaw_pitch::{PlanarSolution, YawPitchPitch};

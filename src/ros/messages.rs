//! The ROS 2 messages a recording holds, their `ros2msg` schemas (each with the
//! definitions it depends on, as rosbag2 writes them), and the CDR of each.

use nalgebra::{Isometry3, Point3, Vector3};

use super::cdr::{CdrReader, CdrWriter};

/// The separator rosbag2 puts between a schema's definition and each dependency's.
const SEPARATOR: &str =
    "================================================================================";

const TIME: &str = "int32 sec\nuint32 nanosec\n";
const HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const POINT: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const VECTOR3: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const POSE: &str = "Point position\nQuaternion orientation\n";
const WRENCH: &str = "Vector3  force\nVector3  torque\n";
const TRANSFORM: &str = "Vector3 translation\nQuaternion rotation\n";
const TRANSFORM_STAMPED: &str =
    "std_msgs/Header header\nstring child_frame_id\nTransform transform\n";
const POINT_FIELD: &str = "uint8 INT8    = 1\nuint8 UINT8   = 2\nuint8 INT16   = 3\nuint8 UINT16  = 4\nuint8 INT32   = 5\nuint8 UINT32  = 6\nuint8 FLOAT32 = 7\nuint8 FLOAT64 = 8\nstring name\nuint32 offset\nuint8  datatype\nuint32 count\n";

/// The `limen_msgs/msg/LimitState` definition: what holds the proxy back on a tick.
pub const LIMIT_STATE: &str = "# What holds limen's proxy back on one tick (docs/ROS.md).\nstd_msgs/Header header\n# free, contact or penetrating (docs/HAPTICS.md).\nstring state\n# The limits the proxy is held against: surface labels (A2max) for an arm positioned by\n# three joints; for one positioned by all joints <joint>:min or <joint>:max, then\n# orientation and speed where those hold it back, or reach where only the reach does.\nstring[] active\n# The start-up gate and ramp: 0 (no force) to 1 (full force).\nfloat64 force_scale\n# How far the stylus is beyond what it feels, robot frame, metres: along the contact\n# normal for an arm positioned by three joints, its distance from the felt point for one\n# positioned by all joints.\nfloat64 penetration_m\n# How far the arm at the command trails the proxy, robot frame, metres.\nfloat64 lag_m\n# Whether the stylus position was usable (finite, and finite in the robot frame).\nbool input_valid\n# The angle between the commanded tool's orientation and the held one, radians (0 where\n# the orientation is free, and for an arm positioned by three joints).\nfloat64 orientation_error_rad\n";

/// A message type: its full name and its `ros2msg` schema text.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct MessageType {
    /// `package/msg/Name`.
    pub name: &'static str,
    main: &'static str,
    dependencies: &'static [(&'static str, &'static str)],
}

impl MessageType {
    /// The schema: the definition, then each dependency after a separator line and
    /// `MSG: package/Name`.
    pub fn schema(&self) -> String {
        let mut out = self.main.to_string();
        for (name, text) in self.dependencies {
            out.push_str(&format!("\n{SEPARATOR}\nMSG: {name}\n{text}"));
        }
        out
    }
}

const STAMPED: [(&str, &str); 2] = [
    ("std_msgs/Header", HEADER),
    ("builtin_interfaces/Time", TIME),
];

/// `geometry_msgs/msg/PointStamped`.
pub const POINT_STAMPED: MessageType = MessageType {
    name: "geometry_msgs/msg/PointStamped",
    main: "std_msgs/Header header\ngeometry_msgs/Point point\n",
    dependencies: &[STAMPED[0], STAMPED[1], ("geometry_msgs/Point", POINT)],
};

/// `geometry_msgs/msg/PoseStamped`.
pub const POSE_STAMPED: MessageType = MessageType {
    name: "geometry_msgs/msg/PoseStamped",
    main: "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
    dependencies: &[
        STAMPED[0],
        STAMPED[1],
        ("geometry_msgs/Pose", POSE),
        ("geometry_msgs/Point", POINT),
        ("geometry_msgs/Quaternion", QUATERNION),
    ],
};

/// `geometry_msgs/msg/WrenchStamped`.
pub const WRENCH_STAMPED: MessageType = MessageType {
    name: "geometry_msgs/msg/WrenchStamped",
    main: "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n",
    dependencies: &[
        STAMPED[0],
        STAMPED[1],
        ("geometry_msgs/Wrench", WRENCH),
        ("geometry_msgs/Vector3", VECTOR3),
    ],
};

/// `sensor_msgs/msg/JointState`.
pub const JOINT_STATE: MessageType = MessageType {
    name: "sensor_msgs/msg/JointState",
    main: "std_msgs/Header header\n\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
    dependencies: &STAMPED,
};

/// `sensor_msgs/msg/PointCloud2`.
pub const POINT_CLOUD2: MessageType = MessageType {
    name: "sensor_msgs/msg/PointCloud2",
    main: "std_msgs/Header header\n\nuint32 height\nuint32 width\n\nPointField[] fields\n\nbool    is_bigendian\nuint32  point_step\nuint32  row_step\nuint8[] data\n\nbool is_dense\n",
    dependencies: &[
        STAMPED[0],
        STAMPED[1],
        ("sensor_msgs/PointField", POINT_FIELD),
    ],
};

/// `std_msgs/msg/String`.
pub const STRING: MessageType = MessageType {
    name: "std_msgs/msg/String",
    main: "string data\n",
    dependencies: &[],
};

/// `tf2_msgs/msg/TFMessage`.
pub const TF_MESSAGE: MessageType = MessageType {
    name: "tf2_msgs/msg/TFMessage",
    main: "geometry_msgs/TransformStamped[] transforms\n",
    dependencies: &[
        ("geometry_msgs/TransformStamped", TRANSFORM_STAMPED),
        STAMPED[0],
        STAMPED[1],
        ("geometry_msgs/Transform", TRANSFORM),
        ("geometry_msgs/Vector3", VECTOR3),
        ("geometry_msgs/Quaternion", QUATERNION),
    ],
};

/// `limen_msgs/msg/LimitState` ([`LIMIT_STATE`]).
pub const LIMIT_STATE_TYPE: MessageType = MessageType {
    name: "limen_msgs/msg/LimitState",
    main: LIMIT_STATE,
    dependencies: &STAMPED,
};

/// A `builtin_interfaces/Time` and a frame: a message's header.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Stamp<'a> {
    /// Nanoseconds since the clock's epoch.
    pub time_ns: u64,
    /// The frame the message's values are in.
    pub frame_id: &'a str,
}

fn header(w: &mut CdrWriter, stamp: &Stamp<'_>) {
    w.i32((stamp.time_ns / 1_000_000_000) as i32);
    w.u32((stamp.time_ns % 1_000_000_000) as u32);
    w.string(stamp.frame_id);
}

fn xyz(w: &mut CdrWriter, v: &Vector3<f64>) {
    w.f64(v.x);
    w.f64(v.y);
    w.f64(v.z);
}

/// A `geometry_msgs/msg/PointStamped`.
pub fn point_stamped(stamp: &Stamp<'_>, p: &Point3<f64>) -> Vec<u8> {
    let mut w = CdrWriter::new();
    header(&mut w, stamp);
    xyz(&mut w, &p.coords);
    w.finish()
}

/// A `geometry_msgs/msg/PoseStamped` at `p` with the identity orientation.
pub fn pose_stamped(stamp: &Stamp<'_>, p: &Point3<f64>) -> Vec<u8> {
    let mut w = CdrWriter::new();
    header(&mut w, stamp);
    xyz(&mut w, &p.coords);
    for q in [0.0, 0.0, 0.0, 1.0] {
        w.f64(q);
    }
    w.finish()
}

/// A `geometry_msgs/msg/WrenchStamped` of a force (no torque).
pub fn wrench_stamped(stamp: &Stamp<'_>, force: &Vector3<f64>) -> Vec<u8> {
    let mut w = CdrWriter::new();
    header(&mut w, stamp);
    xyz(&mut w, force);
    xyz(&mut w, &Vector3::zeros());
    w.finish()
}

/// A `sensor_msgs/msg/JointState` (no efforts).
pub fn joint_state(
    stamp: &Stamp<'_>,
    names: &[String],
    position: &[f64],
    velocity: &[f64],
) -> Vec<u8> {
    let mut w = CdrWriter::new();
    header(&mut w, stamp);
    w.len(names.len());
    for n in names {
        w.string(n);
    }
    for values in [position, velocity] {
        w.len(values.len());
        for v in values {
            w.f64(*v);
        }
    }
    w.len(0);
    w.finish()
}

/// A `std_msgs/msg/String`.
pub fn string(text: &str) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.string(text);
    w.finish()
}

/// A `tf2_msgs/msg/TFMessage`: `(parent, child, parent_from_child)` at `time_ns`.
pub fn tf_message(time_ns: u64, transforms: &[(&str, &str, Isometry3<f64>)]) -> Vec<u8> {
    let mut w = CdrWriter::new();
    w.len(transforms.len());
    for (parent, child, t) in transforms {
        header(
            &mut w,
            &Stamp {
                time_ns,
                frame_id: parent,
            },
        );
        w.string(child);
        xyz(&mut w, &t.translation.vector);
        let q = t.rotation.quaternion();
        for v in [q.i, q.j, q.k, q.w] {
            w.f64(v);
        }
    }
    w.finish()
}

/// A `limen_msgs/msg/LimitState`.
pub struct LimitState<'a> {
    /// The proxy's state's name.
    pub state: &'a str,
    /// The limits holding it back.
    pub active: &'a [String],
    /// The force gate, 0 to 1.
    pub force_scale: f64,
    /// Stylus beyond the proxy, metres.
    pub penetration_m: f64,
    /// The arm's lag behind the proxy, metres.
    pub lag_m: f64,
    /// Whether the stylus position was usable.
    pub input_valid: bool,
    /// The commanded tool's angle from the held orientation, radians.
    pub orientation_error_rad: f64,
}

/// The CDR of a [`LimitState`].
pub fn limit_state(stamp: &Stamp<'_>, s: &LimitState<'_>) -> Vec<u8> {
    let mut w = CdrWriter::new();
    header(&mut w, stamp);
    w.string(s.state);
    w.len(s.active.len());
    for a in s.active {
        w.string(a);
    }
    w.f64(s.force_scale);
    w.f64(s.penetration_m);
    w.f64(s.lag_m);
    w.bool(s.input_valid);
    w.f64(s.orientation_error_rad);
    w.finish()
}

/// A `sensor_msgs/msg/PointCloud2` of `points` (x, y, z as float32) with a `label`
/// (uint8) each: one row, 16 bytes a point.
pub fn point_cloud2(stamp: &Stamp<'_>, points: &[[f64; 3]], labels: &[u8]) -> Vec<u8> {
    const STEP: u32 = 16;
    let mut w = CdrWriter::new();
    header(&mut w, stamp);
    w.u32(1);
    w.u32(points.len() as u32);
    let fields: [(&str, u32, u8); 4] = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("label", 12, 2)];
    w.len(fields.len());
    for (name, offset, datatype) in fields {
        w.string(name);
        w.u32(offset);
        w.u8(datatype);
        w.u32(1);
    }
    w.bool(false);
    w.u32(STEP);
    w.u32(STEP * points.len() as u32);
    let mut data = Vec::with_capacity(points.len() * STEP as usize);
    for (p, label) in points.iter().zip(labels) {
        for c in p {
            data.extend_from_slice(&(*c as f32).to_le_bytes());
        }
        data.extend_from_slice(&[*label, 0, 0, 0]);
    }
    w.bytes(&data);
    w.bool(true);
    w.finish()
}

/// The position of a `geometry_msgs/msg/PointStamped` or `PoseStamped` (both begin with
/// a header and then three float64).
pub fn stamped_position(data: &[u8]) -> Result<Point3<f64>, String> {
    let mut r = CdrReader::new(data)?;
    r.i32()?;
    r.u32()?;
    r.string()?;
    Ok(Point3::new(r.f64()?, r.f64()?, r.f64()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_reads_back_from_either_stamped_message() {
        let stamp = Stamp {
            time_ns: 3_000_000_007,
            frame_id: "haptic_device",
        };
        let p = Point3::new(0.1, -0.2, 0.3);
        assert_eq!(stamped_position(&point_stamped(&stamp, &p)), Ok(p));
        assert_eq!(stamped_position(&pose_stamped(&stamp, &p)), Ok(p));
        assert!(stamped_position(&string("a std_msgs/String")).is_err());
    }

    #[test]
    fn schemas_name_each_dependency_once() {
        let s = TF_MESSAGE.schema();
        assert!(s.starts_with("geometry_msgs/TransformStamped[] transforms\n"));
        for dep in ["std_msgs/Header", "geometry_msgs/Quaternion"] {
            assert_eq!(s.matches(&format!("MSG: {dep}\n")).count(), 1, "{s}");
        }
    }
}

//! The cloud's files: written, read back, and refused cleanly when something is wrong.

mod common;
use common::scratch;

use limen::arm::LevelledArm;
use limen::io::{read_samples, write_cloud, Encoding};
use limen::sampling::{sample_boundary, JointLimitCloud};

fn cloud() -> JointLimitCloud {
    sample_boundary(&LevelledArm::youbot(), 0.02).unwrap()
}

fn round_trip(file: &str, encoding: Encoding, position_tolerance: f64) {
    let cloud = cloud();
    let dir = scratch(file);
    let path = dir.join(file);
    write_cloud(&path, &cloud, encoding).unwrap();
    let back = read_samples(&path).unwrap();
    assert_eq!(back.len(), cloud.len());
    for (a, b) in cloud.iter().zip(&back) {
        assert_eq!(a.surface, b.surface);
        assert!(
            (a.position - b.position).norm() <= position_tolerance,
            "{a:?} {b:?}"
        );
        assert_eq!(a.angles, b.angles);
    }
    // Nothing but the file is left in the directory.
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn ply_binary_and_ascii_round_trip_exactly() {
    round_trip("cloud.ply", Encoding::Binary, 0.0);
    round_trip("cloud-ascii.ply", Encoding::Ascii, 0.0);
}

#[test]
fn pcd_round_trips_with_float_positions() {
    // PCL's point types hold float32 positions: 0.3 m in float32 is within 3e-8 m.
    round_trip("cloud.pcd", Encoding::Binary, 1e-7);
    round_trip("cloud-ascii.pcd", Encoding::Ascii, 1e-7);
}

#[test]
fn csv_round_trips_exactly() {
    round_trip("cloud.csv", Encoding::Ascii, 0.0);
}

#[test]
fn every_joint_column_of_any_arm_reads_back() {
    // A three-joint Panda: its columns are q_<joint> for every moving joint, no theta.
    let arm = limen::arm::LoadedArm::from_file(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/arms/panda.toml"
    )))
    .unwrap()
    .arm;
    let cloud = sample_boundary(&arm, 0.04).unwrap();
    let names: Vec<String> = cloud
        .joint_columns()
        .iter()
        .map(|c| c.name.clone())
        .collect();
    assert!(
        names.len() >= 7 && names.iter().all(|n| n.starts_with("q_")),
        "{names:?}"
    );
    let dir = scratch("joint-columns");
    for (file, encoding) in [
        ("c.ply", Encoding::Binary),
        ("c-ascii.ply", Encoding::Ascii),
        ("c.pcd", Encoding::Binary),
        ("c-ascii.pcd", Encoding::Ascii),
        ("c.csv", Encoding::Ascii),
    ] {
        let path = dir.join(file);
        write_cloud(&path, &cloud, encoding).unwrap();
        let back = limen::io::read_cloud_file(&path).unwrap();
        assert_eq!(back.joint_columns, names, "{file}");
        assert_eq!(back.samples.len(), cloud.len(), "{file}");
        assert_eq!(back.joint_values.len(), cloud.len() * names.len(), "{file}");
        for i in 0..cloud.len() {
            for k in 0..names.len() {
                let (ours, theirs) = (
                    cloud.column_value(i, k),
                    back.joint_values[i * names.len() + k],
                );
                assert_eq!(ours, theirs, "{file}: sample {i}, {}", names[k]);
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn headers_are_what_point_cloud_tools_expect() {
    let cloud = cloud();
    let dir = scratch("headers");
    let ply = dir.join("c.ply");
    write_cloud(&ply, &cloud, Encoding::Binary).unwrap();
    let bytes = std::fs::read(&ply).unwrap();
    let text = String::from_utf8_lossy(&bytes[..1200]);
    assert!(text.starts_with("ply\nformat binary_little_endian 1.0\n"));
    assert!(text.contains(&format!("element vertex {}\n", cloud.len())));
    // Every moving joint of the youBot's chain by URDF name, then the paper's angles.
    let joints = "property double q_arm_joint_1\nproperty double q_arm_joint_2\nproperty double q_arm_joint_3\nproperty double q_arm_joint_4\nproperty double q_arm_joint_5\n";
    assert!(text.contains(&format!("property double x\nproperty double y\nproperty double z\nproperty uchar surface\n{joints}property double theta1")), "{text}");
    assert!(
        text.contains(
            "comment surface codes: 0 A1min (arm_joint_1:max), 1 A1max (arm_joint_1:min)"
        ),
        "{text}"
    );
    let header_len = text.find("end_header\n").unwrap() + "end_header\n".len();
    assert_eq!(bytes.len() - header_len, cloud.len() * (3 * 8 + 1 + 9 * 8));

    let pcd = dir.join("c.pcd");
    write_cloud(&pcd, &cloud, Encoding::Binary).unwrap();
    let bytes = std::fs::read(&pcd).unwrap();
    let text = String::from_utf8_lossy(&bytes[..1200]);
    for line in [
        "VERSION 0.7",
        "FIELDS x y z label q_arm_joint_1 q_arm_joint_2 q_arm_joint_3 q_arm_joint_4 q_arm_joint_5 theta1 theta2 theta3 theta4",
        "SIZE 4 4 4 4 8 8 8 8 8 8 8 8 8",
        "TYPE F F F U F F F F F F F F F",
        &format!("POINTS {}", cloud.len()),
        "DATA binary",
    ] {
        assert!(text.contains(&format!("\n{line}\n")), "missing `{line}`");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_files_and_paths_are_refused_cleanly() {
    let cloud = cloud();
    let dir = scratch("bad");
    // Unknown extension, missing directory: an error naming the problem, nothing written.
    let err = write_cloud(&dir.join("c.xyz"), &cloud, Encoding::Binary)
        .unwrap_err()
        .to_string();
    assert!(err.contains(".ply, .pcd or .csv"), "{err}");
    let err = write_cloud(&dir.join("missing/c.ply"), &cloud, Encoding::Binary)
        .unwrap_err()
        .to_string();
    assert!(err.contains("does not exist"), "{err}");
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    // A truncated file is an error, not a short cloud.
    let path = dir.join("c.ply");
    write_cloud(&path, &cloud, Encoding::Binary).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() - 10]).unwrap();
    let err = read_samples(&path).unwrap_err().to_string();
    assert!(err.contains("truncated"), "{err}");
    // Garbage.
    std::fs::write(&path, b"hello").unwrap();
    assert!(read_samples(&path)
        .unwrap_err()
        .to_string()
        .contains("not a PLY"));
    let csv = dir.join("c.csv");
    std::fs::write(&csv, "x,y,z,surface\n1,2,3,A9max\n").unwrap();
    let err = read_samples(&csv).unwrap_err().to_string();
    assert!(err.contains("line 2") && err.contains("A9max"), "{err}");
    // Writing over an existing file replaces it whole.
    write_cloud(&path, &cloud, Encoding::Binary).unwrap();
    assert_eq!(read_samples(&path).unwrap().len(), cloud.len());
    std::fs::remove_dir_all(&dir).unwrap();
}

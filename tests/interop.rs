//! The files open in a third-party reader: Open3D (Debian's python3-open3d, which
//! `.ci/run` installs) reads our PLY and PCD, binary and ASCII, with the same points.
//!
//! Where Open3D is not installed the test fails and says how to install it.

use std::process::Command;

use limen::arm::LevelledArm;
use limen::io::{write_cloud, Encoding};
use limen::sampling::sample_boundary;

const PYTHON: &str = "/usr/bin/python3";

fn open3d_available() -> bool {
    Command::new(PYTHON)
        .args(["-c", "import open3d"])
        .output()
        .is_ok_and(|o| o.status.success())
}

#[test]
fn open3d_reads_our_ply_and_pcd() {
    // A missing reader fails the test: passing without checking anything would say
    // nothing about the files.
    assert!(
        open3d_available(),
        "Open3D is not installed for {PYTHON}: run .ci/run (it installs it) or `apt-get install python3-open3d`"
    );
    let cloud = sample_boundary(&LevelledArm::youbot(), 0.02).unwrap();
    let dir = std::env::temp_dir().join(format!("limen-interop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut files = Vec::new();
    for (name, encoding) in [
        ("b.ply", Encoding::Binary),
        ("a.ply", Encoding::Ascii),
        ("b.pcd", Encoding::Binary),
        ("a.pcd", Encoding::Ascii),
    ] {
        let path = dir.join(name);
        write_cloud(&path, &cloud, encoding).unwrap();
        files.push(path);
    }
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/interop/open3d_read.py");
    let out = Command::new(PYTHON)
        .arg(script)
        .args(&files)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<Vec<f64>> = text
        .lines()
        .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(lines.len(), files.len(), "{text}");
    let p0 = cloud.position(0);
    let sum = cloud.iter().fold([0.0; 3], |s, x| {
        [
            s[0] + x.position.x,
            s[1] + x.position.y,
            s[2] + x.position.z,
        ]
    });
    for (line, file) in lines.iter().zip(&files) {
        assert_eq!(line.len(), 7, "{file:?}: {line:?}");
        assert_eq!(line[0] as usize, cloud.len(), "{file:?}");
        // PCD stores float32 positions.
        for (a, b) in line[1..4].iter().zip([p0.x, p0.y, p0.z]) {
            assert!((a - b).abs() < 1e-6, "{file:?}: {line:?}");
        }
        for (a, b) in line[4..7].iter().zip(sum) {
            assert!(
                (a - b).abs() < 1e-6 * cloud.len() as f64,
                "{file:?}: {line:?}"
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

//! The `limen` command line, run as a user would.

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};

fn limen(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_limen"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("limen-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn sample_writes_the_cloud_and_reports_it() {
    let dir = scratch("sample");
    let out = dir.join("youbot.ply");
    let run = limen(
        &[
            "sample",
            "--spacing",
            "10mm",
            "--out",
            out.to_str().unwrap(),
            "--gap-probes",
            "2000",
        ],
        "",
    );
    let stdout = text(&run.stdout);
    assert!(run.status.success(), "{stdout}{}", text(&run.stderr));
    for needle in [
        "A1min",
        "workspace",
        "largest gap measured",
        "A3min:",
        "A4max:",
        "wrote",
    ] {
        assert!(stdout.contains(needle), "missing {needle}: {stdout}");
    }
    let back = limen::io::read_samples(&out).unwrap();
    let total: usize = stdout
        .lines()
        .find_map(|l| l.strip_prefix("spacing w = 10 mm: "))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert_eq!(back.len(), total);
    // The gap the tool reports is below w.
    let gap: f64 = stdout
        .lines()
        .find_map(|l| l.strip_prefix("largest gap measured: "))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert!(gap > 0.0 && gap < 10.0, "{gap}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sample_refuses_bad_spacing_and_leaves_no_file() {
    let dir = scratch("bad-spacing");
    let out = dir.join("c.ply");
    for spacing in ["0", "-1", "abc", "1e-9", "nan"] {
        let run = limen(
            &[
                "sample",
                "--spacing",
                spacing,
                "--out",
                out.to_str().unwrap(),
            ],
            "",
        );
        assert!(!run.status.success(), "{spacing} accepted");
        let err = text(&run.stderr);
        assert!(
            err.contains("spacing") || err.contains("length") || err.contains("MiB"),
            "{spacing}: {err}"
        );
        assert!(!out.exists());
    }
    let run = limen(
        &[
            "sample",
            "--spacing",
            "5mm",
            "--out",
            "/nonexistent-dir/c.ply",
        ],
        "",
    );
    assert!(!run.status.success());
    assert!(text(&run.stderr).contains("does not exist"));
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn fk_and_ik_read_and_write_csv() {
    let run = limen(&["fk", "--degrees"], "theta1,theta2,theta3\n30,20,60\n");
    assert!(run.status.success());
    let out = text(&run.stdout);
    let row: Vec<f64> = out
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|c| c.parse().unwrap())
        .collect();
    let expected = [0.213627, 0.109481, 0.284095];
    for (a, b) in row.iter().zip(expected) {
        assert!((a - b).abs() < 1e-6, "{out}");
    }
    // Driver convention, no header: the candle.
    let run = limen(
        &["fk", "--degrees", "--convention", "driver"],
        "170,65,-146\n",
    );
    let out = text(&run.stdout);
    assert!(out.contains("0.057,0.0,0.405"), "{out}");

    let run = limen(
        &["ik", "--degrees"],
        "x,y,z\n0.213627,0.109481,0.284095\n1,0,0.1\n",
    );
    let out = text(&run.stdout);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[0], "theta1,theta2,theta3,theta4,reachable,violated");
    let first: Vec<&str> = lines[1].split(',').collect();
    assert!((first[0].parse::<f64>().unwrap() - 30.0).abs() < 1e-3);
    assert_eq!(first[4], "true");
    assert!(
        lines[2].contains("false") && lines[2].contains("workspace="),
        "{out}"
    );

    let run = limen(&["ik", "--convention", "driver"], "0.057,0,0.405\n");
    let out = text(&run.stdout);
    assert!(
        out.starts_with("q1,q2,q3,q4,q5,reachable,violated\n"),
        "{out}"
    );

    let run = limen(&["ik"], "x,y,z\n0.1,0.2,oops\n");
    assert!(!run.status.success());
    assert!(text(&run.stderr).contains("line 2: `oops` is not a number"));
    let run = limen(&["ik"], "x,y\n0.1,0.2\n");
    assert!(!run.status.success());
    assert!(text(&run.stderr).contains("no `z` column"));
}

#[test]
fn info_prints_a_model_that_arm_loads() {
    let dir = scratch("info");
    let run = limen(&["info"], "");
    assert!(run.status.success());
    let toml = text(&run.stdout);
    let path = dir.join("arm.toml");
    std::fs::write(&path, &toml).unwrap();
    let run = limen(&["fk", "--arm", path.to_str().unwrap()], "0,0,0\n");
    assert!(text(&run.stdout).contains("0.057,0.0,0.405"));
    std::fs::write(&path, toml.replace("link1_m = 0.155", "link1_m = -1.0")).unwrap();
    let run = limen(&["info", "--arm", path.to_str().unwrap()], "");
    assert!(!run.status.success());
    assert!(
        text(&run.stderr).contains("geometry.link1_m"),
        "{}",
        text(&run.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn help_explains_itself() {
    let run = limen(&["--help"], "");
    let out = text(&run.stdout);
    for cmd in ["sample", "fk", "ik", "info"] {
        assert!(out.contains(cmd), "{out}");
    }
    let run = limen(&["sample", "--help"], "");
    assert!(text(&run.stdout).contains("--spacing"));
}

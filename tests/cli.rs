//! The `limen` command line, run as a user would.

mod common;
use common::scratch;

use std::io::Write;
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

/// The numbers of the first row after the header of a CSV output.
fn first_row(csv: &str) -> Vec<f64> {
    csv.lines()
        .nth(1)
        .unwrap_or_else(|| panic!("no row in {csv}"))
        .split(',')
        .map(|c| c.parse().unwrap())
        .collect()
}

#[test]
fn fk_and_ik_read_and_write_csv() {
    let run = limen(&["fk", "--degrees"], "theta1,theta2,theta3\n30,20,60\n");
    assert!(run.status.success());
    let out = text(&run.stdout);
    let row = first_row(&out);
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
    let candle = first_row(&out);
    for (a, b) in candle.iter().zip([0.057, 0.0, 0.405]) {
        assert!((a - b).abs() < 1e-12, "{out}");
    }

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
        out.starts_with(
            "arm_joint_1,arm_joint_2,arm_joint_3,arm_joint_4,arm_joint_5,reachable,violated\n"
        ),
        "{out}"
    );
    // The URDF's convention names every joint of the chain.
    let run = limen(
        &["ik", "--convention", "urdf", "--degrees"],
        "0.057,0,0.405\n",
    );
    let out = text(&run.stdout);
    let lines: Vec<&str> = out.lines().collect();
    assert!(
        lines[0]
            .starts_with("q_arm_joint_1,q_arm_joint_2,q_arm_joint_3,q_arm_joint_4,q_arm_joint_5,"),
        "{out}"
    );
    let q: Vec<f64> = lines[1]
        .split(',')
        .take(5)
        .map(|c| c.parse().unwrap())
        .collect();
    for (a, b) in q.iter().zip([170.0, 65.0, -146.0, 192.5, 167.5]) {
        assert!((a - b).abs() < 1e-9, "{out}");
    }

    let run = limen(&["ik"], "x,y,z\n0.1,0.2,oops\n");
    assert!(!run.status.success());
    assert!(text(&run.stderr).contains("line 2: `oops` is not a number"));
    let run = limen(&["ik"], "x,y\n0.1,0.2\n");
    assert!(!run.status.success());
    assert!(text(&run.stderr).contains("no `z` column"));
}

#[test]
fn info_describes_the_arm_and_arm_init_writes_a_file_that_loads() {
    let run = limen(&["info"], "");
    assert!(run.status.success());
    let out = text(&run.stdout);
    for needle in [
        "closed form",
        "A1min",
        "arm_joint_1:max",
        "workspace",
        "q_arm_joint_5",
    ] {
        assert!(out.contains(needle), "missing {needle}: {out}");
    }
    let dir = scratch("arm-init");
    let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("arms/urdf/ur5_robot.urdf");
    let file = dir.join("ur5.toml");
    let run = limen(
        &[
            "arm",
            "init",
            urdf.to_str().unwrap(),
            "--tip",
            "wrist_1_link",
            "--root",
            "base_link",
            "-o",
            file.to_str().unwrap(),
        ],
        "",
    );
    assert!(run.status.success(), "{}", text(&run.stderr));
    let written = std::fs::read_to_string(&file).unwrap();
    for needle in [
        "positioning = [\"shoulder_pan_joint\", \"shoulder_lift_joint\", \"elbow_joint\"]",
        "[branch]",
        "CHECK",
        "[joints.wrist_1_joint]",
        "[device]",
    ] {
        assert!(written.contains(needle), "missing {needle}:\n{written}");
    }
    // It loads, and its kinematics are the URDF's: the UR5 stretched along x at q = 0.
    let run = limen(
        &[
            "fk",
            "--arm",
            file.to_str().unwrap(),
            "--convention",
            "urdf",
        ],
        "0,0,0\n",
    );
    assert!(run.status.success(), "{}", text(&run.stderr));
    let p = first_row(&text(&run.stdout));
    for (a, b) in p.iter().zip([0.81725, 0.10915 - 0.093, 0.089159]) {
        assert!((a - b).abs() < 1e-9, "{p:?}");
    }
    // A bad arm file is refused with the field named.
    std::fs::write(&file, written.replace("elbow_joint\"]", "elbow\"]")).unwrap();
    let run = limen(&["info", "--arm", file.to_str().unwrap()], "");
    assert!(!run.status.success());
    let err = text(&run.stderr);
    assert!(
        err.contains("positioning") && err.contains("`elbow`"),
        "{err}"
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

/// The demo does not count a session as exercised when its limit was never active: the
/// UR5's +-360 degree pan limits are a turn round the base from where the sessions start,
/// and it says so; every other session's limit is felt.
#[test]
fn demo_names_the_sessions_that_never_felt_their_limit() {
    let dir = scratch("demo-ur5");
    let root = env!("CARGO_MANIFEST_DIR");
    let run = limen(
        &[
            "demo",
            "--arm",
            &format!("{root}/arms/ur5.toml"),
            "--spacing",
            "5mm",
            "--out",
            dir.to_str().unwrap(),
        ],
        "",
    );
    let out = text(&run.stdout);
    assert!(run.status.success(), "{out}{}", text(&run.stderr));
    let line = out
        .lines()
        .find(|l| l.starts_with("not felt, so not exercised: "))
        .unwrap_or_else(|| panic!("no line of sessions not felt:\n{out}"));
    let named: Vec<&str> = line["not felt, so not exercised: ".len()..]
        .split("; ")
        .collect();
    assert_eq!(named.len(), 2, "{line}");
    for (entry, session) in named
        .iter()
        .zip(["shoulder_pan_joint:min", "shoulder_pan_joint:max"])
    {
        assert!(
            entry.starts_with(session) && entry.contains("a turn or more round the base"),
            "{line}"
        );
    }
}

#[test]
fn demo_runs_the_whole_pipeline_and_writes_its_files() {
    let dir = scratch("demo");
    let run = limen(
        &["demo", "--spacing", "5mm", "--out", dir.to_str().unwrap()],
        "",
    );
    let out = text(&run.stdout);
    assert!(run.status.success(), "{out}{}", text(&run.stderr));
    for needle in [
        "session",
        "A1max",
        "workspace",
        "felt surface within",
        "robot command within every limit in every session: yes",
        "every session felt the limit it is named after",
    ] {
        assert!(out.contains(needle), "missing `{needle}`:\n{out}");
    }
    // Both renderers for every reachable surface.
    let rows = out
        .lines()
        .filter(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            w.len() > 2
                && limen::arm::SurfaceTable::youbot().find(w[0]).is_some()
                && (w[1] == "cloud" || w[1] == "exact")
        })
        .count();
    assert_eq!(rows, 14, "{out}");
    assert!(dir.join("youbot-joint-limits.ply").exists());
    let logs = std::fs::read_dir(&dir)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with("ticks-")
        })
        .count();
    assert_eq!(logs, 14);
    let log = std::fs::read_to_string(dir.join("ticks-A2max-cloud.csv")).unwrap();
    let header = limen::simulation::tick_columns(&limen::arm::LoadedArm::youbot().arm);
    assert!(log.starts_with(&header), "{}", &log[..200]);
    // The youBot's log names the command by URDF joint and keeps the paper's angles.
    for column in [
        "q_arm_joint_1",
        "q_arm_joint_5",
        "theta1",
        "theta4",
        "dq_arm_joint_3",
        "dtheta2",
    ] {
        assert!(
            header.split(',').any(|c| c == column),
            "{column} missing from {header}"
        );
    }
    assert!(log.lines().count() > 4000);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn simulate_replays_a_stylus_path() {
    let dir = scratch("simulate");
    let input = dir.join("hip.csv");
    let output = dir.join("ticks.csv");
    // Straight out of the device workspace along robot +x (device -z), 1 ms per sample.
    let mut csv = String::from("t,x,y,z\n");
    for k in 0..1500 {
        csv.push_str(&format!(
            "{},0,0,{}\n",
            k as f64 * 1e-3,
            -0.05 * k as f64 / 1500.0
        ));
    }
    csv.push_str("1.5,nan,0,0\n");
    std::fs::write(&input, csv).unwrap();
    for renderer in ["cloud", "exact"] {
        let run = limen(
            &[
                "simulate",
                "--input",
                input.to_str().unwrap(),
                "--output",
                output.to_str().unwrap(),
                "--renderer",
                renderer,
                "--spacing",
                "5mm",
            ],
            "",
        );
        assert!(run.status.success(), "{}", text(&run.stderr));
        let log = std::fs::read_to_string(&output).unwrap();
        let rows: Vec<&str> = log.lines().collect();
        assert_eq!(rows.len(), 1502);
        let header: Vec<&str> = rows[0].split(',').collect();
        let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
        let last: Vec<&str> = rows[1500].split(',').collect();
        // Straight out at shoulder height: the stretched arm, at the A2max edge.
        assert!(
            last[col("active")].contains("workspace"),
            "{renderer}: {}",
            rows[1500]
        );
        assert!(
            last[col("force_z")].parse::<f64>().unwrap() > 0.1,
            "pushed back towards the operator"
        );
        let bad: Vec<&str> = rows[1501].split(',').collect();
        assert_eq!(bad[col("input_valid")], "0");
    }
    let run = limen(
        &[
            "simulate",
            "--input",
            input.to_str().unwrap(),
            "--output",
            output.to_str().unwrap(),
            "--stiffness",
            "5000",
        ],
        "",
    );
    assert!(!run.status.success());
    assert!(text(&run.stderr).contains("700"), "{}", text(&run.stderr));
    let run = limen(
        &[
            "simulate",
            "--input",
            "/nonexistent/hip.csv",
            "--output",
            output.to_str().unwrap(),
        ],
        "",
    );
    assert!(!run.status.success());
    assert!(text(&run.stderr).contains("cannot read"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bench_prints_every_renderer_side_by_side() {
    let run = limen(&["bench", "--ticks", "2000", "--spacing", "5mm"], "");
    let out = text(&run.stdout);
    assert!(run.status.success(), "{out}{}", text(&run.stderr));
    for row in [
        "baseline: IK only",
        "exact",
        "cloud, table",
        "cloud, tree",
        "cloud, kdtree",
    ] {
        assert!(out.contains(row), "missing {row}:\n{out}");
    }
    assert!(out.contains("p99.9 us"));
    // Then one gather through each neighbourhood, against the kd-tree's.
    let gathers = out
        .split_once("one gather")
        .map(|(_, rest)| rest)
        .unwrap_or_else(|| panic!("no gathers:\n{out}"));
    assert!(gathers.contains("kdtree / this"), "{out}");
    for row in ["table", "tree", "kdtree"] {
        assert!(
            gathers
                .lines()
                .any(|l| l.split_whitespace().next() == Some(row)),
            "no gather row {row}:\n{out}"
        );
    }
    // The kd-tree against itself, round by round and at p99: exactly once as fast.
    let kd = gathers
        .lines()
        .find(|l| l.split_whitespace().next() == Some("kdtree"))
        .unwrap_or_default();
    assert!(kd.trim_end().ends_with("1.00 / 1.00"), "{kd}");
}

/// `limen demo --arm arms/panda-7dof.toml --compare arms/panda.toml`: the joint-space
/// proxy's sessions, one tick log per session with every joint named by its URDF name,
/// every command within the limits (checked here against the URDF's ranges, read from
/// the logs), and the reach table against the three-joint arm file.
#[test]
fn demo_of_an_arm_positioned_by_all_joints() {
    let dir = scratch("demo-whole");
    let root = env!("CARGO_MANIFEST_DIR");
    let run = limen(
        &[
            "demo",
            "--arm",
            &format!("{root}/arms/panda-7dof.toml"),
            "--compare",
            &format!("{root}/arms/panda.toml"),
            "--out",
            dir.to_str().unwrap(),
        ],
        "",
    );
    let out = text(&run.stdout);
    assert!(run.status.success(), "{out}\n{}", text(&run.stderr));
    assert!(
        out.contains("reach +x") && out.contains("panda_joint4:min"),
        "{out}"
    );
    assert!(
        out.contains("three joints") && out.contains("gained"),
        "{out}"
    );
    // The reach behind the base (-x): the three-joint arm file's elbow stops it, all
    // joints do not.
    let gained: f64 = out
        .lines()
        .find(|l| l.starts_with("-x "))
        .and_then(|l| l.split_whitespace().last())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no -x row: {out}"));
    assert!(gained > 100.0, "{out}");
    // The URDF's ranges, read here.
    let urdf = urdf_rs::read_file(format!("{root}/arms/urdf/panda.urdf")).unwrap();
    let range = |name: &str| {
        let j = urdf.joints.iter().find(|j| j.name == name).unwrap();
        (j.limit.lower, j.limit.upper)
    };
    let log = std::fs::read_to_string(dir.join("ticks-panda-7dof-reach-plus-x.csv")).unwrap();
    let mut lines = log.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let joints: Vec<(usize, (f64, f64))> = (1..=7)
        .map(|k| {
            let name = format!("panda_joint{k}");
            let at = header
                .iter()
                .position(|c| *c == format!("q_{name}"))
                .unwrap_or_else(|| panic!("no q_{name} in {header:?}"));
            (at, range(&name))
        })
        .collect();
    let (mut rows, mut contact) = (0, 0);
    let state = header.iter().position(|c| *c == "state").unwrap();
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        for (at, (lo, hi)) in &joints {
            let q: f64 = cells[*at].parse().unwrap();
            assert!(q >= lo - 1e-9 && q <= hi + 1e-9, "{line}");
        }
        contact += usize::from(cells[state] == "contact");
        rows += 1;
    }
    assert!(
        rows > 5000 && contact > 1000,
        "{rows} rows, {contact} in contact"
    );
    // Each session named after a joint limit says whether it reached it: `yes` exactly
    // when its tick log's `active` column names the limit on some tick; those that did
    // not are listed as not exercised.
    let not_reached = out
        .lines()
        .find(|l| l.starts_with("not reached, so not exercised: "))
        .unwrap_or("");
    let mut sessions = 0;
    for k in 1..=7 {
        for side in ["min", "max"] {
            let limit = format!("panda_joint{k}:{side}");
            let Some(row) = out.lines().find(|l| l.starts_with(&format!("{limit} "))) else {
                continue;
            };
            sessions += 1;
            let reached = row.split_whitespace().nth(7).unwrap_or("");
            let log = std::fs::read_to_string(
                dir.join(format!("ticks-panda-7dof-panda_joint{k}-{side}.csv")),
            )
            .unwrap();
            let mut lines = log.lines();
            let header: Vec<&str> = lines.next().unwrap().split(',').collect();
            let active = header.iter().position(|c| *c == "active").unwrap();
            let felt = lines.any(|l| {
                l.split(',')
                    .nth(active)
                    .is_some_and(|a| a.split('+').any(|x| x == limit))
            });
            assert_eq!(reached, if felt { "yes" } else { "no" }, "{row}");
            assert_eq!(not_reached.contains(&limit), !felt, "{not_reached}");
            // Each one not reached says why, from what did hold the proxy back.
            let why = out.lines().find(|l| l.starts_with(&format!("  {limit}: ")));
            assert_eq!(why.is_some(), !felt, "{out}");
            if let Some(why) = why {
                let contact: f64 = row
                    .split_whitespace()
                    .nth(2)
                    .unwrap()
                    .trim_end_matches('%')
                    .parse()
                    .unwrap();
                assert_eq!(
                    why.contains("never held back"),
                    contact == 0.0,
                    "{why}\n{row}"
                );
            }
        }
    }
    assert!(sessions >= 10, "{out}");
    assert!(
        out.contains("panda_joint4:max") && !not_reached.contains("panda_joint4:max"),
        "{out}"
    );
}

/// `limen bench --arm` on a whole arm: the tick's median, p99.9 and worst, with the
/// baseline in the same run.
#[test]
fn bench_of_an_arm_positioned_by_all_joints() {
    let root = env!("CARGO_MANIFEST_DIR");
    let run = limen(
        &[
            "bench",
            "--arm",
            &format!("{root}/arms/ur5-6dof.toml"),
            "--ticks",
            "2000",
        ],
        "",
    );
    let out = text(&run.stdout);
    assert!(run.status.success(), "{out}\n{}", text(&run.stderr));
    assert!(out.contains("6 joints"), "{out}");
    for row in [
        "baseline: pose and Jacobian once",
        "tick: joint-space proxy",
    ] {
        let cells: Vec<f64> = out
            .lines()
            .find(|l| l.starts_with(row))
            .unwrap_or_else(|| panic!("no {row}: {out}"))[row.len()..]
            .split_whitespace()
            .map(|v| v.parse().unwrap())
            .collect();
        assert_eq!(cells.len(), 6, "{out}");
        assert!(
            cells[0] > 0.0 && cells[0] <= cells[2] && cells[2] <= cells[3],
            "{out}"
        );
    }
}

/// A three-joint command given a whole-arm file says what takes it; `--compare` without a
/// whole arm, or with another robot's arm file, is refused before anything is written;
/// `limen info` describes a whole arm: its joints in chain order with their ranges.
#[test]
fn whole_arm_files_are_refused_where_they_do_not_fit() {
    let root = env!("CARGO_MANIFEST_DIR");
    let whole = format!("{root}/arms/panda-7dof.toml");
    let run = limen(
        &[
            "sample",
            "--arm",
            &whole,
            "--spacing",
            "10mm",
            "--out",
            "/dev/null",
        ],
        "",
    );
    let err = text(&run.stderr);
    assert!(!run.status.success());
    assert!(
        err.contains("positioning") && err.contains("limen demo") && err.contains("info"),
        "{err}"
    );
    let run = limen(
        &["demo", "--compare", &format!("{root}/arms/panda.toml")],
        "",
    );
    assert!(!run.status.success());
    assert!(text(&run.stderr).contains("--compare"));
    let dir = scratch("compare-other");
    let run = limen(
        &[
            "demo",
            "--arm",
            &whole,
            "--compare",
            &format!("{root}/arms/ur5.toml"),
            "--out",
            dir.to_str().unwrap(),
        ],
        "",
    );
    let err = text(&run.stderr);
    assert!(!run.status.success());
    assert!(err.contains("same robot"), "{err}");
    assert!(
        std::fs::read_dir(&dir).map_or(true, |d| d.count() == 0),
        "nothing written"
    );
    let run = limen(&["info", "--arm", &whole], "");
    let out = text(&run.stdout);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let urdf = urdf_rs::read_file(format!("{root}/arms/urdf/panda.urdf")).unwrap();
    for k in 1..=7 {
        let name = format!("panda_joint{k}");
        let j = urdf.joints.iter().find(|j| j.name == name).unwrap();
        let row = out
            .lines()
            .find(|l| l.split_whitespace().nth(1) == Some(name.as_str()))
            .unwrap_or_else(|| panic!("no row for {name}: {out}"));
        let cells: Vec<f64> = row
            .split_whitespace()
            .skip(2)
            .take(2)
            .map(|v| v.parse().unwrap())
            .collect();
        assert!(
            (cells[0] - j.limit.lower.to_degrees()).abs() < 1e-3,
            "{row}"
        );
        assert!(
            (cells[1] - j.limit.upper.to_degrees()).abs() < 1e-3,
            "{row}"
        );
    }
    assert!(out.contains("held within 1.00 degrees"), "{out}");
}

/// `limen simulate --arm arms/ur5-6dof.toml`: a stylus path through the whole-arm tick,
/// the log's joint columns every moving joint of the chain by URDF name, and a push past
/// the reach held back with the force pointing back.
#[test]
fn simulate_an_arm_positioned_by_all_joints() {
    let dir = scratch("simulate-whole");
    let root = env!("CARGO_MANIFEST_DIR");
    let input = dir.join("stylus.csv");
    let mut csv = String::from("t,x,y,z\n");
    // Rest, then out along the device's -z (the robot's +x) by 12 cm of stylus: 72 cm of
    // robot motion at the file's scale of 6, past the reach.
    for k in 0..4000 {
        let z = if k < 1000 {
            0.0
        } else {
            -0.12 * f64::from(k - 1000) / 3000.0
        };
        csv.push_str(&format!("{},0,0,{z}\n", f64::from(k) * 1e-3));
    }
    std::fs::write(&input, csv).unwrap();
    let output = dir.join("ticks.csv");
    let run = limen(
        &[
            "simulate",
            "--arm",
            &format!("{root}/arms/ur5-6dof.toml"),
            "--input",
            input.to_str().unwrap(),
            "--output",
            output.to_str().unwrap(),
        ],
        "",
    );
    let out = text(&run.stdout);
    assert!(run.status.success(), "{out}\n{}", text(&run.stderr));
    assert!(
        out.contains("every command within every joint's range: yes"),
        "{out}"
    );
    let log = std::fs::read_to_string(&output).unwrap();
    let mut lines = log.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for j in [
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    ] {
        assert!(header.contains(&format!("q_{j}").as_str()), "{header:?}");
        assert!(header.contains(&format!("dq_{j}").as_str()), "{header:?}");
    }
    let at = |name: &str| header.iter().position(|c| *c == name).unwrap();
    let (state, fz) = (at("state"), at("force_z"));
    let last: Vec<&str> = log.lines().last().unwrap().split(',').collect();
    assert_eq!(last[state], "contact");
    let force_z: f64 = last[fz].parse().unwrap();
    assert!(
        force_z > 1.0,
        "the force pushes the stylus back: {force_z} N"
    );
}

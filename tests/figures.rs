//! The paper's figures: every PNG decodes at the expected size, shows the surfaces it is
//! about in their colours (and not the others), and the set is the same bytes every time.
#![cfg(feature = "figures")]

mod common;
use common::scratch;

use std::collections::HashMap;
use std::path::Path;

use limen::arm::{LevelledArm, Surface};
use limen::figures::{paper_figures, surface_colour, FIGURE_SIZE};
use limen::sampling::sample_boundary;

/// Pixel counts by colour.
fn colours(path: &Path) -> (u32, u32, HashMap<[u8; 3], usize>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let mut counts = HashMap::new();
    for px in buf[..info.buffer_size()].chunks(3) {
        *counts.entry([px[0], px[1], px[2]]).or_insert(0) += 1;
    }
    (info.width, info.height, counts)
}

fn count(counts: &HashMap<[u8; 3], usize>, s: Surface) -> usize {
    let c = surface_colour(s);
    counts.get(&[c.0, c.1, c.2]).copied().unwrap_or(0)
}

#[test]
fn figures_show_their_surfaces_and_are_deterministic() {
    let arm = LevelledArm::youbot();
    let cloud = sample_boundary(&arm, 0.008).unwrap();
    let (a, b) = (scratch("a"), scratch("b"));
    let first = paper_figures(&arm, &cloud, &a).unwrap();
    let second = paper_figures(&arm, &cloud, &b).unwrap();
    assert_eq!(first.files.len(), 18);
    for (x, y) in first.files.iter().zip(&second.files) {
        assert_eq!(
            std::fs::read(x).unwrap(),
            std::fs::read(y).unwrap(),
            "{} differs between runs",
            x.display()
        );
    }
    let expect: [(&str, &[Surface], &[Surface]); 9] = [
        (
            "fig08-a1-limit",
            &[Surface::A1Min, Surface::A1Max],
            &[Surface::A2Max, Surface::Workspace],
        ),
        (
            "fig09-a2-limit",
            &[Surface::A2Min, Surface::A2Max],
            &[Surface::A1Min, Surface::Workspace],
        ),
        (
            "fig10-a3-limit",
            &[Surface::A3Max],
            &[Surface::A2Max, Surface::A1Min],
        ),
        (
            "fig11-a4-limit",
            &[Surface::A4Min],
            &[Surface::A2Max, Surface::Workspace],
        ),
        (
            "fig12-workspace-limit",
            &[Surface::Workspace],
            &[Surface::A2Max, Surface::A1Min],
        ),
        (
            "fig13-union",
            &[
                Surface::A1Min,
                Surface::A1Max,
                Surface::A2Min,
                Surface::A2Max,
                Surface::A3Max,
                Surface::A4Min,
                Surface::Workspace,
            ],
            &[],
        ),
        (
            "fig14-local-a1max-a2min",
            &[Surface::A1Max, Surface::A2Min],
            &[Surface::Workspace, Surface::A4Min],
        ),
        (
            "fig15-local-a4min",
            &[Surface::A4Min],
            &[Surface::A1Min, Surface::A1Max],
        ),
        (
            "fig16-local-a1min-a2min-a3max",
            &[Surface::A1Min, Surface::A2Min, Surface::A3Max],
            &[Surface::Workspace],
        ),
    ];
    for (stem, shown, absent) in expect {
        let (w, h, counts) = colours(&a.join(format!("{stem}.png")));
        assert_eq!((w, h), FIGURE_SIZE, "{stem}");
        let white = counts.get(&[255, 255, 255]).copied().unwrap_or(0);
        assert!(white < (w * h) as usize * 95 / 100, "{stem} is blank");
        for s in shown {
            // More than the legend's marker: the surface itself is drawn.
            assert!(
                count(&counts, *s) > 150,
                "{stem}: {s} has {} pixels",
                count(&counts, *s)
            );
        }
        for s in absent {
            assert_eq!(count(&counts, *s), 0, "{stem}: {s} should not be drawn");
        }
        let svg = std::fs::read_to_string(a.join(format!("{stem}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("</svg>"),
            "{stem}.svg"
        );
    }
    std::fs::remove_dir_all(&a).unwrap();
    std::fs::remove_dir_all(&b).unwrap();
}

#[test]
fn session_plots_are_drawn_from_a_tick_log() {
    use limen::figures::{read_ticks_csv, session_plots};
    let dir = scratch("session");
    let log = dir.join("ticks.csv");
    let header = limen::simulation::tick_columns(&limen::arm::LevelledArm::youbot());
    let mut csv = header.clone();
    csv.push('\n');
    let names: Vec<&str> = header.split(',').collect();
    let at = |n: &str| names.iter().position(|c| *c == n).unwrap();
    for k in 0..500 {
        let mut row = vec!["0".to_string(); names.len()];
        row[at("t_s")] = format!("{}", k as f64 * 1e-3);
        row[at("force_x")] = format!("{}", (k as f64 / 100.0).sin().abs());
        row[at("active")] = if k > 200 { "A2max".into() } else { "-".into() };
        row[at("penetration_m")] = format!("{}", k as f64 * 1e-5);
        row[at("hip_robot_x")] = format!("{}", 0.1 + k as f64 * 1e-4);
        row[at("proxy_robot_x")] = format!("{}", 0.1 + k as f64 * 5e-5);
        csv.push_str(&row.join(","));
        csv.push('\n');
    }
    std::fs::write(&log, csv).unwrap();
    let rows = read_ticks_csv(&log).unwrap();
    assert_eq!(rows.len(), 500);
    assert!(rows[300].active.iter().any(|a| a == "A2max"));
    let files = session_plots(&rows, &dir, "s").unwrap();
    assert_eq!(files.len(), 4);
    let (_, _, counts) = colours(&dir.join("s-forces.png"));
    assert!(
        count(&counts, Surface::A2Max) > 500,
        "the active-limit band is not drawn"
    );
    std::fs::write(&log, "a,b\n1,2\n").unwrap();
    assert!(read_ticks_csv(&log)
        .unwrap_err()
        .to_string()
        .contains("not a limen tick log"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A loaded arm's figures are its own: one per joint named after the URDF joint, its
/// surfaces drawn in their colours, the others absent.
#[test]
fn figures_of_a_loaded_arm_name_its_joints() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("arms/so101.toml");
    let arm = limen::arm::LoadedArm::from_file(&path).unwrap().arm;
    let cloud = sample_boundary(&arm, 0.006).unwrap();
    let dir = scratch("so101-figures");
    let set = paper_figures(&arm, &cloud, &dir).unwrap();
    let table = cloud.surface_table();
    let find = |label: &str| table.find(label).unwrap();
    for (stem, shown, absent) in [
        (
            "fig08-shoulder-pan-limit",
            vec!["shoulder_pan:min", "shoulder_pan:max"],
            vec!["elbow_flex:max", "workspace"],
        ),
        (
            "fig10-elbow-flex-limit",
            vec!["elbow_flex:max"],
            vec!["shoulder_pan:min"],
        ),
        (
            "fig11-wrist-flex-limit",
            vec!["wrist_flex:min"],
            vec!["shoulder_pan:max"],
        ),
        (
            "fig12-workspace-limit",
            vec!["workspace"],
            vec!["shoulder_pan:min"],
        ),
    ] {
        let png = dir.join(format!("{stem}.png"));
        assert!(
            set.files.contains(&png),
            "{stem} missing from {:?}",
            set.files
        );
        let (_, _, counts) = colours(&png);
        for s in shown {
            assert!(count(&counts, find(s)) > 150, "{stem}: {s} not drawn");
        }
        for s in absent {
            assert_eq!(
                count(&counts, find(s)),
                0,
                "{stem}: {s} should not be drawn"
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

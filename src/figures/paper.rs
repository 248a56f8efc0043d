//! The paper's Figs. 8 to 16: each joint's limit surface, the workspace limit, their union,
//! and three local retrievals, as 3D scatter plots coloured by surface, axes in millimetres
//! in the arm's frame.

use std::path::{Path, PathBuf};

use nalgebra::Point3;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::canvas::{cube_ranges_mm, surface_colour, write_figure};
use crate::arm::{actuated_from_columns, Actuated, ArmModel, Side, Surface, SurfaceKind};
use crate::retrieval::LocalRetrieval;
use crate::sampling::JointLimitCloud;
use crate::Result;

/// The files written, in figure order.
#[derive(Clone, Debug, PartialEq)]
pub struct FigureSet {
    /// Every PNG and SVG written.
    pub files: Vec<PathBuf>,
}

/// Points of one colour in a scatter.
struct Layer {
    label: String,
    colour: RGBColor,
    radius: i32,
    points: Vec<[f64; 3]>,
}

struct Scatter {
    title: String,
    layers: Vec<Layer>,
    /// Plotters' projection: yaw about the vertical, pitch, radians.
    view: (f64, f64),
    command: Option<Point3<f64>>,
}

/// Contact radius of the local-retrieval figures, metres: wide enough to see the patch.
const FIGURE_CONTACT_RADIUS_M: f64 = 0.04;
/// Most points drawn per layer in an SVG (they are one element each).
const SVG_POINTS: usize = 12_000;

/// Write Figs. 8 to 16 for `cloud` (sampled from `arm`) into `dir`, as `figNN-name.png`
/// and `.svg`.
pub fn paper_figures<A: ArmModel + ?Sized>(
    arm: &A,
    cloud: &JointLimitCloud,
    dir: &Path,
) -> Result<FigureSet> {
    let table = cloud.surface_table();
    let of = |surfaces: &[Surface]| -> Vec<Layer> {
        surfaces
            .iter()
            .filter(|s| cloud.count(**s) > 0)
            .map(|&s| Layer {
                label: table.label(s).to_string(),
                colour: surface_colour(s),
                radius: 1,
                points: (0..cloud.len())
                    .filter(|&i| cloud.surfaces()[i] == s)
                    .map(|i| cloud.positions()[i])
                    .collect(),
            })
            .collect()
    };
    let w = cloud.spacing_m() * 1e3;
    // One figure per limited joint (both its ends), one for the singular surfaces, and the
    // union: for the youBot, the paper's Figs. 8 to 13.
    let mut groups: Vec<(String, Vec<Surface>)> = Vec::new();
    let mut singular = Vec::new();
    for s in table.surfaces() {
        match table.entry(s).map(|e| &e.kind) {
            Some(SurfaceKind::Joint { .. }) => {
                let name = joint_label(table.label(s));
                match groups.iter_mut().find(|(n, _)| *n == name) {
                    Some((_, members)) => members.push(s),
                    None => groups.push((name, vec![s])),
                }
            }
            _ => singular.push(s),
        }
    }
    let unreached = |members: &[Surface]| {
        let never: Vec<&str> = members
            .iter()
            .filter(|s| cloud.count(**s) == 0)
            .map(|s| table.label(*s))
            .collect();
        if never.is_empty() {
            format!(" (w = {w} mm)")
        } else {
            format!(" ({} never reached by the IK)", never.join(", "))
        }
    };
    let mut figures = Vec::new();
    let mut number = 8;
    for (name, members) in &groups {
        figures.push((
            format!("fig{number:02}-{}-limit", stem_word(name)),
            format!(
                "Fig. {number}: joint {name} limit surfaces{}",
                unreached(members)
            ),
            of(members),
            (0.6, 0.3),
        ));
        number += 1;
    }
    if !singular.is_empty() {
        figures.push((
            format!("fig{number:02}-workspace-limit"),
            format!("Fig. {number}: workspace limit (arm stretched, w = {w} mm)"),
            of(&singular),
            (0.6, 0.4),
        ));
        number += 1;
    }
    let all: Vec<Surface> = table.surfaces().collect();
    figures.push((
        format!("fig{number:02}-union"),
        format!("Fig. {number}: union of the joint-limit surfaces and the workspace limit"),
        of(&all),
        (0.6, 0.3),
    ));
    number += 1;
    let mut figures = figures
        .into_iter()
        .map(|(stem, title, layers, view)| {
            (
                stem,
                Scatter {
                    title,
                    layers,
                    view,
                    command: None,
                },
            )
        })
        .collect::<Vec<_>>();
    // Local retrievals at commands beyond two limits, one (coupled) limit, and three: for
    // the youBot, the paper's Figs. 14 to 16.
    let labels = |wanted: &[&str]| -> Option<Vec<Surface>> {
        wanted.iter().map(|l| table.find(l)).collect()
    };
    // The youBot's: the paper's commands (paper angles, degrees).
    let youbot_local = [
        (labels(&["A1max", "A2min"]), [175.0, -70.0, 140.0]),
        (labels(&["A4min"]), [30.0, 80.0, 125.0]),
        (labels(&["A1min", "A2min", "A3max"]), [-172.0, -67.0, 152.0]),
    ];
    let paper: Vec<(Vec<Surface>, Actuated)> = youbot_local
        .iter()
        .filter_map(|(s, theta)| Some((s.clone()?, from_paper(arm, &theta.map(f64::to_radians))?)))
        .collect();
    let local: Vec<(Vec<Surface>, Actuated)> = if paper.len() == youbot_local.len() {
        paper
    } else {
        let joints: Vec<&Vec<Surface>> = groups.iter().map(|(_, m)| m).collect();
        let first = |k: usize| joints.get(k).and_then(|m| m.first().copied());
        let last = joints.len().saturating_sub(1);
        [
            vec![first(0), first(1)],
            vec![first(last)],
            vec![first(0), first(1), first(2)],
        ]
        .into_iter()
        .map(|v| v.into_iter().flatten().collect::<Vec<_>>())
        .filter(|v| !v.is_empty())
        .map(|v| {
            let q = beyond_limits(arm, &v);
            (v, q)
        })
        .collect()
    };
    let local: Vec<(String, String, Actuated, (f64, f64))> = local
        .iter()
        .enumerate()
        .map(|(k, (beyond, q))| {
            let n = number + k;
            let names: Vec<&str> = beyond.iter().map(|s| table.label(*s)).collect();
            let stem: Vec<String> = names.iter().map(|l| stem_word(l)).collect();
            (
                format!("fig{n:02}-local-{}", stem.join("-")),
                format!(
                    "Fig. {n}: local cloud, command beyond {}",
                    names.join(" and ")
                ),
                *q,
                (2.4, 0.3),
            )
        })
        .collect();
    let retrieval = LocalRetrieval::new(arm, cloud, FIGURE_CONTACT_RADIUS_M)?;
    for (stem, title, q, view) in local {
        let command = arm.forward(&q);
        let found = retrieval.at_position(&command)?;
        let mut layers = vec![Layer {
            label: "whole cloud".to_string(),
            colour: RGBColor(215, 215, 215),
            radius: 0,
            points: cloud
                .positions()
                .iter()
                .step_by(cloud.len().div_ceil(25_000).max(1))
                .copied()
                .collect(),
        }];
        for w in found.windows() {
            let face = &cloud.faces()[w.face];
            let (j_lo, j_hi) = w.cells[1];
            let points: Vec<[f64; 3]> = (w.cells[0].0..=w.cells[0].1)
                .flat_map(|i| face.row_range(i, j_lo, j_hi))
                .map(|i| cloud.positions()[i])
                .filter(|p| (Point3::from(*p) - w.clamped_point).norm() <= FIGURE_CONTACT_RADIUS_M)
                .collect();
            layers.push(Layer {
                label: format!("local {}", table.label(w.surface)),
                colour: surface_colour(w.surface),
                radius: 2,
                points,
            });
        }
        figures.push((
            stem,
            Scatter {
                title,
                layers,
                view,
                command: Some(command),
            },
        ));
    }
    let mut files = Vec::new();
    for (stem, scatter) in &figures {
        files.extend(write_figure(
            dir,
            stem,
            &|root| draw(root, scatter, false),
            &|root| draw(root, scatter, true),
        )?);
    }
    Ok(FigureSet { files })
}

/// The joint part of a surface label: `A1` of `A1min`, `elbow_joint` of `elbow_joint:max`.
fn joint_label(label: &str) -> String {
    let l = label
        .strip_suffix("min")
        .or_else(|| label.strip_suffix("max"))
        .unwrap_or(label);
    l.strip_suffix(':').unwrap_or(l).to_string()
}

/// A label as a word of a file name: lower case, other characters as `-`.
fn stem_word(label: &str) -> String {
    label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect()
}

/// The configuration at paper angles `theta` (the arm's `theta1..theta3` columns), if the
/// arm has them.
fn from_paper<A: ArmModel + ?Sized>(arm: &A, theta: &Actuated) -> Option<Actuated> {
    let p = arm.paper_columns();
    (p.len() >= 3).then(|| actuated_from_columns([&p[0], &p[1], &p[2]], theta))?
}

/// A configuration 5 degrees beyond each of `surfaces` (joint limits), starting from the
/// arm's home: a command where the local cloud shows those surfaces meeting.
fn beyond_limits<A: ArmModel + ?Sized>(arm: &A, surfaces: &[Surface]) -> Actuated {
    let beyond = 5f64.to_radians();
    let mut q = arm.home();
    for _ in 0..50 {
        for limit in arm
            .limits()
            .iter()
            .filter(|l| surfaces.contains(&l.surface))
        {
            let a = arm.joint_affine(limit.joint);
            let norm_sq: f64 = a.coefficients.iter().map(|c| c * c).sum();
            if norm_sq == 0.0 {
                continue;
            }
            // slack = -beyond: move along the joint value's gradient.
            let change = -beyond - arm.slack(limit, &q);
            let sign = match limit.side {
                Side::Min => 1.0,
                Side::Max => -1.0,
            };
            for (x, c) in q.iter_mut().zip(a.coefficients) {
                *x += sign * change * c / norm_sq;
            }
        }
    }
    q
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: &Scatter,
    svg: bool,
) -> std::result::Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    // Plotters' 3D frame has y up: draw (x, z, y) of the arm's frame.
    let [xr, yr_arm, zr_arm] =
        cube_ranges_mm(s.layers.iter().flat_map(|l| l.points.iter().copied()));
    let (yr, zr) = (zr_arm, yr_arm);
    let mut chart = ChartBuilder::on(root)
        .caption(&s.title, ("sans-serif", 22))
        .margin(12)
        .build_cartesian_3d(xr, yr, zr)
        .map_err(e)?;
    chart.with_projection(|mut pb| {
        pb.yaw = s.view.0;
        pb.pitch = s.view.1;
        pb.scale = 0.85;
        pb.into_matrix()
    });
    chart
        .configure_axes()
        .light_grid_style(RGBColor(235, 235, 235))
        .max_light_lines(4)
        .label_style(("sans-serif", 13))
        .x_formatter(&|x| format!("x {x:.0}"))
        .y_formatter(&|z| format!("z {z:.0}"))
        .z_formatter(&|y| format!("y {y:.0}"))
        .draw()
        .map_err(e)?;
    for layer in &s.layers {
        let stride = if svg {
            layer.points.len().div_ceil(SVG_POINTS).max(1)
        } else {
            1
        };
        let colour = layer.colour;
        let radius = layer.radius;
        let series = layer.points.iter().step_by(stride).map(move |p| {
            Circle::new(
                (p[0] * 1e3, p[2] * 1e3, p[1] * 1e3),
                radius.max(1) as u32,
                colour.filled(),
            )
        });
        chart
            .draw_series(series)
            .map_err(e)?
            .label(layer.label.clone())
            .legend(move |(x, y)| Circle::new((x, y), 5, colour.filled()));
    }
    if let Some(c) = s.command {
        chart
            .draw_series(std::iter::once(Cross::new(
                (c.x * 1e3, c.z * 1e3, c.y * 1e3),
                8,
                BLACK.stroke_width(3),
            )))
            .map_err(e)?
            .label("command")
            .legend(|(x, y)| Cross::new((x, y), 5, BLACK.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(e)?;
    root.draw(&Text::new(
        "millimetres, arm_link_0 frame (z up)",
        (12, FIGURE_SIZE_Y - 24),
        ("sans-serif", 14),
    ))
    .map_err(e)?;
    Ok(())
}

const FIGURE_SIZE_Y: i32 = super::canvas::FIGURE_SIZE.1 as i32;

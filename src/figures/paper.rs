//! The paper's Figs. 8 to 16: each joint's limit surface, the workspace limit, their union,
//! and three local retrievals, as 3D scatter plots coloured by surface, axes in millimetres
//! in the arm's frame.

use std::path::{Path, PathBuf};

use nalgebra::Point3;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::canvas::{cube_ranges_mm, surface_colour, write_figure};
use crate::arm::{ArmModel, Surface};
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
    let of = |surfaces: &[Surface]| -> Vec<Layer> {
        surfaces
            .iter()
            .filter(|s| cloud.count(**s) > 0)
            .map(|&s| Layer {
                label: s.name().to_string(),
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
    let mut figures = vec![
        (
            "fig08-a1-limit",
            format!("Fig. 8: joint A1 limit surfaces (w = {w} mm)"),
            of(&[Surface::A1Min, Surface::A1Max]),
            (2.2, 0.25),
        ),
        (
            "fig09-a2-limit",
            format!("Fig. 9: joint A2 limit surfaces (w = {w} mm)"),
            of(&[Surface::A2Min, Surface::A2Max]),
            (0.6, 0.3),
        ),
        (
            "fig10-a3-limit",
            "Fig. 10: joint A3 limit surface (A3min is never reached by the IK)".to_string(),
            of(&[Surface::A3Min, Surface::A3Max]),
            (0.6, 0.3),
        ),
        (
            "fig11-a4-limit",
            "Fig. 11: joint A4 limit surface (A4max is never reached by the IK)".to_string(),
            of(&[Surface::A4Min, Surface::A4Max]),
            (0.6, 0.15),
        ),
        (
            "fig12-workspace-limit",
            format!("Fig. 12: workspace limit (arm stretched, w = {w} mm)"),
            of(&[Surface::Workspace]),
            (0.6, 0.4),
        ),
        (
            "fig13-union",
            "Fig. 13: union of the joint-limit surfaces and the workspace limit".to_string(),
            of(&Surface::ALL),
            (0.6, 0.3),
        ),
    ]
    .into_iter()
    .map(|(stem, title, layers, view)| {
        (
            stem.to_string(),
            Scatter {
                title,
                layers,
                view,
                command: None,
            },
        )
    })
    .collect::<Vec<_>>();
    let d = f64::to_radians;
    let local = [
        (
            "fig14-local-a1-a2",
            "Fig. 14: local cloud, command beyond A1 and A2",
            [d(175.0), d(-70.0), d(140.0)],
            (2.4, 0.3),
        ),
        (
            "fig15-local-a4",
            "Fig. 15: local cloud, command beyond A4",
            [d(30.0), d(80.0), d(125.0)],
            (0.6, 0.3),
        ),
        (
            "fig16-local-a1-a2-a3",
            "Fig. 16: local cloud, command at the A1, A2 and A3 inner limits",
            [d(-172.0), d(-67.0), d(152.0)],
            (2.4, 0.3),
        ),
    ];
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
                label: format!("local {}", w.surface),
                colour: surface_colour(w.surface),
                radius: 2,
                points,
            });
        }
        figures.push((
            stem.to_string(),
            Scatter {
                title: title.to_string(),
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

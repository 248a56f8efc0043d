//! Plots of one session's tick log: force, penetration and active limits against time, and
//! the HIP and proxy paths in 3D.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::canvas::{cube_ranges_mm, surface_colour, write_figure};
use crate::arm::{Surface, SurfaceTable};
use crate::{Error, Result};

/// The columns of a tick log the plots use.
#[derive(Clone, Debug, PartialEq)]
pub struct TickRow {
    /// Seconds.
    pub t_s: f64,
    /// Force magnitude, newtons.
    pub force_n: f64,
    /// HIP depth beyond the proxy, metres.
    pub penetration_m: f64,
    /// Labels of the surfaces in contact (`A1max`, `elbow_joint:min`).
    pub active: Vec<String>,
    /// HIP, robot frame, metres.
    pub hip_in_robot: [f64; 3],
    /// Proxy, robot frame, metres.
    pub proxy_in_robot: [f64; 3],
}

/// A time series to draw: axis name, value of a row, colour.
type Trace = (&'static str, fn(&TickRow) -> f64, RGBColor);

/// Read a tick log written by `limen simulate` or `limen demo`.
pub fn read_ticks_csv(path: &Path) -> Result<Vec<TickRow>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let table = crate::io::CsvTable::parse(&text);
    if table.header().is_none() && table.rows().is_empty() {
        return Err(Error::format(path, "empty file"));
    }
    let col = |n: &str| {
        table.column(&[n]).ok_or_else(|| {
            Error::format(
                path,
                format!("no `{n}` column: not a limen tick log (see docs/CLI.md)"),
            )
        })
    };
    let c = [
        col("t_s")?,
        col("force_x")?,
        col("force_y")?,
        col("force_z")?,
        col("penetration_m")?,
        col("active")?,
        col("hip_robot_x")?,
        col("hip_robot_y")?,
        col("hip_robot_z")?,
        col("proxy_robot_x")?,
        col("proxy_robot_y")?,
        col("proxy_robot_z")?,
    ];
    let mut rows = Vec::new();
    for (r, (_, cells)) in table.rows().iter().enumerate() {
        let num = |k: usize| table.number(r, c[k]).map_err(|e| Error::format(path, e));
        let f = [num(1)?, num(2)?, num(3)?];
        let active = cells.get(c[5]).copied().unwrap_or("-");
        rows.push(TickRow {
            t_s: num(0)?,
            force_n: (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt(),
            penetration_m: num(4)?,
            active: active
                .split('+')
                .filter(|l| !l.is_empty() && *l != "-")
                .map(str::to_string)
                .collect(),
            hip_in_robot: [num(6)?, num(7)?, num(8)?],
            proxy_in_robot: [num(9)?, num(10)?, num(11)?],
        });
    }
    Ok(rows)
}

/// Write `STEM-forces.png/svg` and `STEM-paths.png/svg` into `dir`.
pub fn session_plots(rows: &[TickRow], dir: &Path, stem: &str) -> Result<Vec<PathBuf>> {
    let mut files = write_figure(
        dir,
        &format!("{stem}-forces"),
        &|r| forces(r, rows, stem),
        &|r| forces(r, rows, stem),
    )?;
    files.extend(write_figure(
        dir,
        &format!("{stem}-paths"),
        &|r| paths(r, rows, stem),
        &|r| paths(r, rows, stem),
    )?);
    Ok(files)
}

fn forces<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rows: &[TickRow],
    stem: &str,
) -> std::result::Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let root = root
        .titled(
            &format!("{stem}: force, penetration and active limits"),
            ("sans-serif", 22),
        )
        .map_err(e)?;
    let parts = root.split_evenly((3, 1));
    let t_end = rows.last().map_or(1.0, |r| r.t_s).max(1e-3);
    let series: [Trace; 2] = [
        ("|force| (N)", |r: &TickRow| r.force_n, RGBColor(60, 60, 60)),
        (
            "penetration (mm)",
            |r: &TickRow| r.penetration_m * 1e3,
            RGBColor(31, 119, 180),
        ),
    ];
    for (area, (name, value, colour)) in parts.iter().zip(series) {
        let top = rows.iter().map(&value).fold(0.0, f64::max).max(1e-6) * 1.1;
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, 0.0..top)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(name)
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(e)?;
        chart
            .draw_series(LineSeries::new(
                rows.iter().map(|r| (r.t_s, value(r))),
                colour.stroke_width(2),
            ))
            .map_err(e)?;
    }
    // Active limits: one band per surface that was ever in contact, lit while it is; the
    // youBot's keep the colours of the cloud figures.
    let mut bands: Vec<&str> = Vec::new();
    for r in rows {
        for a in &r.active {
            if !bands.contains(&a.as_str()) {
                bands.push(a);
            }
        }
    }
    let youbot = SurfaceTable::youbot();
    bands.sort_by_key(|l| youbot.find(l).map_or(usize::MAX, Surface::index));
    let band_count = bands.len().max(1);
    let mut chart = ChartBuilder::on(&parts[2])
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..t_end, -0.5..band_count as f64 - 0.5)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_labels(band_count)
        .y_label_formatter(&|y| {
            let k = y.round();
            if (y - k).abs() < 0.01 && k >= 0.0 {
                bands
                    .get(k as usize)
                    .map_or(String::new(), |l| l.to_string())
            } else {
                String::new()
            }
        })
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(e)?;
    for (k, label) in bands.iter().enumerate() {
        let y = k as f64;
        let code = youbot.find(label).map_or(k, Surface::index);
        let colour = surface_colour(
            Surface::from_code((code % Surface::MAX) as u8).unwrap_or(Surface::A1Min),
        );
        let dt = if rows.len() > 1 {
            rows[1].t_s - rows[0].t_s
        } else {
            1e-3
        };
        chart
            .draw_series(
                rows.iter()
                    .filter(|r| r.active.iter().any(|a| a == label))
                    .map(move |r| {
                        Rectangle::new([(r.t_s, y - 0.35), (r.t_s + dt, y + 0.35)], colour.filled())
                    }),
            )
            .map_err(e)?;
    }
    Ok(())
}

fn paths<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rows: &[TickRow],
    stem: &str,
) -> std::result::Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let [xr, yr, zr] = cube_ranges_mm(rows.iter().flat_map(|r| [r.hip_in_robot, r.proxy_in_robot]));
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("{stem}: HIP and proxy paths (mm, arm_link_0, z up)"),
            ("sans-serif", 22),
        )
        .margin(12)
        .build_cartesian_3d(xr, zr, yr)
        .map_err(e)?;
    chart.with_projection(|mut pb| {
        pb.yaw = 0.7;
        pb.pitch = 0.3;
        pb.scale = 0.85;
        pb.into_matrix()
    });
    chart
        .configure_axes()
        .label_style(("sans-serif", 13))
        .max_light_lines(4)
        .x_formatter(&|x| format!("x {x:.0}"))
        .y_formatter(&|z| format!("z {z:.0}"))
        .z_formatter(&|y| format!("y {y:.0}"))
        .draw()
        .map_err(e)?;
    for (name, colour, pick) in [
        ("HIP", RGBColor(214, 39, 40), 0usize),
        ("proxy", RGBColor(31, 119, 180), 1usize),
    ] {
        chart
            .draw_series(LineSeries::new(
                rows.iter().map(|r| {
                    let p = if pick == 0 {
                        r.hip_in_robot
                    } else {
                        r.proxy_in_robot
                    };
                    (p[0] * 1e3, p[2] * 1e3, p[1] * 1e3)
                }),
                colour.stroke_width(2),
            ))
            .map_err(e)?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(e)?;
    Ok(())
}

//! Drawing into memory and writing PNG and SVG files.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::backend::{BitMapBackend, SVGBackend};
use plotters::prelude::*;

use crate::arm::Surface;
use crate::io::write_atomically;
use crate::{Error, Result};

/// Width and height of every figure, pixels.
pub const FIGURE_SIZE: (u32, u32) = (960, 720);

/// The font every PNG is drawn with (DejaVu Sans, bundled: see assets/fonts/LICENSE).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// The colour of each surface code in every figure and in the live view (the youBot's
/// nine keep the colours of the paper's figures; codes past them take the next ones).
pub fn surface_colour(surface: Surface) -> RGBColor {
    const PALETTE: [RGBColor; Surface::MAX] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(140, 86, 75),
        RGBColor(148, 103, 189),
        RGBColor(227, 119, 194),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
        RGBColor(127, 127, 127),
        RGBColor(174, 199, 232),
        RGBColor(255, 187, 120),
        RGBColor(152, 223, 138),
        RGBColor(255, 152, 150),
        RGBColor(197, 176, 213),
        RGBColor(196, 156, 148),
    ];
    PALETTE[surface.index() % Surface::MAX]
}

/// Millimetre ranges covering `points` (metres), padded, with one span for all three
/// axes so that 3D shapes are not distorted.
pub fn cube_ranges_mm(points: impl Iterator<Item = [f64; 3]>) -> [std::ops::Range<f64>; 3] {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in points {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k] * 1e3);
            hi[k] = hi[k].max(p[k] * 1e3);
        }
    }
    let span = (0..3).map(|k| hi[k] - lo[k]).fold(1.0, f64::max) * 1.05;
    [0, 1, 2].map(|k| {
        let mid = if lo[k] <= hi[k] {
            0.5 * (lo[k] + hi[k])
        } else {
            0.0
        };
        (mid - span / 2.0)..(mid + span / 2.0)
    })
}

fn register_font() {
    static DONE: OnceLock<()> = OnceLock::new();
    DONE.get_or_init(|| {
        // A bundled, valid font: registration cannot fail.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Draws a figure on a bitmap.
pub type DrawPng<'a> = dyn Fn(&DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>) -> std::result::Result<(), String>
    + 'a;
/// Draws a figure as SVG.
pub type DrawSvg<'a> = dyn Fn(&DrawingArea<SVGBackend<'_>, plotters::coord::Shift>) -> std::result::Result<(), String>
    + 'a;

fn plot_error(what: &Path, e: impl std::fmt::Display) -> Error {
    Error::format(what, format!("drawing failed: {e}"))
}

/// Draw with `draw` into a PNG and an SVG beside each other: `stem.png`, `stem.svg` in
/// `dir`. `draw` is called once per backend; `svg` tells it which (so that it can thin
/// what would make the SVG huge).
pub fn write_figure(
    dir: &Path,
    stem: &str,
    draw: &DrawPng<'_>,
    draw_svg: &DrawSvg<'_>,
) -> Result<Vec<PathBuf>> {
    register_font();
    let (w, h) = FIGURE_SIZE;
    let png_path = dir.join(format!("{stem}.png"));
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw(&root).map_err(|e| plot_error(&png_path, e))?;
        root.present().map_err(|e| plot_error(&png_path, e))?;
    }
    write_atomically(&png_path, |out| {
        let mut encoder = png::Encoder::new(out, w, h);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(std::io::Error::other)?;
        writer
            .write_image_data(&rgb)
            .map_err(std::io::Error::other)?;
        writer.finish().map_err(std::io::Error::other)
    })?;
    let svg_path = dir.join(format!("{stem}.svg"));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        draw_svg(&root).map_err(|e| plot_error(&svg_path, e))?;
        root.present().map_err(|e| plot_error(&svg_path, e))?;
    }
    write_atomically(&svg_path, |out| out.write_all(svg.as_bytes()))?;
    Ok(vec![png_path, svg_path])
}

//! `limen figures` and `limen plot`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use limen::figures::{paper_figures, read_ticks_csv, session_plots};
use limen::sampling::{sample_boundary_with, SamplingOptions};

use super::{load_arm, parse_length, progress::ProgressLine};

#[derive(Args, Debug)]
pub struct FiguresArgs {
    /// Folder for the figures (created if missing).
    #[arg(long, short, value_name = "DIR")]
    out: PathBuf,
    /// Cloud spacing w: metres or with a unit.
    #[arg(long, value_parser = parse_length, default_value = "5mm", value_name = "W", allow_hyphen_values = true)]
    spacing: f64,
    /// Arm model file (TOML, as `limen info` prints); default: the built-in youBot.
    #[arg(long, value_name = "FILE")]
    arm: Option<PathBuf>,
}

pub fn run_figures(args: FiguresArgs) -> Result<()> {
    let loaded = load_arm(args.arm.as_ref())?;
    let arm = &loaded.arm;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let mut bar = ProgressLine::new("sampling");
    let cloud = sample_boundary_with(arm, &SamplingOptions::new(args.spacing), &mut |p| {
        bar.update(p.done, p.total)
    })?;
    bar.finish();
    let set = paper_figures(arm, &cloud, &args.out)?;
    for f in &set.files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// A tick log written by `limen simulate` or `limen demo`.
    ticks: PathBuf,
    /// Folder for the plots (created if missing).
    #[arg(long, short, value_name = "DIR")]
    out: PathBuf,
}

pub fn run_plot(args: PlotArgs) -> Result<()> {
    let rows = read_ticks_csv(&args.ticks)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let stem = args
        .ticks
        .file_stem()
        .map_or("session".to_string(), |s| s.to_string_lossy().into_owned());
    for f in session_plots(&rows, &args.out, &stem)? {
        println!("wrote {}", f.display());
    }
    Ok(())
}

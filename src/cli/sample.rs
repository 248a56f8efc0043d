//! `limen sample`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use limen::io::{write_cloud, CloudFormat, Encoding};
use limen::sampling::{refine_holes, sample_boundary_with, SamplingOptions};

use super::{load_arm, parse_length, progress::ProgressLine};

#[derive(Args, Debug)]
pub struct SampleArgs {
    /// Arm model file (TOML, as `limen info` prints); default: the built-in youBot.
    #[arg(long, value_name = "FILE")]
    arm: Option<PathBuf>,
    /// Cartesian spacing w between samples: metres (0.002) or with a unit (2mm).
    #[arg(long, short, value_parser = parse_length, value_name = "W", allow_hyphen_values = true)]
    spacing: f64,
    /// Write the cloud here; the extension chooses the format: .ply, .pcd or .csv.
    #[arg(long, short, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Write PLY or PCD as text instead of little-endian binary.
    #[arg(long)]
    ascii: bool,
    /// Probes per surface for the gap measurement (0: do not measure).
    #[arg(long, default_value_t = 20_000, value_name = "N")]
    gap_probes: usize,
}

pub fn run(args: SampleArgs) -> Result<()> {
    let loaded = load_arm(args.arm.as_ref())?;
    let arm = &loaded.arm;
    // Check the output name before the work, so a typo costs nothing.
    if let Some(out) = &args.out {
        CloudFormat::from_path(out)?;
        let dir = out.parent().filter(|d| !d.as_os_str().is_empty());
        if let Some(dir) = dir.filter(|d| !d.is_dir()) {
            anyhow::bail!(
                "{}: directory {} does not exist; create it or choose another --out",
                out.display(),
                dir.display()
            );
        }
    }
    let started = Instant::now();
    let mut bar = ProgressLine::new("sampling");
    let options = SamplingOptions::new(args.spacing);
    // With the gaps measured, the promise is kept: a surface with a hole wider than w is
    // sampled again on a finer grid, and a hole that remains is an error.
    let (cloud, gaps, rounds) = if args.gap_probes > 0 {
        let (cloud, gaps, rounds) = refine_holes(arm, &options, args.gap_probes, &mut |p| {
            bar.update_as(p.stage.name(), p.done, p.total)
        })?;
        (cloud, Some(gaps), rounds)
    } else {
        let cloud = sample_boundary_with(arm, &options, &mut |p| bar.update(p.done, p.total))?;
        (cloud, None, 0)
    };
    bar.finish();
    let sampled_in = started.elapsed();

    println!("{}", arm_line(&cloud));
    println!(
        "spacing w = {} mm: {} samples in {:.0} ms",
        cloud.spacing_m() * 1e3,
        cloud.len(),
        sampled_in.as_secs_f64() * 1e3
    );
    println!();
    let table = cloud.surface_table();
    let width = table
        .surfaces()
        .map(|s| table.label(s).len())
        .max()
        .unwrap_or(7)
        .max(7);
    println!(
        "{:<width$} {:>10} {:>16}",
        "surface", "samples", "largest gap (mm)"
    );
    for s in table.surfaces() {
        let gap = gaps
            .as_ref()
            .and_then(|g| g.surfaces.iter().find(|x| x.surface == s))
            .map_or("-".to_string(), |x| format!("{:.3}", x.largest_m * 1e3));
        println!(
            "{:<width$} {:>10} {:>16}",
            table.label(s),
            cloud.count(s),
            gap
        );
    }
    if let Some(g) = &gaps {
        println!(
            "\nlargest gap measured: {:.3} mm = {:.2} w ({} probes per surface, on faces and their edges)",
            g.largest_m() * 1e3,
            g.largest_m() / cloud.spacing_m(),
            args.gap_probes
        );
        if rounds > 0 {
            println!(
                "(after {rounds} finer grid{} where the first left a hole wider than w)",
                if rounds == 1 { "" } else { "s" }
            );
        }
    }
    if !cloud.unreachable().is_empty() {
        println!("\nnever reached by the IK branch, so not part of the boundary:");
        for u in cloud.unreachable() {
            println!("  {}: {}", table.label(u.surface), u.reason(table));
        }
    }
    if let Some(out) = &args.out {
        let encoding = if args.ascii {
            Encoding::Ascii
        } else {
            Encoding::Binary
        };
        write_cloud(out, &cloud, encoding)?;
        println!("\nwrote {} ({} points)", out.display(), cloud.len());
    }
    Ok(())
}

fn arm_line(cloud: &limen::sampling::JointLimitCloud) -> String {
    format!("arm: {} (positions in {})", cloud.arm_name(), cloud.frame())
}

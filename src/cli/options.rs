//! Options shared by the haptic commands (`simulate`, `demo`, `bench`, `serve`, `view`):
//! the arm, the cloud's spacing, the device, the spring and the renderer.

use std::path::PathBuf;

use anyhow::{anyhow, Result};
use clap::Args;
use limen::arm::{ArmModel, LoadedArm};
use limen::haptics::{DeviceMapping, DevicePreset, ProxyParams, RendererChoice, TickConfig};
use limen::sampling::{sample_boundary_with, JointLimitCloud, SamplingOptions};

use super::{parse_length, progress::ProgressLine};

/// `--device NAME`: one of [`DevicePreset::ALL`].
fn parse_device(name: &str) -> Result<DevicePreset> {
    DevicePreset::by_name(name).ok_or_else(|| {
        anyhow!(
            "`{name}` is not a device; choose one of {}",
            DevicePreset::ALL.map(|d| d.name).join(", ")
        )
    })
}

/// `--renderer NAME`: one of [`RendererChoice::ALL`].
pub fn parse_renderer(name: &str) -> Result<RendererChoice> {
    Ok(RendererChoice::from_name(name)?)
}

/// Options shared by the haptic commands.
#[derive(Args, Debug, Clone)]
pub struct HapticArgs {
    /// Arm file (TOML, docs/ARMS.md); default: the built-in youBot.
    #[arg(long, value_name = "FILE")]
    pub arm: Option<PathBuf>,
    /// Cloud spacing w for the cloud renderer: metres or with a unit.
    #[arg(long, value_parser = parse_length, default_value = "2mm", value_name = "W", allow_hyphen_values = true)]
    pub spacing: f64,
    /// Haptic device preset: omni (PHANToM Omni, 3.3 N, 700 N/m) or touch (Geomagic
    /// Touch, 3.3 N, 400 N/m).
    #[arg(long, value_parser = parse_device, default_value = "omni", value_name = "NAME")]
    device: DevicePreset,
    /// Spring stiffness, N/m of stylus motion (default: half the device's maximum).
    #[arg(long, value_name = "N_PER_M")]
    stiffness: Option<f64>,
    /// Robot metres per device metre (default: the arm file's `device.scale`; the
    /// youBot's 5 puts the Omni's workspace over its reachable region in front of it).
    #[arg(long, value_name = "S")]
    scale: Option<f64>,
    /// Friction coefficient of the cloud proxy (default 0.1; 0 turns it off).
    #[arg(long, value_name = "MU")]
    friction: Option<f64>,
}

impl HapticArgs {
    /// The tick's configuration, with `loaded`'s device mapping.
    pub fn config(&self, loaded: &LoadedArm) -> Result<TickConfig> {
        self.config_for(&loaded.device)
    }

    /// The tick's configuration, with an arm file's device mapping.
    pub fn config_for(&self, device: &limen::arm::DeviceDefaults) -> Result<TickConfig> {
        let mut c = TickConfig::for_arm(self.device.clone(), device)?;
        if let Some(k) = self.stiffness {
            c.stiffness_n_per_m = k;
        }
        if let Some(s) = self.scale {
            c.mapping = DeviceMapping {
                scale: s,
                ..c.mapping
            };
        }
        c.validate()?;
        Ok(c)
    }

    /// The cloud proxy's parameters (for a cloud at `--spacing`).
    pub fn proxy_params(&self) -> ProxyParams {
        let mut p = ProxyParams::for_spacing(self.spacing);
        if let Some(mu) = self.friction {
            p.friction = mu;
        }
        p
    }

    /// Sample `arm`'s boundary at `--spacing`, with a progress line.
    pub fn sample<A: ArmModel + ?Sized>(&self, arm: &A) -> Result<JointLimitCloud> {
        let mut bar = ProgressLine::new("sampling");
        let cloud = sample_boundary_with(arm, &SamplingOptions::new(self.spacing), &mut |p| {
            bar.update(p.done, p.total)
        })?;
        bar.finish();
        Ok(cloud)
    }

    /// The cloud when `choice` renders one.
    pub fn sample_for<A: ArmModel + ?Sized>(
        &self,
        arm: &A,
        choice: RendererChoice,
    ) -> Result<Option<JointLimitCloud>> {
        choice.needs_cloud().then(|| self.sample(arm)).transpose()
    }
}

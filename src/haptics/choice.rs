//! One place that turns a renderer's name into a renderer. The CLI, the bridge and the
//! benchmarks build every renderer here, so a new renderer plugs in by adding a variant
//! (its name, whether it needs the sampled cloud, how to build it) and nothing else.

use super::exact::{ExactParams, ExactRenderer};
use super::proxy::{CloudRenderer, Neighbourhood, ProxyParams};
use super::renderer::Renderer;
use crate::arm::ArmModel;
use crate::sampling::JointLimitCloud;
use crate::{Error, Result};

/// A renderer and, for the sampled one, where its local points come from.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum RendererChoice {
    /// The paper's method: the proxy on the local joint-limit cloud.
    Cloud(Neighbourhood),
    /// No samples: the proxy on the analytic boundary.
    Exact,
}

impl RendererChoice {
    /// Every renderer, the paper's first.
    pub const ALL: [RendererChoice; 4] = [
        RendererChoice::Cloud(Neighbourhood::Table),
        RendererChoice::Cloud(Neighbourhood::Tree),
        RendererChoice::Cloud(Neighbourhood::KdTree),
        RendererChoice::Exact,
    ];

    /// The name on the command line: `cloud` (the constant-time table), `cloud-tree`,
    /// `cloud-kdtree` or `exact`.
    pub fn name(self) -> &'static str {
        match self {
            RendererChoice::Cloud(Neighbourhood::Table) => "cloud",
            RendererChoice::Cloud(Neighbourhood::Tree) => "cloud-tree",
            RendererChoice::Cloud(Neighbourhood::KdTree) => "cloud-kdtree",
            RendererChoice::Exact => "exact",
        }
    }

    /// A label for tables: `cloud, table`, `cloud, tree`, `cloud, kdtree` or `exact`.
    pub fn label(self) -> &'static str {
        match self {
            RendererChoice::Cloud(Neighbourhood::Table) => "cloud, table",
            RendererChoice::Cloud(Neighbourhood::Tree) => "cloud, tree",
            RendererChoice::Cloud(Neighbourhood::KdTree) => "cloud, kdtree",
            RendererChoice::Exact => "exact",
        }
    }

    /// The renderer called `name` (see [`name`](Self::name)); the error lists the names.
    pub fn from_name(name: &str) -> Result<RendererChoice> {
        RendererChoice::ALL
            .into_iter()
            .find(|c| c.name().eq_ignore_ascii_case(name))
            .ok_or_else(|| Error::InvalidParameter {
                name: "renderer",
                problem: format!(
                    "`{name}` is not a renderer; choose one of {}",
                    RendererChoice::ALL.map(|c| c.name()).join(", ")
                ),
            })
    }

    /// Whether it can drive a device at 1 kHz: a bound on its work per tick and no
    /// allocation after it is built. The cloud renderer with the constant-time table and
    /// the exact renderer can; with the paper's tree it reads every point its windows
    /// hold, with no bound, and the kd-tree baseline allocates its result on every tick.
    /// `limen serve` refuses the two that cannot; `simulate` and `bench` run them all.
    pub fn is_real_time(self) -> bool {
        self.why_not_real_time().is_none()
    }

    /// Why it cannot drive a device, for an error (`None` where it can).
    pub fn why_not_real_time(self) -> Option<&'static str> {
        match self {
            RendererChoice::Cloud(Neighbourhood::Tree) => {
                Some("the paper's tree reads every point its windows hold, with no bound on a tick's work")
            }
            RendererChoice::Cloud(Neighbourhood::KdTree) => {
                Some("the kd-tree baseline allocates its result on every tick")
            }
            RendererChoice::Cloud(Neighbourhood::Table) | RendererChoice::Exact => None,
        }
    }

    /// Whether it renders the sampled cloud (which must then be passed to
    /// [`build`](Self::build)).
    pub fn needs_cloud(self) -> bool {
        matches!(self, RendererChoice::Cloud(_))
    }

    /// Build it for `arm`. The cloud renderer takes `proxy` with this choice's
    /// neighbourhood, and needs `cloud`.
    pub fn build<'a, A: ArmModel + ?Sized>(
        self,
        arm: &'a A,
        cloud: Option<&'a JointLimitCloud>,
        proxy: &ProxyParams,
    ) -> Result<Box<dyn Renderer + Send + 'a>> {
        match self {
            RendererChoice::Exact => Ok(Box::new(ExactRenderer::new(arm, ExactParams::default()))),
            RendererChoice::Cloud(neighbourhood) => {
                let cloud = cloud.ok_or_else(|| Error::InvalidParameter {
                    name: "cloud",
                    problem: format!("the {} renderer needs a sampled cloud", self.name()),
                })?;
                let params = ProxyParams {
                    neighbourhood,
                    ..proxy.clone()
                };
                Ok(Box::new(CloudRenderer::new(arm, cloud, params)?))
            }
        }
    }
}

impl std::fmt::Display for RendererChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

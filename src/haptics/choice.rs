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

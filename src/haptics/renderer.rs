//! What every renderer gives the teleoperation tick: where the proxy is and what it
//! touches.

use nalgebra::{Point3, Vector3};

use crate::arm::{JointAngles, SurfaceSet};

/// The proxy's relation to the boundary (Ryden and Chizeck's movement states).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default)]
pub enum ProxyState {
    /// Away from every limit: the proxy follows the HIP.
    #[default]
    Free,
    /// On the boundary: the proxy slides (or sticks, inside the friction cone).
    Contact,
    /// Closer to the samples than its radius: the proxy is being pushed back out.
    Penetrating,
}

impl ProxyState {
    /// `free`, `contact` or `penetrating`.
    pub fn name(self) -> &'static str {
        match self {
            ProxyState::Free => "free",
            ProxyState::Contact => "contact",
            ProxyState::Penetrating => "penetrating",
        }
    }
}

/// A renderer's answer for one servo tick.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Contact {
    /// The proxy, robot frame, metres. Always inside (or on) the feasible set.
    pub proxy_in_robot: Point3<f64>,
    /// The proxy's configuration (inverse kinematics of the proxy), paper convention.
    pub proxy_angles: JointAngles,
    /// Movement state.
    pub state: ProxyState,
    /// Unit surface normal at the contact, pointing into the feasible set, robot frame;
    /// zero when free.
    pub normal_in_robot: Vector3<f64>,
    /// The limit surfaces in contact.
    pub active: SurfaceSet,
}

/// A haptic renderer: a proxy that follows the HIP but stays inside the feasible set.
pub trait Renderer {
    /// Short name (`cloud`, `exact`).
    fn name(&self) -> &'static str;

    /// Put the proxy at `proxy_in_robot` (moved into the feasible set if it is not) and
    /// forget the past.
    fn reset(&mut self, proxy_in_robot: &Point3<f64>);

    /// Move the proxy towards `hip_in_robot` for one tick. Never allocates.
    fn update(&mut self, hip_in_robot: &Point3<f64>) -> Contact;

    /// The work of the last [`update`](Self::update), counted in cloud points read: every
    /// point a gather looked at and every point a probe or a sweep went over. 0 for a
    /// renderer that reads no points (the exact renderer's work is a fixed number of
    /// iterations on the model).
    fn points_visited(&self) -> usize {
        0
    }

    /// The most points any one update can read ([`points_visited`](Self::points_visited)),
    /// when the renderer bounds it; `None` when it does not (or reads no points).
    fn visit_bound(&self) -> Option<usize> {
        None
    }
}

impl<R: Renderer + ?Sized> Renderer for &mut R {
    fn name(&self) -> &'static str {
        (**self).name()
    }

    fn reset(&mut self, proxy_in_robot: &Point3<f64>) {
        (**self).reset(proxy_in_robot)
    }

    fn update(&mut self, hip_in_robot: &Point3<f64>) -> Contact {
        (**self).update(hip_in_robot)
    }

    fn points_visited(&self) -> usize {
        (**self).points_visited()
    }

    fn visit_bound(&self) -> Option<usize> {
        (**self).visit_bound()
    }
}

impl<R: Renderer + ?Sized> Renderer for Box<R> {
    fn name(&self) -> &'static str {
        (**self).name()
    }

    fn reset(&mut self, proxy_in_robot: &Point3<f64>) {
        (**self).reset(proxy_in_robot)
    }

    fn update(&mut self, hip_in_robot: &Point3<f64>) -> Contact {
        (**self).update(hip_in_robot)
    }

    fn points_visited(&self) -> usize {
        (**self).points_visited()
    }

    fn visit_bound(&self) -> Option<usize> {
        (**self).visit_bound()
    }
}

//! A simulated operator: the hand as a mass on a spring and damper, pulled along a
//! scripted path and pushed back by the force the device renders.

use nalgebra::{Point3, Vector3};

/// The hand-and-stylus model, device frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Hand {
    /// Moving mass of hand and stylus, kg. Default 0.15.
    pub mass_kg: f64,
    /// Grip stiffness towards the scripted target, N/m. Default 150.
    pub stiffness_n_per_m: f64,
    /// Grip damping, N s/m. Default 6 (about critical with the device spring).
    pub damping_n_s_per_m: f64,
    position: Point3<f64>,
    velocity: Vector3<f64>,
}

impl Hand {
    /// A hand at rest at `position` (device frame, metres) with the default parameters.
    pub fn at(position: Point3<f64>) -> Hand {
        Hand {
            mass_kg: 0.15,
            stiffness_n_per_m: 150.0,
            damping_n_s_per_m: 6.0,
            position,
            velocity: Vector3::zeros(),
        }
    }

    /// Where the stylus is, device frame, metres.
    pub fn position(&self) -> Point3<f64> {
        self.position
    }

    /// Advance by `dt_s` towards `target` under the device force `force_n` (semi-implicit Euler).
    pub fn step(&mut self, target: &Point3<f64>, force_n: &Vector3<f64>, dt_s: f64) {
        let pull = (target - self.position) * self.stiffness_n_per_m
            - self.velocity * self.damping_n_s_per_m;
        let acceleration = (pull + force_n) / self.mass_kg;
        self.velocity += acceleration * dt_s;
        self.position += self.velocity * dt_s;
    }
}

#![doc = include_str!("../README.md")]
#![warn(missing_docs)]
#![deny(unsafe_code)]

pub mod arm;
pub mod bridge;
mod error;
#[cfg(feature = "figures")]
pub mod figures;
pub mod haptics;
pub mod io;
pub mod retrieval;
pub mod ros;
pub mod sampling;
pub mod simulation;

pub use error::{Error, Result};

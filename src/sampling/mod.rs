//! Stage 1 of the paper: sample the joint-limit surfaces and the workspace limit as a
//! point cloud indexed by surface and by the sample indices of the free joints.

mod cloud;
mod face;
pub mod gap;
mod increments;
mod sampler;

pub use cloud::{Face, JointLimitCloud, Sample, Unreachable};
pub use face::FaceGrid;
pub use increments::{chord_angle, increment_for};
pub use sampler::{
    available_memory_bytes, refine_holes, sample_boundary, sample_boundary_with, Progress,
    SamplingOptions, Stage, REFINE_ROUNDS, SLACK_TOLERANCE_RAD,
};

//! Stage 2 of the paper: fetch the local joint-limit cloud for the current command.
//!
//! [`LocalRetrieval`] computes the windows in constant time and reads them from the
//! cloud's cell table; [`SampleTree`] is the paper's tree over the same windows;
//! [`VoxelIndex`] reads the same windows through Cartesian cells, so that a gather reads
//! a bounded number of points wherever it is; [`GlobalKdTree`] is the Cartesian baseline
//! that does not know about joint space.

mod kdtree;
mod local;
mod tree;
pub(crate) mod voxels;

pub use kdtree::GlobalKdTree;
pub use local::{LocalCloud, LocalRetrieval, Window, MAX_WINDOWS};
pub use tree::SampleTree;
pub use voxels::{Gathered, VoxelIndex};

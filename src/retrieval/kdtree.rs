//! The naive baseline: a kd-tree over the whole cloud, queried in Cartesian space. It
//! ignores joint space, so where surfaces overlap it returns points of the wrong surface
//! (the paper's point about its Fig. 13).

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Point3;

use crate::sampling::JointLimitCloud;

/// A kd-tree over every sample of a cloud.
pub struct GlobalKdTree {
    tree: ImmutableKdTree<f64, 3>,
}

impl std::fmt::Debug for GlobalKdTree {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GlobalKdTree").finish_non_exhaustive()
    }
}

impl GlobalKdTree {
    /// Build it (`None` for an empty cloud).
    pub fn build(cloud: &JointLimitCloud) -> Option<GlobalKdTree> {
        GlobalKdTree::build_from(cloud.positions())
    }

    /// Build it over other positions indexed like a cloud's (`None` when empty).
    pub fn build_from(positions: &[[f64; 3]]) -> Option<GlobalKdTree> {
        ImmutableKdTree::new_from_slice(positions)
            .ok()
            .map(|tree| GlobalKdTree { tree })
    }

    /// Index of the sample nearest to `p`, and its distance in metres.
    pub fn nearest(&self, p: &Point3<f64>) -> (usize, f64) {
        let n = self
            .tree
            .query(&[p.x, p.y, p.z])
            .nearest_one::<SquaredEuclidean<f64>>()
            .execute();
        (n.item as usize, n.distance.sqrt())
    }

    /// Indices of every sample within `radius_m` of `p` (allocates: it is the baseline).
    pub fn within(&self, p: &Point3<f64>, radius_m: f64) -> Vec<usize> {
        self.within_iter(p, radius_m).collect()
    }

    /// The same, read from the tree's own result (one allocation, kiddo's).
    pub fn within_iter(
        &self,
        p: &Point3<f64>,
        radius_m: f64,
    ) -> impl ExactSizeIterator<Item = usize> {
        self.tree
            .query(&[p.x, p.y, p.z])
            .within::<SquaredEuclidean<f64>>(radius_m * radius_m)
            .unsorted()
            .execute()
            .into_iter()
            .map(|n| n.item as usize)
    }
}

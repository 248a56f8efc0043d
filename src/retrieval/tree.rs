//! The paper's storage: a tree keyed by surface, then by the sample index of one free
//! joint, then by the sample index of the other, whose leaves are the points. Kept as the
//! baseline the constant-time table is measured against; both return the same points.

use std::collections::BTreeMap;
use std::ops::Range;

use super::local::LocalCloud;
use crate::sampling::JointLimitCloud;

/// surface -> u index -> v index -> samples.
#[derive(Clone, Debug, Default)]
pub struct SampleTree {
    by_face: Vec<BTreeMap<u32, BTreeMap<u32, Range<u32>>>>,
}

impl SampleTree {
    /// Build the tree over a cloud's samples.
    pub fn build(cloud: &JointLimitCloud) -> SampleTree {
        let by_face = cloud
            .faces()
            .iter()
            .map(|face| {
                let mut rows: BTreeMap<u32, BTreeMap<u32, Range<u32>>> = BTreeMap::new();
                for i in 0..face.grid.count[0] {
                    for j in 0..face.grid.count[1] {
                        let r = face.cell_range(i, j);
                        if !r.is_empty() {
                            rows.entry(i as u32)
                                .or_default()
                                .insert(j as u32, r.start as u32..r.end as u32);
                        }
                    }
                }
                rows
            })
            .collect();
        SampleTree { by_face }
    }

    /// Sample indices of a local cloud's windows, found by walking the tree.
    pub fn points<'a>(&'a self, local: &'a LocalCloud) -> impl Iterator<Item = usize> + 'a {
        local.windows().flat_map(move |w| {
            let (i_lo, i_hi) = (w.cells[0].0 as u32, w.cells[0].1 as u32);
            let (j_lo, j_hi) = (w.cells[1].0 as u32, w.cells[1].1 as u32);
            self.by_face[w.face]
                .range(i_lo..=i_hi)
                .flat_map(move |(_, row)| row.range(j_lo..=j_hi))
                .flat_map(|(_, leaf)| leaf.start as usize..leaf.end as usize)
        })
    }
}

//! The retrieval query path does not allocate: IK, clamping, the window and walking its
//! points (table and tree) are checked with a counting global allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use limen::arm::{ArmModel, LevelledArm};
use limen::retrieval::{LocalRetrieval, SampleTree};
use limen::sampling::sample_boundary;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn retrieval_allocates_nothing() {
    let arm = LevelledArm::youbot();
    let cloud = sample_boundary(&arm, 0.01).unwrap();
    let tree = SampleTree::build(&cloud);
    let retrieval = LocalRetrieval::new(&arm, &cloud, 0.02).unwrap();
    let d = std::f64::consts::PI / 180.0;
    let commands: Vec<_> = [
        [175.0, 30.0, 60.0],
        [-175.0, -70.0, 140.0],
        [0.0, 95.0, 10.0],
        [20.0, -70.0, 160.0],
        [10.0, 20.0, 30.0],
    ]
    .iter()
    .map(|q| arm.forward(&[q[0] * d, q[1] * d, q[2] * d]))
    .collect();
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut touched = 0.0;
    let mut windows = 0;
    for p in &commands {
        let local = retrieval.at_position(p).unwrap();
        windows += local.window_count();
        for i in local.points(&cloud) {
            touched += cloud.positions()[i][0];
        }
        for i in tree.points(&local) {
            touched -= cloud.positions()[i][0];
        }
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(
        after - before,
        0,
        "the query path allocated {} times",
        after - before
    );
    assert!(windows >= 4 && touched.abs() < 1e-9, "{windows} {touched}");
    // The counter works.
    let v = std::hint::black_box(vec![1u8; 16]);
    assert!(ALLOCATIONS.load(Ordering::SeqCst) > after, "{v:?}");
}

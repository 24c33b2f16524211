//! The algorithms allocate nothing once `Data` exists (counting allocator).
#![allow(unsafe_code)] // a counting global allocator needs it; test-only

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use wam_model::{Data, ForwardDynamicsDerivatives, Model};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn hot_calls_do_not_allocate() {
    let path = format!("{}/../../configs/wam7.urdf", env!("CARGO_MANIFEST_DIR"));
    let model = Model::from_urdf_file(path, None, "tool").unwrap();
    let mut data = Data::new(&model);
    let mut d = ForwardDynamicsDerivatives::new(&model);
    let q = [0.1, -0.8, 0.2, 1.9, 0.1, -0.2, 0.3];
    let qd = [0.3; 7];
    let u = [1.0; 7];
    let (mut out, mut m, mut jac) = ([0.0; 7], [0.0; 49], [0.0; 42]);
    let (mut a, mut b) = ([0.0; 49], [0.0; 49]);
    let before = ALLOCS.load(Ordering::SeqCst);
    wam_model::forward_kinematics(&model, &mut data, &q);
    wam_model::tool_jacobian(&model, &mut data, &q, &mut jac);
    wam_model::rnea(&model, &mut data, &q, &qd, &u, &mut out);
    wam_model::gravity(&model, &mut data, &q, &mut out);
    wam_model::mass_matrix(&model, &mut data, &q, &mut m);
    wam_model::forward_dynamics(&model, &mut data, &q, &qd, &u, &mut out);
    wam_model::aba(&model, &mut data, &q, &qd, &u, &mut out);
    wam_model::forward_dynamics_derivatives(&model, &mut data, &q, &qd, &u, &mut d);
    wam_model::rnea_derivatives(&model, &mut data, &q, &qd, &u, &mut out, &mut a, &mut b);
    let after = ALLOCS.load(Ordering::SeqCst);
    assert_eq!(after - before, 0, "allocations in the hot calls");
}

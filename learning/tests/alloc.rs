//! Batched inference allocates nothing of its own once its buffers have
//! grown: the allocator of this test binary counts every allocation. What
//! remains is gemm's: each matrix product allocates its packing buffers
//! (at most 3), which the bound below allows and nothing more.
#![allow(unsafe_code)]

use dfdx::prelude::*;
use learning::infer::{InferenceNet, Workspace};
use learning::rollout::Samples;
use learning::{Framework, Network};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator, only counting.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract for `alloc`, passed on unchanged.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `alloc` above with this `layout` (the caller's contract).
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn inference_allocates_nothing_of_its_own_once_warm() {
    let net = Network::<f32, Cpu>::new(&Cpu::default());
    for framework in [Framework::Maasa, Framework::D2mavA] {
        let frozen = InferenceNet::new(&net, framework);
        // Below and above the size run as two halves on two threads.
        let batches = [Samples::synthetic(20, 4, 1).rows, Samples::synthetic(100, 6, 2).rows];
        let mut ws = Workspace::default();
        for rows in batches.iter().chain(&batches) {
            frozen.infer(rows, &mut ws);
        }
        // The large batch runs two passes.
        let products = learning::program::program(framework, net.attention()).products();
        for (rows, passes) in batches.iter().zip([1, 2]) {
            let before = ALLOCATIONS.load(Ordering::Relaxed);
            for _ in 0..5 {
                frozen.infer(rows, &mut ws);
            }
            let per_call = (ALLOCATIONS.load(Ordering::Relaxed) - before) as f64 / 5.0;
            assert!(
                per_call <= (3 * products * passes) as f64,
                "{framework:?}, {} ownships: {per_call}",
                rows.len()
            );
        }
    }
}

//! No allocation happens inside a stage after set-up: a counting global allocator watches the
//! native simulator step the V1 baseline and every closure variant
//! (`mudpen_core::testing::closures`) to its end, with and without an output grid.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use mudpen_core::stage::summary::SummaryBuilder;
use mudpen_core::stage::{Engine, StageSimulator, StageStep};
use mudpen_core::testing;

thread_local! {
    // per thread, so that the other tests of this binary do not count
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

struct Counting;

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

#[test]
fn a_stage_allocates_nothing_after_set_up() {
    use mudpen_core::stage::StageObserver;
    for (i, (_, mut spec)) in testing::closures().into_iter().enumerate() {
        for dt in [None, Some(1e-3)] {
            spec.solver.engine = Engine::Native;
            spec.solver.rtol = 1e-8;
            spec.solver.output_interval_s = dt;
            let mut sim = StageSimulator::new(&spec).unwrap();
            let mut summary = SummaryBuilder::default();
            let before = allocations();
            let mut steps = 0usize;
            let outcome = loop {
                match sim.step().unwrap() {
                    StageStep::Sample(s) => summary.on_sample(&s),
                    StageStep::Event(e) => summary.on_event(&e),
                    StageStep::Done(o) => break o,
                }
                steps += 1;
            };
            let during = allocations() - before;
            let s = summary.finish(&outcome);
            assert!(steps > 10 && s.solver.steps > 10, "case {i}: {steps} items");
            assert_eq!(during, 0, "case {i}, grid {dt:?}: {during} allocations");
        }
    }
}

//! The integrator's step loop allocates nothing: a counting global allocator sees zero
//! allocations over 200 DOPRI5 steps of a 10-body chain (after one warm-up step).

use mbd::dae::{self, Workspace};
use mbd::integrate::dopri5::Dopri5;
use mbd::integrate::System;
use mbd::scene::Scene;
use std::alloc::{GlobalAlloc, Layout, System as Sys};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { Sys.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { Sys.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

struct Rhs<'a> {
    model: &'a mbd::model::Model,
    ws: &'a mut Workspace,
}
impl System for Rhs<'_> {
    fn dim(&self) -> usize {
        self.ws.layout.len()
    }
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> bool {
        dae::derivative(self.model, t, y, dy, self.ws)
    }
}

#[test]
fn step_loop_allocates_nothing() {
    let mut s = String::from("[simulation]\nend_time = 10.0\noutput_step = 0.01\n[effects]\ngravity = [0.0, 0.0, -9.81]\n");
    for k in 0..10 {
        let prev = if k == 0 {
            "ground".to_string()
        } else {
            format!("b{}", k - 1)
        };
        s.push_str(&format!(
            "[[body]]\nname = \"b{k}\"\nmass = 1.0\ninertia = [1e-3, 0.02, 0.02]\nposition = [{}, 0.0, 0.0]\n[[joint]]\nname = \"j{k}\"\nkind = \"revolute\"\nbody1 = \"{prev}\"\nbody2 = \"b{k}\"\npoint = [{}, 0.0, 0.0]\naxis = [0.0, 1.0, 0.0]\n[[force]]\nkind = \"rsda\"\njoint = \"j{k}\"\nstiffness = 1.0\ndamping = 0.01\n",
            0.5 * k as f64 + 0.25,
            0.5 * k as f64
        ));
    }
    let scene = Scene::from_toml(&s, std::path::Path::new("chain.toml")).unwrap();
    let (model, init) = scene.build("chain.toml").unwrap();
    let mut ws = Workspace::new(&model);
    ws.timing = true;
    let mut y = mbd::simulate::initial_vector(&model, &init, &ws);
    let mut d = Dopri5::new(y.len(), 1e-8, 1e-10, 0.01);
    let mut t = 0.0;
    let mut sys = Rhs {
        model: &model,
        ws: &mut ws,
    };
    d.step(&mut sys, t, &mut y, 10.0).unwrap();
    t = mbd::integrate::Step::t1(&d);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for _ in 0..200 {
        d.step(&mut sys, t, &mut y, 10.0).unwrap();
        t = mbd::integrate::Step::t1(&d);
    }
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert_eq!(
        after - before,
        0,
        "{} allocations in 200 steps",
        after - before
    );
    assert!(t > 0.1);
}

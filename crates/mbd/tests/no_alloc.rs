//! The integrator's step loop allocates nothing: a counting global allocator sees zero
//! allocations over 200 DOPRI5 steps of a 10-body chain and of a rigid body carrying a
//! flexible panel (after one warm-up step). One test, so no other thread allocates
//! while it counts.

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
    count_step_allocations(&model, &init, "10-body chain");

    // A rigid arm with a flexible panel on a revolute at an interface, a TSDA at its tip.
    let dir = std::env::temp_dir().join(format!("flexmb-noalloc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("plate.toml"), "units = \"SI\"\n[mesh]\nrect = { lx = 1.0, ly = 0.4, nx = 8, ny = 4 }\n[[node_set]]\nname = \"tip\"\nnear = [1.0, 0.2, 0.0]\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = 7e10\nnu = 0.3\ndensity = 2700.0\nthickness = 0.005\n").unwrap();
    std::fs::write(dir.join("body.toml"), "model = \"plate.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[[interface]]\nname = \"tip\"\nnodes = \"tip\"\n[normal_modes]\ncount = 6\n[[static_mode]]\nkind = \"constraint\"\ntip = [\"fixed\", \"fixed\", \"unit\", \"fixed\", \"fixed\", \"fixed\"]\n").unwrap();
    let spec = modes::BodySpec::from_file(dir.join("body.toml")).unwrap();
    modes::modal_file::codec::write(
        &dir.join("panel.modal"),
        &modes::reduce(&spec).unwrap().body,
    )
    .unwrap();
    let scene_text = "[simulation]\nend_time = 10.0\noutput_step = 0.01\n[effects]\ngravity = [0.0, 0.0, -9.81]\n[[body]]\nname = \"arm\"\nmass = 2.0\ninertia = [0.01, 0.05, 0.05]\nposition = [-0.25, 0.2, 0.0]\n[[joint]]\nname = \"base\"\nkind = \"revolute\"\nbody1 = \"ground\"\nbody2 = \"arm\"\npoint = [-0.5, 0.2, 0.0]\naxis = [0.0, 0.0, 1.0]\n[[body]]\nname = \"panel\"\nkind = \"flexible\"\nmodal = \"panel.modal\"\nposition = [0.0, 0.0, 0.0]\nangular_velocity = [0.0, 0.0, 1.0]\n[[joint]]\nname = \"hinge\"\nkind = \"revolute\"\nbody1 = \"arm\"\nbody2 = \"panel\"\ninterface2 = \"root\"\naxis = [0.0, 1.0, 0.0]\n[[force]]\nkind = \"rsda\"\njoint = \"hinge\"\nstiffness = 50.0\ndamping = 0.1\n[[force]]\nkind = \"tsda\"\nbody1 = \"ground\"\npoint1 = [1.0, 0.2, -1.0]\nbody2 = \"panel\"\ninterface2 = \"tip\"\nstiffness = 10.0\n";
    let scene = Scene::from_toml(scene_text, &dir.join("scene.toml")).unwrap();
    let (model, init) = scene.build("scene.toml").unwrap();
    assert_eq!(model.flexible.len(), 1);
    count_step_allocations(&model, &init, "arm with a flexible panel");
}

fn count_step_allocations(model: &mbd::model::Model, init: &mbd::scene::InitialState, what: &str) {
    let mut ws = Workspace::new(model);
    ws.timing = true;
    let mut y = mbd::simulate::initial_vector(model, init, &ws);
    let mut d = Dopri5::new(y.len(), 1e-8, 1e-10, 0.01);
    let mut t = 0.0;
    let mut sys = Rhs { model, ws: &mut ws };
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
        "{what}: {} allocations in 200 steps",
        after - before
    );
    assert!(t > 0.01, "{what}: t = {t}");
}

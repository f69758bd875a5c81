//! The integrators' step loops allocate nothing: a counting global allocator sees zero
//! allocations over 200 steps of DOPRI5, of error-controlled SDIRK2 and of
//! error-controlled ESDIRK4 (whose step changes refactor the iteration matrix) on a
//! 10-body chain and on a rigid body carrying a flexible panel, with and without geometric
//! stiffening (after one warm-up step;
//! the implicit ones form their first Jacobian there). One test, so no other thread
//! allocates while it counts.

use mbd::dae::{self, Workspace};
use mbd::integrate::dopri5::Dopri5;
use mbd::integrate::sdirk::{Sdirk, ESDIRK4, SDIRK2};
use mbd::integrate::{Step, StepError, System};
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
    state: &'a mbd::state::State,
    ws: &'a mut Workspace,
}
impl System for Rhs<'_> {
    fn dim(&self) -> usize {
        self.ws.layout.len()
    }
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> bool {
        dae::derivative(self.model, self.state, t, y, dy, self.ws)
    }
    fn second_order(&self) -> Option<(usize, usize)> {
        let l = &self.ws.layout;
        Some((l.vel0(), l.dissipated() - l.vel0()))
    }
}

/// One step of either integrator family.
trait Stepper: Step {
    fn advance(&mut self, sys: &mut dyn System, t: f64, y: &mut [f64]) -> Result<(), StepError>;
    /// LU factorisations so far (none for an explicit method).
    fn factorizations(&self) -> usize {
        0
    }
}
impl Stepper for Dopri5 {
    fn advance(&mut self, sys: &mut dyn System, t: f64, y: &mut [f64]) -> Result<(), StepError> {
        self.step(sys, t, y, 10.0)
    }
}
impl Stepper for Sdirk {
    fn advance(&mut self, sys: &mut dyn System, t: f64, y: &mut [f64]) -> Result<(), StepError> {
        self.step(sys, t, y, 10.0)
    }
    fn factorizations(&self) -> usize {
        self.stats.factorizations
    }
}

#[test]
fn step_loop_allocates_nothing() {
    // 10 bodies: the dense Schur complement (50 rows); 24: the sparse one (120 rows,
    // `mbd/src/sparse_schur.rs`), analysed at the first evaluation.
    for links in [10, 24] {
        chain_allocates_nothing(links);
    }

    // A rigid arm with a flexible panel on a revolute at an interface, a TSDA at its tip.
    let dir = std::env::temp_dir().join(format!("flexmb-noalloc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("plate.toml"), "units = \"SI\"\n[mesh]\nrect = { lx = 1.0, ly = 0.4, nx = 8, ny = 4 }\n[[node_set]]\nname = \"tip\"\nnear = [1.0, 0.2, 0.0]\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = 7e10\nnu = 0.3\ndensity = 2700.0\nthickness = 0.005\n").unwrap();
    std::fs::write(dir.join("body.toml"), "model = \"plate.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[[interface]]\nname = \"tip\"\nnodes = \"tip\"\n[normal_modes]\ncount = 6\n[[static_mode]]\nkind = \"constraint\"\ntip = [\"fixed\", \"fixed\", \"unit\", \"fixed\", \"fixed\", \"fixed\"]\n[geometric_stiffness]\nenabled = true\ninterface_forces = [\"root\", \"tip\"]\n").unwrap();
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
    // The same with geometric stiffening (every load state, the interface loads of the
    // hinge reaction, its spring and the tip spring among them: the panel turns and
    // accelerates under gravity; the acceleration states' second solve).
    let stiff = scene_text.replace("[effects]\n", "[effects]\ngeometric_stiffening = true\n");
    let scene = Scene::from_toml(&stiff, &dir.join("scene.toml")).unwrap();
    let (model, init) = scene.build("scene.toml").unwrap();
    let loaded = &model.flexible[0].geometric.as_ref().unwrap().loaded;
    assert_eq!(loaded, &[0, 1], "both interfaces carry load states");
    count_step_allocations(&model, &init, "arm with a stiffened flexible panel");
}

/// A chain of `links` revolutes with RSDAs under gravity.
fn chain_allocates_nothing(links: usize) {
    let mut s = String::from("[simulation]\nend_time = 10.0\noutput_step = 0.01\n[effects]\ngravity = [0.0, 0.0, -9.81]\n");
    for k in 0..links {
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
    count_step_allocations(&model, &init, &format!("{links}-body chain"));
}

fn count_step_allocations(model: &mbd::model::Model, init: &mbd::scene::InitialState, what: &str) {
    for integrator in ["dopri5", "sdirk2", "esdirk4"] {
        let mut ws = Workspace::new(model);
        ws.timing = true;
        let mut y = mbd::simulate::initial_vector(model, init, &ws);
        let n = y.len();
        let state = mbd::state::State::new(model);
        let mut sys = Rhs {
            model,
            state: &state,
            ws: &mut ws,
        };
        let split = sys.second_order();
        let mut stepper: Box<dyn Stepper> = match integrator {
            "dopri5" => Box::new(Dopri5::new(n, 1e-8, 1e-10, 0.01)),
            "sdirk2" => Box::new(Sdirk::new(&SDIRK2, n, 0.01, 1e-6, 1e-8, true, split)),
            _ => Box::new(Sdirk::new(&ESDIRK4, n, 0.01, 1e-6, 1e-8, true, split)),
        };
        let mut t = 0.0;
        stepper.advance(&mut sys, t, &mut y).unwrap();
        t = stepper.t1();
        let lu_before = stepper.factorizations();
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        for _ in 0..200 {
            stepper.advance(&mut sys, t, &mut y).unwrap();
            t = stepper.t1();
        }
        let after = ALLOCATIONS.load(Ordering::Relaxed);
        assert_eq!(
            after - before,
            0,
            "{what}, {integrator}: {} allocations in 200 steps",
            after - before
        );
        if integrator == "sdirk2" {
            // The structured Jacobian (`mbd::jacobian`), after its set-up and one warm-up.
            let mut sj = mbd::jacobian::StructuredJacobian::new(model);
            let mut jac = faer::Mat::<f64>::zeros(n, n);
            let mut f0 = vec![0.0; n];
            assert!(sj.evaluate(model, &state, (t, &y), &mut f0, sys.ws, &mut jac));
            let before = ALLOCATIONS.load(Ordering::Relaxed);
            assert!(sj.evaluate(model, &state, (t, &y), &mut f0, sys.ws, &mut jac));
            let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
            assert_eq!(allocations, 0, "{what}: the structured Jacobian allocates");
        }
        // The steps moved on, and the implicit ones refactored on the way (their
        // error-controlled start grows h from a thousandth of max_step).
        let progress = if integrator == "dopri5" { 0.01 } else { 1e-4 };
        assert!(t > progress, "{what}, {integrator}: t = {t}");
        if integrator != "dopri5" {
            let lu = stepper.factorizations() - lu_before;
            assert!(lu >= 2, "{what}, {integrator}: {lu} factorisations");
        }
    }
}

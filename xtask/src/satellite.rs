//! The satellite deployment example: its configuration (`fixtures/satellite/satellite.toml`,
//! every assumed value in one place) and the scenes the pipeline runs, generated from it:
//! the free-floating orbit deployment and the ground test with panels hung on cables.
//!
//! Geometry (world W, inches): the main body at the origin; wing `a` deploys along +y,
//! wing `b` along -y, each in the vertical plane x = 0: a rigid yoke and two flexible
//! panels whose FE x axis spans the wing and FE y runs up the hinge line (world z). Every
//! fold is a pair of coaxial hinges about world z at z = hinge_y - 23.8. Stowed, each fold
//! is turned back by its design angle (yoke +90, panel 1 -180, panel 2 +180: a zig-zag);
//! the hinge angles are measured from the stowed pose and open to the design angles. Both
//! wings turn the same way about z (a 2-fold symmetry), so deployment yaws the main body.

use crate::fold::{a3 as v, stow, Pose};
use crate::util::AnyResult;
use mbd::scene::{BodySpec, ForceSpec, JointSpec, LatchSpec};
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub units: String,
    pub main_body: MainBody,
    pub yoke: Yoke,
    pub panel: Panel,
    pub hinge: Hinge,
    pub fold: Fold,
    pub ground_test: GroundTest,
    pub simulation: Simulation,
    pub pipeline: PipelineSettings,
    /// Stress recovery in the flexible runs and the design-load margins (absent: none).
    #[serde(default)]
    pub stress: Option<StressSettings>,
    /// The geometric-stiffening runs and the deployed system's modes (absent: the
    /// defaults of [`Stiffening`]).
    #[serde(default)]
    pub stiffening: Stiffening,
    #[serde(skip)]
    pub dir: PathBuf,
}

/// `[stiffening]`: the orbit deployment with geometric stiffening off and on, as it is
/// and spin-stabilised (every body turning at `spin_rpm` about world z at the start),
/// with the normal-modes panels; and the deployed satellite's system modes
/// (`flexmb linearize` of the orbit run's last state).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stiffening {
    #[serde(default = "yes")]
    pub enabled: bool,
    #[serde(default = "default_spin_rpm")]
    pub spin_rpm: f64,
    /// The system modes listed in the report.
    #[serde(default = "default_system_modes")]
    pub system_modes: usize,
    /// Normal modes of the stiffened panel (at most the converged count).
    #[serde(default = "default_stiffening_modes")]
    pub normal_modes: usize,
}

impl Default for Stiffening {
    fn default() -> Self {
        Self {
            enabled: true,
            spin_rpm: default_spin_rpm(),
            system_modes: default_system_modes(),
            normal_modes: default_stiffening_modes(),
        }
    }
}

fn yes() -> bool {
    true
}
fn default_spin_rpm() -> f64 {
    30.0
}
fn default_system_modes() -> usize {
    8
}
fn default_stiffening_modes() -> usize {
    10
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MainBody {
    pub mass: f64,
    pub inertia: [f64; 3],
    pub half_width: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Yoke {
    pub length: f64,
    pub mass: f64,
    pub inertia: [f64; 3],
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Panel {
    pub model: String,
    pub gmsh_model: String,
    pub hinge_y: [f64; 2],
    pub normal_modes: usize,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hinge {
    pub torque_table: Vec<[f64; 2]>,
    pub damping: f64,
    pub latch_stiffness: f64,
    pub latch_damping: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fold {
    pub yoke: f64,
    pub panel1: f64,
    pub panel2: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundTest {
    pub cable_lengths: Vec<f64>,
    pub cable_ea: f64,
    pub cable_damping: f64,
    /// The turntable under the main body (absent: the fixture holds the main body fixed).
    #[serde(default)]
    pub turntable: Option<Turntable>,
    /// Hinge friction for the friction comparison and study (absent: neither is run).
    #[serde(default)]
    pub hinge_friction: Option<HingeFriction>,
}

/// `[stress]`: the panels' stress modes (every element) recovered in the flexible runs,
/// and the allowables of the margins at latch-up.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StressSettings {
    /// Face-sheet von Mises allowable and core shear allowable (lbf/in^2).
    pub face_allowable: f64,
    pub core_allowable: f64,
    /// Margin of safety `allowable / (factor_of_safety peak) - 1`.
    pub factor_of_safety: f64,
}

/// The bodies whose stresses the flexible runs recover: wing a's panels (wing b mirrors
/// them).
pub const STRESS_BODIES: [&str; 2] = ["panel1_a", "panel2_a"];

/// The ground test's turntable (the paper's Figs. 10 and 12 show the main body turning):
/// a platter on a thrust bearing, revolute about the vertical axis, carrying the main
/// body; its bearing friction is a `friction` force element on that joint.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Turntable {
    /// The platter's mass (lbf s^2/in) and its moment of inertia about the vertical axis
    /// (lbf in s^2; a disk: half of it about the horizontal axes).
    pub mass: f64,
    pub inertia: f64,
    /// The bearing's friction coefficient and mean radius (in): the friction torque is
    /// `mu r_b |F_axial| + mu r_b |F_radial|` (force::friction).
    pub mu: f64,
    pub bearing_radius: f64,
}

/// Coulomb friction in every hinge of the ground test (cylindrical joints: the friction
/// circle of `r omega` and the sliding speed), from the hinge's own reaction.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HingeFriction {
    /// The coefficient of the comparison run, and the hinge pin's radius (in).
    pub mu: f64,
    pub pin_radius: f64,
    /// The coefficients of the study (rigid panels, the first cable length).
    pub study_mu: Vec<f64>,
    /// The regularisation speed (in/s) of the hinges' and the turntable's friction
    /// (`stiction_velocity`, default 0.01): the smaller, the stiffer the sticking phases.
    #[serde(default = "default_stiction_velocity")]
    pub stiction_velocity: f64,
    /// Also the flexible ground test with friction (default false: it costs minutes, the
    /// finite-difference Jacobians re-solving the friction loop; the comparison is then
    /// on rigid panels only).
    #[serde(default)]
    pub flexible_run: bool,
}

fn default_stiction_velocity() -> f64 {
    0.01
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Simulation {
    pub end_time: f64,
    pub output_step: f64,
    pub rtol: f64,
    pub atol: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineSettings {
    pub static_threshold: f64,
    pub convergence_modes: Vec<usize>,
    pub convergence_tolerance: f64,
    /// Which comparison picks the set: "max" (transients included), "smooth" (latch
    /// transients cut out, vibration averaged over `convergence_window` s) or "peak"
    /// (`procedure::criteria`).
    #[serde(default = "default_criterion")]
    pub convergence_criterion: String,
    #[serde(default = "default_window")]
    pub convergence_window: f64,
    pub frequency_cutoff: f64,
    /// The runs with static modes (stages 6 and 7): `static_integrator` (esdirk4 or
    /// sdirk2) with error control.
    #[serde(default = "default_static_integrator")]
    pub static_integrator: String,
    #[serde(default = "default_static_rtol")]
    pub static_rtol: f64,
    #[serde(default = "default_static_atol")]
    pub static_atol: f64,
    #[serde(default = "default_static_max_step")]
    pub static_max_step: f64,
}

fn default_criterion() -> String {
    "max".into()
}
fn default_window() -> f64 {
    procedure::file::DEFAULT_CONVERGENCE_WINDOW
}
fn default_static_integrator() -> String {
    procedure::ImplicitMethod::DEFAULT.name().into()
}
fn default_static_rtol() -> f64 {
    1e-4
}
fn default_static_atol() -> f64 {
    1e-5
}
fn default_static_max_step() -> f64 {
    0.01
}

pub use procedure::Implicit;

impl PipelineSettings {
    /// The settings of the runs with static modes (`static_*`).
    pub fn implicit(&self) -> Implicit {
        Implicit {
            rtol: self.static_rtol,
            atol: self.static_atol,
            max_step: self.static_max_step,
            // Checked by `Config::load`.
            integrator: procedure::ImplicitMethod::parse(&self.static_integrator)
                .unwrap_or(procedure::ImplicitMethod::DEFAULT),
        }
    }

    /// The convergence criterion (checked by `Config::load`).
    pub fn criterion(&self) -> procedure::Criterion {
        procedure::Criterion::parse(&self.convergence_criterion)
            .unwrap_or(procedure::Criterion::Max)
    }
}

/// Gravity, in/s^2.
pub const G: f64 = 386.09;
/// The panel's size (FE x span, FE y hinge edge), inches; set by panel.toml's mesh.
pub const PANEL_SPAN: f64 = 88.8;
pub const PANEL_EDGE: f64 = 47.6;

impl Config {
    pub fn load(path: &Path) -> AnyResult<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut c: Config = toml::from_str(&text)
            .map_err(|e| format!("{}: {}", path.display(), e.to_string().trim_end()))?;
        c.dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let bad = |k: &str, m: &str| -> AnyResult<Self> {
            Err(format!("{}: {k}: {m}", path.display()).into())
        };
        if !(c.main_body.mass > 0.0) || c.main_body.inertia.iter().any(|v| !(*v > 0.0)) {
            return bad("main_body", "mass and inertia must be positive");
        }
        if !(c.yoke.length > 0.0 && c.yoke.mass > 0.0) {
            return bad("yoke", "length and mass must be positive");
        }
        if c.hinge.torque_table.len() < 2 {
            return bad(
                "hinge.torque_table",
                "needs at least two [angle_deg, torque] rows",
            );
        }
        for (k, a) in [
            ("fold.yoke", c.fold.yoke),
            ("fold.panel1", c.fold.panel1),
            ("fold.panel2", c.fold.panel2),
        ] {
            if !(a > 0.0 && a <= 180.0) {
                return bad(k, "a design angle in (0, 180] degrees");
            }
        }
        let last = c.hinge.torque_table.last().unwrap();
        if last[0] < c.fold.yoke.max(c.fold.panel1).max(c.fold.panel2)
            || last[1] <= 0.0 && c.hinge.torque_table.iter().all(|r| r[1] <= 0.0)
        {
            return bad("hinge.torque_table", "must reach the design angles with a positive (opening) torque, else a hinge never reaches its lock angle");
        }
        if c.pipeline.convergence_modes.is_empty()
            || c.pipeline
                .convergence_modes
                .iter()
                .any(|&m| m == 0 || m > c.panel.normal_modes)
        {
            return bad(
                "pipeline.convergence_modes",
                &format!(
                    "mode counts in 1..={} (panel.normal_modes)",
                    c.panel.normal_modes
                ),
            );
        }
        if procedure::Criterion::parse(&c.pipeline.convergence_criterion).is_none() {
            return bad(
                "pipeline.convergence_criterion",
                "\"max\", \"smooth\" or \"peak\"",
            );
        }
        if !(c.pipeline.convergence_window > 0.0) {
            return bad("pipeline.convergence_window", "positive seconds");
        }
        if procedure::ImplicitMethod::parse(&c.pipeline.static_integrator).is_none() {
            return bad("pipeline.static_integrator", "\"esdirk4\" or \"sdirk2\"");
        }
        c.check_ground_test()
            .map_err(|m| format!("{}: {m}", path.display()))?;
        Ok(c)
    }

    /// The turntable's and the hinge friction's values in range.
    fn check_ground_test(&self) -> Result<(), String> {
        if let Some(t) = &self.ground_test.turntable {
            if !(t.mass > 0.0 && t.inertia > 0.0) {
                return Err("ground_test.turntable: mass and inertia must be positive".into());
            }
            if !(t.mu >= 0.0 && t.bearing_radius > 0.0) {
                return Err("ground_test.turntable: mu >= 0 and bearing_radius > 0".into());
            }
        }
        if let Some(f) = &self.ground_test.hinge_friction {
            if !(f.mu >= 0.0 && f.pin_radius > 0.0) {
                return Err("ground_test.hinge_friction: mu >= 0 and pin_radius > 0".into());
            }
            if !(f.stiction_velocity > 0.0) {
                return Err("ground_test.hinge_friction.stiction_velocity: positive".into());
            }
            if f.study_mu.is_empty() || f.study_mu.iter().any(|m| !(*m >= 0.0)) {
                return Err("ground_test.hinge_friction.study_mu: coefficients >= 0".into());
            }
        }
        Ok(())
    }
}

/// Which scene.
#[derive(Clone, Copy, Debug)]
pub enum Kind {
    /// Free-floating, no gravity, revolute hinges.
    Orbit,
    /// The main body on the turntable (or fixed without one), gravity, cylindrical
    /// hinges, bodies hung on cables of this length. `friction: None`: frictionless (the
    /// paper's model); `Some(mu)`: Coulomb friction `mu` in every hinge
    /// (`[ground_test.hinge_friction]`) and in the turntable's bearing.
    Ground {
        cable_length: f64,
        friction: Option<f64>,
    },
}

/// How the panels enter a scene.
#[derive(Clone, Debug)]
pub struct PanelUse {
    /// The modal file, relative to the scene.
    pub modal: String,
    /// All modes, or a list of mode numbers.
    pub modes: mbd::scene::ModesSpec,
    /// false: the `flexibility = false` effect (rigid panels of the same mass properties).
    pub flexible: bool,
    /// Some: integrate with the error-controlled implicit method (static modes), else
    /// with dopri5 at `[simulation]`'s tolerances.
    pub implicit: Option<Implicit>,
    /// The panel's mass (for the cable pretension of the ground test).
    pub mass: f64,
    /// FE x of the root (R1, R2) and tip (R3, R4) hinge nodes (the fittings' centroids):
    /// the hinge lines.
    pub root_x: f64,
    pub tip_x: f64,
}

/// The names of a wing's hinge joints: `fold k, hinge h` (k = 0 main-yoke, 1 yoke-panel1,
/// 2 panel1-panel2; h = 0 lower, 1 upper).
pub fn hinge_name(wing: &str, k: usize, h: usize) -> String {
    format!("h{k}{h}_{wing}")
}

/// The stowed pose of one wing's bodies: fold k (0 main-yoke, 1 yoke-panel1, 2
/// panel1-panel2) turned back by its deploy angle about its hinge line, composed outward.
struct Wing {
    name: &'static str,
    /// +1 for wing a (+y), -1 for wing b.
    side: f64,
    /// Deployed hinge lines at y = side * hinge_y[k], x = 0.
    hinge_y: [f64; 3],
    /// Deployed y of each panel's FE origin (index 1, 2; 0 unused).
    origin_y: [f64; 3],
    poses: [Pose; 3],
}

impl Wing {
    fn new(c: &Config, p: &PanelUse, name: &'static str, side: f64) -> Self {
        let (hw, ly) = (c.main_body.half_width, c.yoke.length);
        // A panel's hinge lines are its fittings' centroids, p.root_x and p.tip_x along
        // its span.
        let hinge_y = [hw, hw + ly, hw + ly - p.root_x + p.tip_x];
        let origin_y = [0.0, hinge_y[1] - p.root_x, hinge_y[2] - p.root_x];
        let deploy = c.deploy();
        let hinges: Vec<_> = (0..3)
            .map(|k| {
                let point = Vector3::new(0.0, side * hinge_y[k], 0.0);
                (point, Vector3::z(), -deploy[k].to_radians())
            })
            .collect();
        let stowed = stow(&hinges);
        let poses = [stowed[0], stowed[1], stowed[2]];
        Self {
            name,
            side,
            hinge_y,
            origin_y,
            poses,
        }
    }

    /// The bodies outward from the main body: main, yoke, panel 1, panel 2.
    fn bodies(&self) -> [String; 4] {
        let w = self.name;
        [
            "main".into(),
            format!("yoke_{w}"),
            format!("panel1_{w}"),
            format!("panel2_{w}"),
        ]
    }

    /// The pose of the body inboard of fold k (the main body's is the identity).
    fn inboard(&self, k: usize) -> Pose {
        match k {
            0 => Pose::IDENTITY,
            _ => self.poses[k - 1],
        }
    }
}

/// The scene of `kind`, the panels as `p` says, `end_time` long (modal paths as in `p`).
pub fn scene(c: &Config, kind: Kind, p: &PanelUse, end_time: f64) -> mbd::scene::Scene {
    use mbd::scene::{EffectsSpec, Scene, SimulationSpec};
    let ground = matches!(kind, Kind::Ground { .. });
    let mut sim = SimulationSpec::new(end_time, c.simulation.output_step);
    sim = match p.implicit {
        Some(i) => sim
            .integrator(i.integrator.name())
            .adaptive(true)
            .tolerances(i.rtol, i.atol)
            .max_step(i.max_step),
        None => sim
            .tolerances(c.simulation.rtol, c.simulation.atol)
            .max_step(c.simulation.output_step),
    };
    let mut effects = EffectsSpec::default().flexibility(p.flexible);
    if ground {
        effects = effects.gravity([0.0, 0.0, -G]);
    }
    let mut s = Scene::new(sim).units(c.units.clone()).effects(effects);
    if p.flexible && c.stress.is_some() {
        s = s.stress_outputs(STRESS_BODIES);
    }
    let j = c.main_body.inertia;
    s = s.body(BodySpec::rigid(
        "main",
        c.main_body.mass,
        j.to_vec(),
        [0.0; 3],
    ));
    if let Kind::Ground { friction, .. } = kind {
        s = fixture(s, c, friction.is_some());
    }
    for (name, side) in [("a", 1.0f64), ("b", -1.0f64)] {
        let w = Wing::new(c, p, name, side);
        s = wing_bodies(s, c, p, &w);
        s = wing_hinges(s, c, ground, &w);
        if let Kind::Ground {
            cable_length,
            friction,
        } = kind
        {
            s = wing_cables(s, c, p, &w, cable_length);
            if let Some(mu) = friction {
                s = hinge_friction(s, c, &w, mu);
            }
        }
    }
    s
}

/// The ground test's fixture: the turntable (a platter on a revolute joint about the
/// vertical through the main body's centre, the main body fixed on it, with `friction`
/// the bearing's on that joint) or, without one, a fixed joint.
fn fixture(s: mbd::scene::Scene, c: &Config, friction: bool) -> mbd::scene::Scene {
    let v_eps = c
        .ground_test
        .hinge_friction
        .as_ref()
        .map_or(default_stiction_velocity(), |f| f.stiction_velocity);
    let Some(t) = &c.ground_test.turntable else {
        return s.joint(JointSpec::new("fixture", "fixed", "ground", "main").point([0.0; 3]));
    };
    let mut s = s
        .body(BodySpec::rigid(
            "turntable",
            t.mass,
            vec![t.inertia / 2.0, t.inertia / 2.0, t.inertia],
            [0.0; 3],
        ))
        .joint(
            JointSpec::new("turntable", "revolute", "ground", "turntable")
                .point([0.0; 3])
                .axis([0.0, 0.0, 1.0]),
        )
        .joint(JointSpec::new("fixture", "fixed", "turntable", "main").point([0.0; 3]));
    if friction && t.mu > 0.0 {
        s = s.force(
            ForceSpec::friction("turntable", t.mu)
                .name("friction_turntable")
                .radius(t.bearing_radius)
                .bearing_radius(t.bearing_radius)
                .stiction_velocity(v_eps),
        );
    }
    s
}

/// Coulomb friction `mu` in each of a wing's hinges (none for `mu = 0`).
fn hinge_friction(mut s: mbd::scene::Scene, c: &Config, w: &Wing, mu: f64) -> mbd::scene::Scene {
    let Some(f) = c.ground_test.hinge_friction.as_ref().filter(|_| mu > 0.0) else {
        return s;
    };
    for k in 0..3 {
        for h in 0..2 {
            let name = hinge_name(w.name, k, h);
            s = s.force(
                ForceSpec::friction(name.clone(), mu)
                    .name(format!("friction_{name}"))
                    .radius(f.pin_radius)
                    .stiction_velocity(f.stiction_velocity),
            );
        }
    }
    s
}

/// A wing's yoke (a bar along the wing, centre at deployed y = side (hw + ly / 2)) and
/// panels (FE x along side * y, FE y along z, FE z = side * x; FE origin at the root
/// edge's bottom corner), stowed.
fn wing_bodies(mut s: mbd::scene::Scene, c: &Config, p: &PanelUse, w: &Wing) -> mbd::scene::Scene {
    let (hw, ly, side) = (c.main_body.half_width, c.yoke.length, w.side);
    let names = w.bodies();
    let yk = w.poses[0];
    s = s.body(
        BodySpec::rigid(
            names[1].clone(),
            c.yoke.mass,
            c.yoke.inertia.to_vec(),
            v(&yk.apply(&Vector3::new(0.0, side * (hw + ly / 2.0), 0.0))),
        )
        .orientation(Pose::quaternion(&yk.rot)),
    );
    let fe = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
        side * Vector3::y(),
        Vector3::z(),
        side * Vector3::x(),
    ]));
    for k in 1..3 {
        let pk = w.poses[k];
        let origin = pk.apply(&Vector3::new(0.0, side * w.origin_y[k], -PANEL_EDGE / 2.0));
        let mut b = BodySpec::flexible(names[k + 1].clone(), &p.modal, v(&origin))
            .orientation(Pose::quaternion(&(pk.rot * fe)));
        b.modes = Some(p.modes.clone());
        s = s.body(b);
    }
    s
}

/// A wing's hinges (two per fold, revolute in orbit, cylindrical on the ground: the
/// bodies hang on cables), their springs (the torque table signed by the fold's deploy
/// direction) and one spring latch per fold at its design angle. Panel interfaces: R1/R2
/// on the root edge, R3/R4 on the tip.
fn wing_hinges(mut s: mbd::scene::Scene, c: &Config, ground: bool, w: &Wing) -> mbd::scene::Scene {
    let names = w.bodies();
    let deploy = c.deploy();
    for k in 0..3 {
        let inboard = w.inboard(k);
        let axis = inboard.rot * Vector3::z();
        let d = deploy[k];
        let mut rows: Vec<[f64; 2]> = c
            .hinge
            .torque_table
            .iter()
            .map(|r| [r[0] * d.signum(), r[1] * d.signum()])
            .collect();
        rows.sort_by(|a, b| a[0].total_cmp(&b[0]));
        for h in 0..2 {
            let name = hinge_name(w.name, k, h);
            let pnt = inboard.apply(&Vector3::new(0.0, w.side * w.hinge_y[k], c.hinge_z(h)));
            let kind = if ground { "cylindrical" } else { "revolute" };
            let on1 = (k == 2).then(|| format!("R{}", h + 3));
            let on2 = (k >= 1).then(|| format!("R{}", h + 1));
            s = s.joint(
                JointSpec::new(name.clone(), kind, names[k].clone(), names[k + 1].clone())
                    .point(v(&pnt))
                    .axis(v(&axis))
                    .interfaces(on1.as_deref(), on2.as_deref()),
            );
            s = s.force(
                ForceSpec::rsda(name.clone(), 0.0, c.hinge.damping)
                    .name(format!("spring_{name}"))
                    .torque_table(rows.clone()),
            );
        }
        s = s.latch(LatchSpec::spring(
            hinge_name(w.name, k, 0),
            d,
            c.hinge.latch_stiffness,
            c.hinge.latch_damping,
        ));
    }
    s
}

/// Ground test: each yoke and panel hangs from an anchor `cable_length` above its
/// deployed top, the cable's unstretched length set so that its vertical pull carries
/// the body's weight at t = 0.
fn wing_cables(
    mut s: mbd::scene::Scene,
    c: &Config,
    p: &PanelUse,
    w: &Wing,
    cable_length: f64,
) -> mbd::scene::Scene {
    let (hw, ly, side, half) = (
        c.main_body.half_width,
        c.yoke.length,
        w.side,
        PANEL_EDGE / 2.0,
    );
    let names = w.bodies();
    let hangs = [
        (
            1,
            Vector3::new(0.0, side * (hw + ly / 2.0), half),
            c.yoke.mass,
        ),
        (
            2,
            Vector3::new(0.0, side * (w.origin_y[1] + PANEL_SPAN / 2.0), half),
            p.mass,
        ),
        (
            3,
            Vector3::new(0.0, side * (w.origin_y[2] + PANEL_SPAN / 2.0), half),
            p.mass,
        ),
    ];
    for (b, top, mass) in hangs {
        let anchor = top + Vector3::new(0.0, 0.0, cable_length);
        let attach = w.poses[b - 1].apply(&top);
        let d = anchor - attach;
        let len = d.norm();
        let tension = mass * G * len / d[2];
        let l0 = len / (1.0 + tension / c.ground_test.cable_ea);
        s = s.force(
            ForceSpec::cable(names[b].clone(), v(&anchor), c.ground_test.cable_ea)
                .name(format!("cable_{}", names[b]))
                .point(v(&attach))
                .damping(c.ground_test.cable_damping)
                .length(l0),
        );
    }
    s
}

impl Config {
    /// Deploy angles (about +z, degrees): yoke +, panel 1 -, panel 2 + (zig-zag).
    pub fn deploy(&self) -> [f64; 3] {
        [self.fold.yoke, -self.fold.panel1, self.fold.panel2]
    }

    /// World z of hinge h on a panel edge (the panel's FE y centred on z = 0).
    pub fn hinge_z(&self, h: usize) -> f64 {
        self.panel.hinge_y[h] - PANEL_EDGE / 2.0
    }
}

pub use procedure::{LoadCase, COMPONENTS};

/// The panel's interfaces: the four hinge fittings (node sets `r1`..`r4`, rigid inserts),
/// R1, R2 on the root edge (FE y = hinge_y[0], [1]), R3, R4 on the tip.
pub fn interfaces() -> Vec<procedure::Interface> {
    (1..=4)
        .map(|k| procedure::Interface {
            name: format!("R{k}"),
            nodes: format!("r{k}"),
            spider: "rigid".into(),
        })
        .collect()
}

/// The panel's two hinge edges, the root (R1, R2) and the tip (R3, R4).
pub fn edges() -> Vec<procedure::Edge> {
    [("root", ["R1", "R2"]), ("tip", ["R3", "R4"])]
        .into_iter()
        .map(|(name, [a, b])| procedure::Edge {
            name: name.into(),
            interfaces: [a.into(), b.into()],
        })
        .collect()
}

/// The paper's Table-1 load cases on the panel's edges for the components `chosen`
/// ([`procedure::table1_cases`]; the hinge-axis rotation RY is held, see there).
pub fn table1_cases(chosen: &[usize]) -> Vec<LoadCase> {
    procedure::table1_cases(&edges(), chosen)
}

/// The panel's body file (BODY.toml) for `normal` fixed-interface modes and `cases`.
pub fn body_file(model: &str, normal: usize, cases: &[LoadCase]) -> String {
    procedure::body_file(model, &interfaces(), normal, cases)
}

/// The satellite as the procedure's input: the panel (its model, the four hinge fittings,
/// two edges), the four panel hinge pairs ranked (wing a and b, folds 1 and 2), the
/// first hinge h10_a on panel1_a and the main body's yaw monitored, the orbit deployment
/// as the primary scene, a ground test per cable length as final cases.
pub fn procedure(
    c: &Config,
    model_file: &Path,
    normal_modes: usize,
    end_time: f64,
) -> procedure::Procedure {
    let mut ranked = Vec::new();
    for wing in ["a", "b"] {
        for fold in [1usize, 2] {
            ranked.push(procedure::ReactionGroup {
                joints: format!(
                    "{}+{}",
                    hinge_name(wing, fold, 0),
                    hinge_name(wing, fold, 1)
                ),
                body: format!("panel{fold}_{wing}"),
            });
        }
    }
    let final_cases = c
        .ground_test
        .cable_lengths
        .iter()
        .map(|len| {
            let tag = format!("{:.0}m", len * 0.0254);
            procedure::FinalCase {
                name: format!("ground_{tag}"),
                label: tag,
            }
        })
        .collect();
    procedure::Procedure {
        flexible: procedure::FlexibleModel {
            name: "panel".into(),
            model_file: model_file.to_path_buf(),
            interfaces: interfaces(),
            edges: edges(),
            normal_modes,
            stress: c.stress.as_ref().map(|_| "all".to_string()),
        },
        ranked,
        monitor: procedure::Monitor {
            joint: hinge_name("a", 1, 0),
            group: format!("{}+{}", hinge_name("a", 1, 0), hinge_name("a", 1, 1)),
            body: "panel1_a".into(),
            yaw_body: "main".into(),
        },
        primary: "orbit".into(),
        latches: 6,
        latch_hint:
            "check [hinge] torque_table against [fold], or give a longer simulation.end_time".into(),
        end_time,
        thresholds: procedure::Thresholds {
            static_threshold: c.pipeline.static_threshold,
            convergence_modes: c.pipeline.convergence_modes.clone(),
            convergence_tolerance: c.pipeline.convergence_tolerance,
            convergence_criterion: c.pipeline.criterion(),
            convergence_window: c.pipeline.convergence_window,
            frequency_cutoff: c.pipeline.frequency_cutoff,
            implicit: c.pipeline.implicit(),
        },
        final_cases,
    }
}

/// The satellite's scenes for the procedure: the orbit deployment (primary) and the
/// ground tests (final cases, one per cable length).
pub struct Scenes<'a> {
    pub config: &'a Config,
    pub end_time: f64,
}

impl procedure::Scenes for Scenes<'_> {
    fn scene(&self, case: procedure::Case, f: &procedure::FlexUse) -> mbd::scene::Scene {
        let kind = match case {
            procedure::Case::Primary => Kind::Orbit,
            procedure::Case::Final(k) => Kind::Ground {
                cable_length: self.config.ground_test.cable_lengths[k],
                friction: None,
            },
        };
        scene(self.config, kind, &PanelUse::of(f), self.end_time)
    }
}

impl PanelUse {
    /// The panels as the procedure's `f` gives them (the hinge lines from the body's R1
    /// and R3 interface nodes).
    pub fn of(f: &procedure::FlexUse) -> Self {
        let x = |name: &str| f.body.interface(name).map_or(f64::NAN, |i| i.position[0]);
        Self {
            modal: f.modal.clone(),
            modes: f.modes.clone(),
            flexible: f.flexible,
            implicit: f.implicit,
            mass: f.body.invariants.mass,
            root_x: x("R1"),
            tip_x: x("R3"),
        }
    }
}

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

use crate::util::AnyResult;
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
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
    #[serde(skip)]
    pub dir: PathBuf,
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
    pub frequency_cutoff: f64,
    /// The runs with static modes (stages 6 and 7): sdirk2 with error control.
    #[serde(default = "default_static_rtol")]
    pub static_rtol: f64,
    #[serde(default = "default_static_atol")]
    pub static_atol: f64,
    #[serde(default = "default_static_max_step")]
    pub static_max_step: f64,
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
        Ok(c)
    }
}

/// Which scene.
#[derive(Clone, Copy, Debug)]
pub enum Kind {
    /// Free-floating, no gravity, revolute hinges.
    Orbit,
    /// Main body fixed, gravity, cylindrical hinges, bodies hung on cables of this length.
    Ground { cable_length: f64 },
}

/// How the panels enter a scene.
#[derive(Clone, Debug)]
pub struct PanelUse {
    /// The modal file, relative to the scene.
    pub modal: String,
    /// `"all"` or a TOML list of mode numbers.
    pub modes: String,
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

/// A rigid transform x -> rot x + trans.
#[derive(Clone, Copy)]
struct Pose {
    rot: Rotation3<f64>,
    trans: Vector3<f64>,
}

impl Pose {
    fn apply(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.rot * x + self.trans
    }
}

fn v(x: &Vector3<f64>) -> String {
    format!("[{:.9}, {:.9}, {:.9}]", x[0], x[1], x[2])
}

fn quat(r: &Rotation3<f64>) -> String {
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(r);
    let q = if q.w < 0.0 {
        -q.into_inner()
    } else {
        q.into_inner()
    };
    format!("[{:.12}, {:.12}, {:.12}, {:.12}]", q.w, q.i, q.j, q.k)
}

/// The names of a wing's hinge joints: `fold k, hinge h` (k = 0 main-yoke, 1 yoke-panel1,
/// 2 panel1-panel2; h = 0 lower, 1 upper).
pub fn hinge_name(wing: &str, k: usize, h: usize) -> String {
    format!("h{k}{h}_{wing}")
}

/// The scene text.
pub fn scene(c: &Config, kind: Kind, p: &PanelUse, end_time: f64) -> String {
    let z = Vector3::z();
    let ground = matches!(kind, Kind::Ground { .. });
    let (integrator, rtol, atol, max_step) = match p.implicit {
        Some(i) => (
            "integrator = \"sdirk2\"\nadaptive = true\n",
            i.rtol,
            i.atol,
            i.max_step,
        ),
        None => (
            "",
            c.simulation.rtol,
            c.simulation.atol,
            c.simulation.output_step,
        ),
    };
    let mut s = format!(
        "units = \"{}\"\n[simulation]\nend_time = {end_time}\noutput_step = {}\n{integrator}rtol = {rtol:e}\natol = {atol:e}\nmax_step = {max_step}\n[effects]\nflexibility = {}\n{}",
        c.units,
        c.simulation.output_step,
        p.flexible,
        if ground { format!("gravity = [0.0, 0.0, {}]\n", -G) } else { String::new() }
    );
    let j = c.main_body.inertia;
    s += &format!("[[body]]\nname = \"main\"\nmass = {}\ninertia = [{}, {}, {}]\nposition = [0.0, 0.0, 0.0]\n", c.main_body.mass, j[0], j[1], j[2]);
    if ground {
        s += "[[joint]]\nname = \"fixture\"\nkind = \"fixed\"\nbody1 = \"ground\"\nbody2 = \"main\"\npoint = [0.0, 0.0, 0.0]\n";
    }
    let hw = c.main_body.half_width;
    let ly = c.yoke.length;
    let half = PANEL_EDGE / 2.0;
    let hinge_z = [c.hinge_z(0), c.hinge_z(1)];
    // Deploy angles (about +z): yoke +, panel 1 -, panel 2 + (zig-zag).
    let deploy = [c.fold.yoke, -c.fold.panel1, c.fold.panel2];
    for (wing, side) in [("a", 1.0f64), ("b", -1.0f64)] {
        // Hinge lines (deployed) at y = side * hinge_y[k], x = 0; a panel's hinge lines are
        // its fittings' centroids, p.root_x and p.tip_x along its span.
        let hinge_y = [hw, hw + ly, hw + ly - p.root_x + p.tip_x];
        let origin_y = [0.0, hinge_y[1] - p.root_x, hinge_y[2] - p.root_x];
        // Stowed pose of each body: turn every fold back by its deploy angle.
        let mut pose = Pose {
            rot: Rotation3::identity(),
            trans: Vector3::zeros(),
        };
        let mut poses = Vec::new();
        for k in 0..3 {
            let c_w = pose.apply(&Vector3::new(0.0, side * hinge_y[k], 0.0));
            let axis = Unit::new_normalize(pose.rot * z);
            let r = Rotation3::from_axis_angle(&axis, -deploy[k].to_radians());
            pose = Pose {
                rot: r * pose.rot,
                trans: r * (pose.trans - c_w) + c_w,
            };
            poses.push(pose);
        }
        // Yoke: a bar along the wing, centre at deployed y = side (hw + ly / 2).
        let yk = poses[0];
        s += &format!(
            "[[body]]\nname = \"yoke_{wing}\"\nmass = {}\ninertia = [{}, {}, {}]\nposition = {}\norientation = {}\n",
            c.yoke.mass, c.yoke.inertia[0], c.yoke.inertia[1], c.yoke.inertia[2],
            v(&yk.apply(&Vector3::new(0.0, side * (hw + ly / 2.0), 0.0))), quat(&yk.rot)
        );
        // Panels: FE x along side * y, FE y along z, FE z = side * x; FE origin at the
        // root edge's bottom corner.
        let fe = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
            side * Vector3::y(),
            Vector3::z(),
            side * Vector3::x(),
        ]));
        for k in 1..3 {
            let pk = poses[k];
            s += &format!(
                "[[body]]\nname = \"panel{k}_{wing}\"\nkind = \"flexible\"\nmodal = \"{}\"\nmodes = {}\nposition = {}\norientation = {}\n",
                p.modal, p.modes,
                v(&pk.apply(&Vector3::new(0.0, side * origin_y[k], -half))),
                quat(&(pk.rot * fe))
            );
        }
        // Hinges, RSDAs, latches.
        let names = [
            "main".to_string(),
            format!("yoke_{wing}"),
            format!("panel1_{wing}"),
            format!("panel2_{wing}"),
        ];
        for k in 0..3 {
            let inboard = if k == 0 {
                Pose {
                    rot: Rotation3::identity(),
                    trans: Vector3::zeros(),
                }
            } else {
                poses[k - 1]
            };
            let axis = inboard.rot * z;
            let d = deploy[k];
            for (h, zh) in hinge_z.iter().enumerate() {
                let pnt = inboard.apply(&Vector3::new(0.0, side * hinge_y[k], *zh));
                let mut joint = format!(
                    "[[joint]]\nname = \"{}\"\nkind = \"{}\"\nbody1 = \"{}\"\nbody2 = \"{}\"\npoint = {}\naxis = {}\n",
                    hinge_name(wing, k, h),
                    if ground { "cylindrical" } else { "revolute" },
                    names[k], names[k + 1], v(&pnt), v(&axis)
                );
                // Panel interfaces: R1/R2 on the root edge (FE y = hinge_y[0] / [1]), R3/R4 on the tip.
                if k >= 1 {
                    joint += &format!("interface2 = \"R{}\"\n", h + 1);
                }
                if k == 2 {
                    joint += &format!("interface1 = \"R{}\"\n", h + 3);
                }
                s += &joint;
                let mut rows: Vec<(f64, f64)> = c
                    .hinge
                    .torque_table
                    .iter()
                    .map(|r| (r[0] * d.signum(), r[1] * d.signum()))
                    .collect();
                rows.sort_by(|a, b| a.0.total_cmp(&b.0));
                let table: Vec<String> = rows.iter().map(|(a, t)| format!("[{a}, {t}]")).collect();
                s += &format!(
                    "[[force]]\nkind = \"rsda\"\nname = \"spring_{}\"\njoint = \"{}\"\ndamping = {}\ntorque_table = [{}]\n",
                    hinge_name(wing, k, h), hinge_name(wing, k, h), c.hinge.damping, table.join(", ")
                );
            }
            s += &format!(
                "[[latch]]\njoint = \"{}\"\nangle_deg = {d}\nkind = \"spring\"\nstiffness = {:e}\ndamping = {}\n",
                hinge_name(wing, k, 0), c.hinge.latch_stiffness, c.hinge.latch_damping
            );
        }
        // Ground test: each yoke and panel hangs from an anchor above its deployed top.
        if let Kind::Ground { cable_length } = kind {
            let hangs = [
                (
                    names[1].clone(),
                    poses[0],
                    Vector3::new(0.0, side * (hw + ly / 2.0), half),
                    c.yoke.mass,
                ),
                (
                    names[2].clone(),
                    poses[1],
                    Vector3::new(0.0, side * (origin_y[1] + PANEL_SPAN / 2.0), half),
                    p.mass,
                ),
                (
                    names[3].clone(),
                    poses[2],
                    Vector3::new(0.0, side * (origin_y[2] + PANEL_SPAN / 2.0), half),
                    p.mass,
                ),
            ];
            for (body, pose, top, mass) in hangs {
                let anchor = top + Vector3::new(0.0, 0.0, cable_length);
                let attach = pose.apply(&top);
                let d = anchor - attach;
                let len = d.norm();
                // Unstretched length: the wire's vertical pull carries the weight at t = 0.
                let tension = mass * G * len / d[2];
                let l0 = len / (1.0 + tension / c.ground_test.cable_ea);
                s += &format!(
                    "[[force]]\nkind = \"cable\"\nname = \"cable_{body}\"\nbody = \"{body}\"\npoint = {}\nanchor = {}\nea = {}\ndamping = {}\nlength = {l0:.9}\n",
                    v(&attach), v(&anchor), c.ground_test.cable_ea, c.ground_test.cable_damping
                );
            }
        }
    }
    s
}

impl Config {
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
            frequency_cutoff: c.pipeline.frequency_cutoff,
            implicit: Implicit {
                rtol: c.pipeline.static_rtol,
                atol: c.pipeline.static_atol,
                max_step: c.pipeline.static_max_step,
            },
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
    fn scene(&self, case: procedure::Case, f: &procedure::FlexUse) -> String {
        let kind = match case {
            procedure::Case::Primary => Kind::Orbit,
            procedure::Case::Final(k) => Kind::Ground {
                cable_length: self.config.ground_test.cable_lengths[k],
            },
        };
        let x = |name: &str| f.body.interface(name).map_or(f64::NAN, |i| i.position[0]);
        let p = PanelUse {
            modal: f.modal.clone(),
            modes: f.modes.clone(),
            flexible: f.flexible,
            implicit: f.implicit,
            mass: f.body.invariants.mass,
            root_x: x("R1"),
            tip_x: x("R3"),
        };
        scene(self.config, kind, &p, self.end_time)
    }
}

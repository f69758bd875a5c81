//! Random scenes and the invariants every run of them must satisfy (docs/scene-fuzzing.md).
//!
//! A scene is generated from a sequence of choices ([`Choices`]): each `u64` picks one
//! option, a missing one counts as zero, and zero always picks the simplest option (one
//! body, no force, rigid, default effects, the lower end of a range). A failing sequence
//! therefore shrinks into a simpler scene by deleting choices and making them smaller:
//! proptest does that in `tests/scene_properties.rs`, [`shrink`] in
//! `cargo xtask fuzz-scenes`.
//!
//! [`generate`] builds one [`Case`] of a [`Family`] (chains, four-bars, free-floating
//! systems, fixed structures in static equilibrium) from the few flexible bodies of a
//! [`Library`]; [`check`] runs it with every integrator ([`INTEGRATORS`]) and tests the
//! invariants.

use crate::mbd;
use mbd::scene::Scene;
use mbd::simulate::Settings;
use nalgebra::{Matrix3, Vector3, Vector4};
use std::fmt::Write as _;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

// ------------------------------------------------------------------------------------
// Choices

/// The choice sequence a scene is generated from.
pub struct Choices<'a> {
    data: &'a [u64],
    pos: usize,
}

impl<'a> Choices<'a> {
    pub fn new(data: &'a [u64]) -> Self {
        Self { data, pos: 0 }
    }
    /// How many choices the generator read (beyond the sequence's end they are zero).
    pub fn used(&self) -> usize {
        self.pos
    }
    fn raw(&mut self) -> u64 {
        let v = self.data.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        v
    }
    /// One of `0..n` (0 for a zero choice).
    pub fn below(&mut self, n: usize) -> usize {
        (self.raw() % n.max(1) as u64) as usize
    }
    /// In [0, 1) (0 for a zero choice).
    pub fn unit(&mut self) -> f64 {
        (self.raw() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// In [lo, hi), rounded to 4 significant digits (readable minimal cases).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        r4(lo + (hi - lo) * self.unit())
    }
    /// Log-uniform in [lo, hi), 4 significant digits.
    pub fn log(&mut self, lo: f64, hi: f64) -> f64 {
        r4(lo * (hi / lo).powf(self.unit()))
    }
    /// True with probability `p` (false for a zero choice).
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() >= 1.0 - p
    }
}

/// `x` to 4 significant digits.
fn r4(x: f64) -> f64 {
    format!("{x:.3e}").parse().unwrap_or(x)
}

/// A random choice sequence of `len` values from `seed` (SplitMix64).
pub fn random_choices(seed: u64, len: usize) -> Vec<u64> {
    let mut s = seed;
    (0..len)
        .map(|_| {
            s = s.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^ (z >> 31)
        })
        .collect()
}

/// How many choices a scene reads at most (the generators stay well below).
pub const CHOICES: usize = 400;

// ------------------------------------------------------------------------------------
// The flexible bodies

/// One reduced flexible body of the library.
pub struct LibBody {
    /// File name of its `.modal` file in [`Library::dir`].
    pub file: String,
    pub modal: modes::modal_file::ModalBody,
    /// The interface a chain attaches to first, and where the body's far end is: an
    /// interface, or (`None`) a point of the body frame.
    pub start: &'static str,
    pub end: Option<&'static str>,
    /// Far end in the FE frame.
    pub end_position: [f64; 3],
    /// Whether chains may continue past this body (its far end is an interface).
    pub can_continue: bool,
}

impl LibBody {
    pub fn interface_position(&self, name: &str) -> [f64; 3] {
        self.modal
            .interface(name)
            .expect("library interface")
            .position
    }
    /// Whether active mode `a` (0-based in the file) moves interface `name`.
    pub fn moves(&self, a: usize, name: &str) -> bool {
        let i = self.modal.interface(name).expect("library interface");
        let scale = self
            .modal
            .interfaces
            .iter()
            .flat_map(|i| i.rows.iter().flatten())
            .fold(1e-300f64, |m, v| m.max(v.abs()));
        i.rows[a].iter().any(|v| v.abs() > 1e-9 * scale)
    }
}

/// The flexible bodies scenes draw from, reduced once into `dir`.
pub struct Library {
    pub dir: PathBuf,
    pub bodies: Vec<LibBody>,
}

const ALUMINIUM: &str = "kind = \"isotropic\"\nE = 7.0e10\nnu = 0.3\ndensity = 2700.0\n";

/// The issue-21 strip: 1 m x 20 mm x 2 mm, 50 x 2 shells, root edge a rigid spider,
/// eight fixed-interface modes (slender: first mode 1.6 Hz, in-plane bending at 19.5 Hz).
pub const STRIP_MODEL: &str = "units = \"SI\"\n[mesh]\nrect = { lx = 1.0, ly = 0.02, nx = 50, ny = 2 }\n[[section]]\nelements = \"all\"\nkind = \"isotropic\"\nE = 7.0e10\nnu = 0.3\ndensity = 2700.0\nthickness = 0.002\n";
pub const STRIP_BODY: &str = "model = \"strip.toml\"\n[[interface]]\nname = \"root\"\nnodes = \"x0\"\nspider = \"rigid\"\n[normal_modes]\ncount = 8\n";

/// One library body: name, model file, body file, start interface, end interface (or
/// none), end point in the FE frame.
type LibDef = (
    &'static str,
    String,
    String,
    &'static str,
    Option<&'static str>,
    [f64; 3],
);

fn library_defs() -> Vec<LibDef> {
    vec![
        (
            "strip",
            STRIP_MODEL.to_string(),
            STRIP_BODY.to_string(),
            "root",
            None,
            [1.0, 0.01, 0.0],
        ),
        (
            // A link 0.5 x 0.05 x 0.005 m with rigid spiders at both ends: three
            // fixed-interface modes and the out-of-plane constraint modes of end b.
            "link",
            format!("units = \"SI\"\n[mesh]\nrect = {{ lx = 0.5, ly = 0.05, nx = 10, ny = 2 }}\n[[section]]\nelements = \"all\"\n{ALUMINIUM}thickness = 0.005\n"),
            {
                let mut s = "model = \"link.toml\"\n[[interface]]\nname = \"a\"\nnodes = \"x0\"\nspider = \"rigid\"\n[[interface]]\nname = \"b\"\nnodes = \"x1\"\nspider = \"rigid\"\n[normal_modes]\ncount = 3\n".to_string();
                for k in [2, 3, 4] {
                    let mut row = ["\"fixed\""; 6];
                    row[k] = "\"unit\"";
                    let _ = write!(s, "[[static_mode]]\nkind = \"constraint\"\nb = [{}]\n", row.join(", "));
                }
                s
            },
            "a",
            Some("b"),
            [0.5, 0.025, 0.0],
        ),
        (
            // A free-free panel 0.4 x 0.3 x 3 mm, spiders at both short edges: its four
            // lowest elastic free-interface modes (the six rigid ones removed).
            "panel",
            format!("units = \"SI\"\n[mesh]\nrect = {{ lx = 0.4, ly = 0.3, nx = 8, ny = 6 }}\n[[section]]\nelements = \"all\"\n{ALUMINIUM}thickness = 0.003\n"),
            "model = \"panel.toml\"\n[[interface]]\nname = \"e\"\nnodes = \"x0\"\nspider = \"rigid\"\n[[interface]]\nname = \"f\"\nnodes = \"x1\"\nspider = \"rigid\"\n[normal_modes]\ncount = 10\ninterfaces = \"free\"\n".to_string(),
            "e",
            Some("f"),
            [0.4, 0.15, 0.0],
        ),
    ]
}

impl Library {
    /// Writes the models and body files into `dir` and reduces each to a `.modal` file.
    pub fn prepare(dir: &Path) -> Result<Self, String> {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let mut bodies = Vec::new();
        for (name, model, body, start, end, end_position) in library_defs() {
            let w = |f: String, text: &str| {
                std::fs::write(dir.join(&f), text).map_err(|e| format!("{f}: {e}"))
            };
            w(format!("{name}.toml"), &model)?;
            w(format!("{name}.body.toml"), &body)?;
            let spec = modes::BodySpec::from_file(dir.join(format!("{name}.body.toml")))
                .map_err(|e| e.to_string())?;
            let r = modes::reduce(&spec).map_err(|e| e.to_string())?;
            let file = format!("{name}.modal");
            modes::modal_file::codec::write(&dir.join(&file), &r.body)
                .map_err(|e| e.to_string())?;
            bodies.push(LibBody {
                file,
                modal: r.body,
                start,
                end,
                end_position,
                can_continue: end.is_some(),
            });
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            bodies,
        })
    }
}

// ------------------------------------------------------------------------------------
// Scenes as values

#[derive(Clone, Debug)]
pub struct Sim {
    pub end_time: f64,
    pub output_step: f64,
    pub integrator: String,
    pub adaptive: bool,
    pub rtol: f64,
    pub atol: f64,
    /// `baumgarte_alpha = baumgarte_beta` (1/s); `None`: the scene default.
    pub baumgarte: Option<f64>,
}

#[derive(Clone, Debug)]
pub enum Kind {
    /// Mass and inertia `[Ixx, Iyy, Izz, Ixy, Iyz, Izx]` about the centre of mass.
    Rigid { mass: f64, inertia: [f64; 6] },
    Flexible {
        /// Index into [`Library::bodies`].
        lib: usize,
        /// `None` = "all"; else 1-based mode numbers.
        modes: Option<Vec<usize>>,
        damping: Option<Vec<f64>>,
        eta: Vec<f64>,
        eta_dot: Vec<f64>,
    },
}

#[derive(Clone, Debug)]
pub struct Body {
    pub name: String,
    pub kind: Kind,
    /// Rigid: the centre of mass; flexible: the FE origin (world).
    pub position: [f64; 3],
    pub orientation: [f64; 4],
    pub velocity: [f64; 3],
    pub angular_velocity: [f64; 3],
}

#[derive(Clone, Debug)]
pub struct Joint {
    pub name: String,
    pub kind: &'static str,
    pub body1: String,
    pub body2: String,
    pub point: [f64; 3],
    pub interface1: Option<String>,
    pub interface2: Option<String>,
    pub axis: [f64; 3],
    pub axis2: Option<[f64; 3]>,
    pub driver: Option<[f64; 3]>,
}

/// Where a force element's end sits: a world point at t = 0 (on the body frame) or an
/// interface of a flexible body.
#[derive(Clone, Debug)]
pub enum End {
    Point([f64; 3]),
    Interface(String),
}

#[derive(Clone, Debug)]
pub enum Force {
    /// Joint friction (`kind = "friction"`); `radius` for revolute and cylindrical joints.
    Friction {
        joint: String,
        mu: f64,
        radius: Option<f64>,
        stiction_velocity: f64,
        damping: f64,
    },
    Rsda {
        joint: String,
        stiffness: f64,
        damping: f64,
        angle0_deg: f64,
        table: Option<Vec<[f64; 2]>>,
    },
    Tsda {
        body1: String,
        end1: End,
        body2: String,
        end2: End,
        stiffness: f64,
        damping: f64,
        free_length: Option<f64>,
        actuator: f64,
    },
    Cable {
        body: String,
        end: End,
        anchor: [f64; 3],
        ea: f64,
        length: Option<f64>,
        damping: f64,
    },
}

#[derive(Clone, Debug)]
pub struct Latch {
    pub joint: String,
    pub angle_deg: f64,
    pub kinematic: bool,
    pub stiffness: f64,
    pub damping: f64,
}

#[derive(Clone, Debug)]
pub struct SceneDesc {
    pub sim: Sim,
    pub gravity: Option<[f64; 3]>,
    pub flexibility: Option<bool>,
    pub second_order: Option<bool>,
    pub bodies: Vec<Body>,
    pub joints: Vec<Joint>,
    pub forces: Vec<Force>,
    pub latches: Vec<Latch>,
    /// A deliberate mistake the scene carries: `(what, key)`, and the set-up error must
    /// name `key`.
    pub mistake: Option<(&'static str, &'static str)>,
}

/// `x` as TOML (shortest round-trip form: the file holds exactly the generated value).
fn f(x: f64) -> String {
    format!("{x:?}")
}
fn v<const N: usize>(x: &[f64; N]) -> String {
    format!(
        "[{}]",
        x.iter().map(|a| f(*a)).collect::<Vec<_>>().join(", ")
    )
}
fn list(x: &[f64]) -> String {
    format!(
        "[{}]",
        x.iter().map(|a| f(*a)).collect::<Vec<_>>().join(", ")
    )
}

impl SceneDesc {
    /// The scene file (modal files relative to [`Library::dir`]).
    pub fn to_toml(&self, lib: &Library) -> String {
        let mut s = String::new();
        let m = &self.sim;
        let _ = writeln!(
            s,
            "[simulation]\nend_time = {}\noutput_step = {}\nintegrator = \"{}\"\nrtol = {}\natol = {}",
            f(m.end_time),
            f(m.output_step),
            m.integrator,
            f(m.rtol),
            f(m.atol)
        );
        if m.adaptive {
            s += "adaptive = true\n";
        }
        if let Some(b) = m.baumgarte {
            let _ = writeln!(s, "baumgarte_alpha = {}\nbaumgarte_beta = {}", f(b), f(b));
        }
        let mut e = String::new();
        if let Some(g) = &self.gravity {
            let _ = writeln!(e, "gravity = {}", v(g));
        }
        if let Some(x) = self.flexibility {
            let _ = writeln!(e, "flexibility = {x}");
        }
        if let Some(x) = self.second_order {
            let _ = writeln!(e, "second_order_coupling = {x}");
        }
        if !e.is_empty() {
            s += "[effects]\n";
            s += &e;
        }
        for b in &self.bodies {
            let _ = writeln!(s, "[[body]]\nname = \"{}\"", b.name);
            match &b.kind {
                Kind::Rigid { mass, inertia } => {
                    let _ = writeln!(s, "mass = {}\ninertia = {}", f(*mass), v(inertia));
                }
                Kind::Flexible {
                    lib: k,
                    modes,
                    damping,
                    eta,
                    eta_dot,
                } => {
                    let _ = writeln!(
                        s,
                        "kind = \"flexible\"\nmodal = \"{}\"",
                        lib.bodies[*k].file
                    );
                    if let Some(ms) = modes {
                        let l: Vec<String> = ms.iter().map(|x| x.to_string()).collect();
                        let _ = writeln!(s, "modes = [{}]", l.join(", "));
                    }
                    match damping {
                        Some(d) if d.len() == 1 => {
                            let _ = writeln!(s, "damping_ratio = {}", f(d[0]));
                        }
                        Some(d) => {
                            let _ = writeln!(s, "damping_ratio = {}", list(d));
                        }
                        None => {}
                    }
                    if eta.iter().any(|x| *x != 0.0) {
                        let _ = writeln!(s, "modal_coordinates = {}", list(eta));
                    }
                    if eta_dot.iter().any(|x| *x != 0.0) {
                        let _ = writeln!(s, "modal_velocities = {}", list(eta_dot));
                    }
                }
            }
            let _ = writeln!(s, "position = {}", v(&b.position));
            if b.orientation != [1.0, 0.0, 0.0, 0.0] {
                let _ = writeln!(s, "orientation = {}", v(&b.orientation));
            }
            if b.velocity != [0.0; 3] {
                let _ = writeln!(s, "velocity = {}", v(&b.velocity));
            }
            if b.angular_velocity != [0.0; 3] {
                let _ = writeln!(s, "angular_velocity = {}", v(&b.angular_velocity));
            }
        }
        for j in &self.joints {
            let _ = writeln!(
                s,
                "[[joint]]\nname = \"{}\"\nkind = \"{}\"\nbody1 = \"{}\"\nbody2 = \"{}\"",
                j.name, j.kind, j.body1, j.body2
            );
            // Where an interface gives the point, the scene takes it from there.
            if j.interface1.is_none() && j.interface2.is_none() {
                let _ = writeln!(s, "point = {}", v(&j.point));
            }
            if let Some(i) = &j.interface1 {
                let _ = writeln!(s, "interface1 = \"{i}\"");
            }
            if let Some(i) = &j.interface2 {
                let _ = writeln!(s, "interface2 = \"{i}\"");
            }
            if !matches!(j.kind, "spherical" | "fixed") {
                let _ = writeln!(s, "axis = {}", v(&j.axis));
            }
            if let Some(a) = &j.axis2 {
                let _ = writeln!(s, "axis2 = {}", v(a));
            }
            if let Some(d) = &j.driver {
                let _ = writeln!(s, "driver = {}", v(d));
            }
        }
        let end = |s: &mut String, key: &str, e: &End| match e {
            End::Point(p) => {
                let _ = writeln!(s, "point{key} = {}", v(p));
            }
            End::Interface(i) => {
                let _ = writeln!(s, "interface{key} = \"{i}\"");
            }
        };
        for fe in &self.forces {
            match fe {
                Force::Friction {
                    joint,
                    mu,
                    radius,
                    stiction_velocity,
                    damping,
                } => {
                    let _ = writeln!(
                        s,
                        "[[force]]\nkind = \"friction\"\njoint = \"{joint}\"\nmu = {}\nstiction_velocity = {}\ndamping = {}",
                        f(*mu),
                        f(*stiction_velocity),
                        f(*damping)
                    );
                    if let Some(r) = radius {
                        let _ = writeln!(s, "radius = {}", f(*r));
                    }
                }
                Force::Rsda {
                    joint,
                    stiffness,
                    damping,
                    angle0_deg,
                    table,
                } => {
                    let _ = writeln!(
                        s,
                        "[[force]]\nkind = \"rsda\"\njoint = \"{joint}\"\nstiffness = {}\ndamping = {}\nangle0_deg = {}",
                        f(*stiffness),
                        f(*damping),
                        f(*angle0_deg)
                    );
                    if let Some(t) = table {
                        let rows: Vec<String> = t.iter().map(v).collect();
                        let _ = writeln!(s, "torque_table = [{}]", rows.join(", "));
                    }
                }
                Force::Tsda {
                    body1,
                    end1,
                    body2,
                    end2,
                    stiffness,
                    damping,
                    free_length,
                    actuator,
                } => {
                    let _ = writeln!(
                        s,
                        "[[force]]\nkind = \"tsda\"\nbody1 = \"{body1}\"\nbody2 = \"{body2}\"\nstiffness = {}\ndamping = {}\nactuator = {}",
                        f(*stiffness),
                        f(*damping),
                        f(*actuator)
                    );
                    end(&mut s, "1", end1);
                    end(&mut s, "2", end2);
                    if let Some(l) = free_length {
                        let _ = writeln!(s, "free_length = {}", f(*l));
                    }
                }
                Force::Cable {
                    body,
                    end: e,
                    anchor,
                    ea,
                    length,
                    damping,
                } => {
                    let _ = writeln!(
                        s,
                        "[[force]]\nkind = \"cable\"\nbody = \"{body}\"\nanchor = {}\nea = {}\ndamping = {}",
                        v(anchor),
                        f(*ea),
                        f(*damping)
                    );
                    end(&mut s, "", e);
                    if let Some(l) = length {
                        let _ = writeln!(s, "length = {}", f(*l));
                    }
                }
            }
        }
        for l in &self.latches {
            let _ = writeln!(
                s,
                "[[latch]]\njoint = \"{}\"\nangle_deg = {}\nkind = \"{}\"",
                l.joint,
                f(l.angle_deg),
                if l.kinematic { "kinematic" } else { "spring" }
            );
            if !l.kinematic {
                let _ = writeln!(
                    s,
                    "stiffness = {}\ndamping = {}",
                    f(l.stiffness),
                    f(l.damping)
                );
            }
        }
        s
    }

    /// Whether any flexible body is present.
    pub fn has_flexible(&self) -> bool {
        self.bodies
            .iter()
            .any(|b| matches!(b.kind, Kind::Flexible { .. }))
    }

    /// No joint, force or gravity from outside the system: total linear and angular
    /// momentum are conserved.
    pub fn free_of_external_loads(&self) -> bool {
        self.gravity.is_none()
            && self
                .joints
                .iter()
                .all(|j| j.body1 != "ground" && j.body2 != "ground")
            && self.forces.iter().all(|fe| match fe {
                Force::Cable { .. } => false,
                Force::Tsda { body1, body2, .. } => body1 != "ground" && body2 != "ground",
                Force::Rsda { .. } | Force::Friction { .. } => true,
            })
    }

    /// No driver: only springs, gravity and dampers act, so kinetic + potential +
    /// dissipated energy is constant (up to kinematic latch impacts, which only lose).
    pub fn conservative_or_dissipative(&self) -> bool {
        self.joints.iter().all(|j| j.driver.is_none())
    }
}

// ------------------------------------------------------------------------------------
// Geometry

type V3 = Vector3<f64>;

fn quat_mul(a: &Vector4<f64>, b: &Vector4<f64>) -> Vector4<f64> {
    Vector4::new(
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    )
}

fn axis_angle(axis: &V3, angle: f64) -> Vector4<f64> {
    let a = axis.normalize() * (0.5 * angle).sin();
    Vector4::new((0.5 * angle).cos(), a[0], a[1], a[2])
}

/// A unit quaternion that the scene reader's normalisation leaves bit for bit unchanged,
/// so a rigid twin built from it starts in exactly the same state.
fn exact_unit(q: &Vector4<f64>) -> Vector4<f64> {
    let mut p = q / q.norm();
    for _ in 0..8 {
        let n = p / p.norm();
        if n == p {
            return p;
        }
        p = n;
    }
    p
}

fn random_direction(c: &mut Choices) -> V3 {
    // Zero choices give +z.
    let z = 1.0 - 2.0 * c.range(0.0, 1.0);
    let phi = c.range(0.0, std::f64::consts::TAU);
    let r = (1.0 - z * z).max(0.0).sqrt();
    V3::new(r * phi.cos(), r * phi.sin(), z).normalize()
}

fn random_orientation(c: &mut Choices) -> Vector4<f64> {
    if !c.chance(0.8) {
        return Vector4::new(1.0, 0.0, 0.0, 0.0);
    }
    let axis = random_direction(c);
    let angle = c.range(-std::f64::consts::PI, std::f64::consts::PI);
    exact_unit(&axis_angle(&axis, angle))
}

fn a3(x: &V3) -> [f64; 3] {
    [x[0], x[1], x[2]]
}
fn a4(x: &Vector4<f64>) -> [f64; 4] {
    [x[0], x[1], x[2], x[3]]
}
fn rot(q: &[f64; 4]) -> Matrix3<f64> {
    mbd::kinematics::rotation(&Vector4::from(*q))
}

/// A unit vector perpendicular to `a`.
fn perpendicular(a: &V3, c: &mut Choices) -> V3 {
    let t = random_direction(c);
    let p = t - a * a.dot(&t);
    if p.norm() > 1e-3 {
        p.normalize()
    } else {
        mbd::kinematics::frame_from_axis(a).column(0).into_owned()
    }
}

// ------------------------------------------------------------------------------------
// Generation

/// What kind of mechanism a case is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Family {
    /// Open chains hanging from ground (one to four bodies, any joint kinds).
    Chain,
    /// Four-bar loops (RRRR, overconstrained; RSSR; RUSR).
    FourBar,
    /// Chains with no ground joint, no gravity, moving as one rigid body at t = 0.
    FreeFloating,
    /// Fixed structures under constant loads: static equilibrium from the start.
    Static,
}

pub const FAMILIES: [Family; 4] = [
    Family::Chain,
    Family::FourBar,
    Family::FreeFloating,
    Family::Static,
];

impl Family {
    pub fn name(self) -> &'static str {
        match self {
            Family::Chain => "chain",
            Family::FourBar => "four-bar",
            Family::FreeFloating => "free-floating",
            Family::Static => "static",
        }
    }
}

/// One generated case: the scene (with `dopri5`; [`check`] runs every integrator).
#[derive(Clone, Debug)]
pub struct Case {
    pub family: Family,
    pub scene: SceneDesc,
}

const JOINT_KINDS: [&str; 6] = [
    "revolute",
    "spherical",
    "cylindrical",
    "translational",
    "universal",
    "fixed",
];

/// A body of a chain in its local layout: kind and its two attachment points in body
/// axes (from the body origin: centre of mass or FE origin).
struct Link {
    kind: Kind,
    start: V3,
    end: V3,
    start_interface: Option<&'static str>,
    end_interface: Option<&'static str>,
}

/// A rigid box-like link (random length unless `len` is given).
fn rigid_link(c: &mut Choices, len: Option<f64>) -> Link {
    let len = len.unwrap_or_else(|| c.range(0.2, 1.2));
    let mass = c.log(0.01, 100.0);
    let (w, h) = (c.log(0.005, 0.3), c.log(0.005, 0.3));
    let d = [
        mass / 12.0 * (w * w + h * h),
        mass / 12.0 * (len * len + h * h),
        mass / 12.0 * (len * len + w * w),
    ];
    // Principal axes turned off the body axes: products of inertia.
    let inertia = if c.chance(0.3) {
        let r = rot(&a4(&axis_angle(&random_direction(c), c.range(-1.0, 1.0))));
        let j = r * Matrix3::from_diagonal(&V3::from(d)) * r.transpose();
        [
            j[(0, 0)],
            j[(1, 1)],
            j[(2, 2)],
            j[(0, 1)],
            j[(1, 2)],
            j[(2, 0)],
        ]
    } else {
        [d[0], d[1], d[2], 0.0, 0.0, 0.0]
    };
    Link {
        kind: Kind::Rigid { mass, inertia },
        start: V3::new(-0.5 * len, 0.0, 0.0),
        end: V3::new(0.5 * len, 0.0, 0.0),
        start_interface: None,
        end_interface: None,
    }
}

fn flexible_link(c: &mut Choices, lib: &Library, k: usize) -> Link {
    let b = &lib.bodies[k];
    let n = b.modal.modes.len();
    // Mode subset: all, none (rigid), or a random subset in random order.
    let modes = match c.below(4) {
        0 => None,
        1 => Some(Vec::new()),
        _ => {
            let mut l: Vec<usize> = (1..=n).filter(|_| c.chance(0.5)).collect();
            for i in (1..l.len()).rev() {
                l.swap(i, c.below(i + 1));
            }
            Some(l)
        }
    };
    let active = modes.as_ref().map_or(n, |l| l.len());
    let damping = match c.below(4) {
        0 => None,
        1 => Some(vec![0.0]),
        2 => Some(vec![c.range(0.0, 0.3)]),
        _ => Some((0..active).map(|_| c.range(0.0, 0.3)).collect()),
    };
    Link {
        kind: Kind::Flexible {
            lib: k,
            modes,
            damping,
            eta: vec![0.0; active],
            eta_dot: vec![0.0; active],
        },
        start: V3::from(b.interface_position(b.start)),
        end: V3::from(b.end_position),
        start_interface: Some(b.start),
        end_interface: b.end,
    }
}

fn sim(c: &mut Choices) -> Sim {
    let end_time = c.range(0.1, 0.3);
    let rows = [10.0, 20.0, 40.0][c.below(3)];
    let rtol = [1e-8, 1e-6, 1e-7, 1e-9][c.below(4)];
    Sim {
        end_time,
        output_step: end_time / rows,
        integrator: "dopri5".into(),
        adaptive: false,
        rtol,
        atol: rtol * 1e-2,
        baumgarte: None,
    }
}

fn effects(c: &mut Choices, s: &mut SceneDesc, gravity: bool) {
    if gravity && c.chance(0.7) {
        let d = if c.chance(0.5) {
            random_direction(c)
        } else {
            V3::new(0.0, 0.0, -1.0)
        };
        s.gravity = Some(a3(&(d * 9.81)));
    }
    s.flexibility = [None, Some(true), Some(false)][c.below(3)];
    s.second_order = [None, Some(true), Some(false)][c.below(3)];
}

/// Lays out a chain of `n` links from `p0` along the orientation `q0`, each link turned
/// about its z axis; joins them (and the first to `root` unless free).
#[allow(clippy::too_many_arguments)]
fn lay_chain(
    c: &mut Choices,
    lib: &Library,
    s: &mut SceneDesc,
    n: usize,
    q0: &Vector4<f64>,
    root: Option<&str>,
    kinds: &dyn Fn(&mut Choices) -> &'static str,
    flexible_chance: f64,
) -> Vec<(V3, V3)> {
    let mut p = V3::zeros();
    let mut ends = Vec::new();
    let mut prev: Option<(String, Option<&'static str>)> = root.map(|r| (r.to_string(), None));
    for i in 0..n {
        let last = i + 1 == n;
        let link = if c.chance(flexible_chance) {
            let choices: Vec<usize> = (0..lib.bodies.len())
                .filter(|&k| last || lib.bodies[k].can_continue)
                .collect();
            let k = choices[c.below(choices.len())];
            flexible_link(c, lib, k)
        } else {
            rigid_link(c, None)
        };
        let bend = if i == 0 { 0.0 } else { c.range(-1.0, 1.0) };
        let q = exact_unit(&quat_mul(q0, &axis_angle(&V3::z(), bend)));
        let a = rot(&a4(&q));
        let name = format!("b{i}");
        let position = p - a * link.start;
        let next = p + a * (link.end - link.start);
        s.bodies.push(Body {
            name: name.clone(),
            kind: link.kind,
            position: a3(&position),
            orientation: a4(&q),
            velocity: [0.0; 3],
            angular_velocity: [0.0; 3],
        });
        if let Some((pname, piface)) = prev.take() {
            let kind = kinds(c);
            let local = match c.below(4) {
                0 => V3::z(),
                1 => V3::y(),
                2 => V3::x(),
                _ => random_direction(c),
            };
            let axis = a * local;
            let axis2 = (kind == "universal").then(|| a3(&perpendicular(&axis, c)));
            s.joints.push(Joint {
                name: format!("j{i}"),
                kind,
                body1: pname,
                body2: name.clone(),
                point: a3(&p),
                interface1: piface.map(str::to_string),
                interface2: link.start_interface.map(str::to_string),
                axis: a3(&axis),
                axis2,
                driver: None,
            });
        }
        ends.push((p, next));
        prev = Some((name, link.end_interface));
        p = next;
    }
    ends
}

/// Where a force may attach on body `i`: its far end (interface or point).
fn far_end(s: &SceneDesc, lib: &Library, i: usize, at: V3) -> End {
    match &s.bodies[i].kind {
        Kind::Flexible { lib: k, .. } => match lib.bodies[*k].end {
            Some(iface) => End::Interface(iface.to_string()),
            None => End::Point(a3(&at)),
        },
        Kind::Rigid { .. } => End::Point(a3(&at)),
    }
}

/// Mass, centre of mass and inertia about it (world axes) of body `name` at t = 0, as a
/// rigid body (a flexible body's file mass properties); `None` for ground.
fn rigid_props(s: &SceneDesc, lib: &Library, name: &str) -> Option<(f64, V3, Matrix3<f64>)> {
    let b = s.bodies.iter().find(|b| b.name == name)?;
    let a = rot(&b.orientation);
    let (m, c, j) = match &b.kind {
        Kind::Rigid { mass, inertia: i } => (
            *mass,
            V3::from(b.position),
            Matrix3::new(i[0], i[3], i[5], i[3], i[1], i[4], i[5], i[4], i[2]),
        ),
        Kind::Flexible { lib: k, .. } => {
            let inv = &lib.bodies[*k].modal.invariants;
            (
                inv.mass,
                V3::from(b.position) + a * V3::from(inv.center_of_mass),
                Matrix3::from_fn(|r, c| inv.inertia_cm[r][c]),
            )
        }
    };
    Some((m, c, a * j * a.transpose()))
}

/// The inertia of the relative rotation about `axis` through `point` of two bodies
/// (each alone, free): `1 / (1/J1 + 1/J2)`. Everything else attached only adds inertia,
/// so a spring `J omega^2` on it vibrates at `omega` or slower.
fn reduced_inertia(s: &SceneDesc, lib: &Library, b1: &str, b2: &str, point: V3, axis: V3) -> f64 {
    let n = axis.normalize();
    let inv = |b: &str| match rigid_props(s, lib, b) {
        None => 0.0,
        Some((m, c, j)) => 1.0 / (n.dot(&(j * n)) + m * (c - point).cross(&n).norm_squared()),
    };
    1.0 / (inv(b1) + inv(b2))
}

/// The effective mass of two bodies for a force along `u` between `p1` and `p2`
/// (`1/m = 1/m1 + (d1 x u)^T J1^-1 (d1 x u) + ...`).
fn reduced_mass(s: &SceneDesc, lib: &Library, b1: &str, p1: V3, b2: &str, p2: V3) -> f64 {
    let u = (p2 - p1).try_normalize(1e-12).unwrap_or_else(V3::z);
    let inv = |b: &str, p: V3| match rigid_props(s, lib, b) {
        None => 0.0,
        Some((m, c, j)) => {
            let r = (p - c).cross(&u);
            1.0 / m + r.dot(&(j.try_inverse().unwrap_or_else(Matrix3::zeros) * r))
        }
    };
    1.0 / (inv(b1, p1) + inv(b2, p2))
}

/// Force elements and latches; `driven_loop`: a one-degree-of-freedom loop with a driver
/// (no latch may lock it kinematically).
fn add_forces(
    c: &mut Choices,
    lib: &Library,
    s: &mut SceneDesc,
    ends: &[(V3, V3)],
    ground: bool,
    driven_loop: bool,
) {
    // Springs of 1 to 30 rad/s (latches 10 to 100 rad/s) on the inertia they act on.
    let angle_joints: Vec<Joint> = s
        .joints
        .iter()
        .filter(|j| matches!(j.kind, "revolute" | "cylindrical"))
        .cloned()
        .collect();
    for j in &angle_joints {
        let jr = reduced_inertia(
            s,
            lib,
            &j.body1,
            &j.body2,
            V3::from(j.point),
            V3::from(j.axis),
        );
        if c.chance(0.4) {
            let w = c.log(1.0, 30.0);
            let table = c.chance(0.3).then(|| {
                let mut a = -90.0;
                (0..2 + c.below(3))
                    .map(|_| {
                        a += c.range(1.0, 90.0);
                        [r4(a), r4(c.range(-1.0, 1.0) * jr * w * w)]
                    })
                    .collect()
            });
            s.forces.push(Force::Rsda {
                joint: j.name.clone(),
                stiffness: r4(jr * w * w),
                damping: if c.chance(0.5) {
                    r4(c.range(0.0, 0.5) * 2.0 * jr * w)
                } else {
                    0.0
                },
                angle0_deg: c.range(-30.0, 30.0),
                table,
            });
        }
        if c.chance(0.25) {
            // A kinematic latch that locks a driven degree of freedom is refused at set-up
            // (mbd's simulate/consistency.rs): generated only as a deliberate mistake.
            // `driven_mechanism`: the joint is driven, or the scene is a
            // one-degree-of-freedom loop with a driver.
            let driven_mechanism = j.driver.is_some() || driven_loop;
            let kinematic = c.chance(0.5) && !driven_mechanism;
            let w = c.log(10.0, 100.0);
            s.latches.push(Latch {
                joint: j.name.clone(),
                angle_deg: c.range(-10.0, 10.0),
                kinematic,
                stiffness: r4(jr * w * w),
                damping: r4(c.range(0.0, 0.5) * 2.0 * jr * w),
            });
        }
    }
    let nb = s.bodies.len();
    if c.chance(0.3) {
        // A TSDA from ground (or from another body) to a body's far end.
        let i = c.below(nb);
        let (body1, end1, p1) = if ground && (nb == 1 || c.chance(0.5)) {
            let p1 = ends[i].1 + random_direction(c) * c.range(0.2, 1.0);
            ("ground".to_string(), End::Point(a3(&p1)), p1)
        } else {
            let k = (i + 1 + c.below(nb.max(2) - 1)) % nb;
            if k == i {
                return;
            }
            (
                s.bodies[k].name.clone(),
                far_end(s, lib, k, ends[k].1),
                ends[k].1,
            )
        };
        let mr = reduced_mass(s, lib, &body1, p1, &s.bodies[i].name, ends[i].1);
        let w = c.log(1.0, 30.0);
        let l0 = (ends[i].1 - p1).norm();
        s.forces.push(Force::Tsda {
            body1,
            end1,
            body2: s.bodies[i].name.clone(),
            end2: far_end(s, lib, i, ends[i].1),
            stiffness: r4(mr * w * w),
            damping: if c.chance(0.5) {
                r4(c.range(0.0, 0.5) * 2.0 * mr * w)
            } else {
                0.0
            },
            free_length: c.chance(0.7).then(|| r4(l0 * c.range(0.7, 1.3))),
            actuator: if c.chance(0.3) {
                r4(c.range(-1.0, 1.0) * mr * 9.81)
            } else {
                0.0
            },
        });
    }
    if ground && c.chance(0.25) {
        let i = c.below(nb);
        let anchor = ends[i].1 + random_direction(c) * c.range(0.2, 1.0);
        let l = (ends[i].1 - anchor).norm();
        let mr = reduced_mass(s, lib, "ground", anchor, &s.bodies[i].name, ends[i].1);
        let w = c.log(3.0, 30.0);
        s.forces.push(Force::Cable {
            body: s.bodies[i].name.clone(),
            end: far_end(s, lib, i, ends[i].1),
            anchor: a3(&anchor),
            ea: r4(mr * w * w * l),
            // Taut (shorter than now) or slack.
            length: Some(r4(l * c.range(0.9, 1.1))),
            damping: if c.chance(0.5) {
                r4(c.range(0.0, 0.3) * 2.0 * mr * w)
            } else {
                0.0
            },
        });
    }
}

/// Initial modal coordinates and rates on modes that leave every used interface in
/// place (so the joints stay assembled and the velocities consistent).
fn modal_state(c: &mut Choices, lib: &Library, s: &mut SceneDesc) {
    let mut used: Vec<(String, String)> = Vec::new();
    for j in &s.joints {
        if let Some(i) = &j.interface1 {
            used.push((j.body1.clone(), i.clone()));
        }
        if let Some(i) = &j.interface2 {
            used.push((j.body2.clone(), i.clone()));
        }
    }
    for fe in &s.forces {
        match fe {
            Force::Tsda {
                body1,
                end1,
                body2,
                end2,
                ..
            } => {
                for (b, e) in [(body1, end1), (body2, end2)] {
                    if let End::Interface(i) = e {
                        used.push((b.clone(), i.clone()));
                    }
                }
            }
            Force::Cable {
                body,
                end: End::Interface(i),
                ..
            } => used.push((body.clone(), i.clone())),
            _ => {}
        }
    }
    for b in &mut s.bodies {
        let Kind::Flexible {
            lib: k,
            modes,
            eta,
            eta_dot,
            ..
        } = &mut b.kind
        else {
            continue;
        };
        let lb = &lib.bodies[*k];
        let numbers: Vec<usize> = modes
            .clone()
            .unwrap_or_else(|| (1..=lb.modal.modes.len()).collect());
        let scale = lb.modal.invariants.mass.sqrt();
        for (a, num) in numbers.iter().enumerate() {
            let free = used
                .iter()
                .filter(|(bn, _)| *bn == b.name)
                .all(|(_, i)| !lb.moves(num - 1, i));
            if free && c.chance(0.5) {
                eta[a] = r4(c.range(-2e-3, 2e-3) * scale);
                eta_dot[a] = r4(c.range(-0.03, 0.03) * scale);
            }
        }
    }
}

/// Joint friction on one revolute, cylindrical or translational joint (drawn after every
/// other choice, so the rest of the scene is what it was without it): Coulomb
/// coefficient up to 0.3, a pin radius of 5 to 50 mm, a regularisation speed of 1 to 100
/// mm/s (smaller ones make the stick phase stiff for dopri5: tests/friction.rs covers
/// those), sometimes viscous.
fn friction(c: &mut Choices, s: &mut SceneDesc) {
    if s.mistake.is_some() || !c.chance(0.15) {
        return;
    }
    let candidates: Vec<usize> = (0..s.joints.len())
        .filter(|&k| {
            matches!(
                s.joints[k].kind,
                "revolute" | "cylindrical" | "translational"
            )
        })
        .collect();
    if candidates.is_empty() {
        return;
    }
    let j = &s.joints[candidates[c.below(candidates.len())]];
    let rotates = j.kind != "translational";
    s.forces.push(Force::Friction {
        joint: j.name.clone(),
        mu: r4(c.range(0.0, 0.3)),
        radius: rotates.then(|| r4(c.range(0.005, 0.05))),
        stiction_velocity: r4(c.log(1e-3, 0.1)),
        damping: if c.chance(0.3) {
            r4(c.range(0.0, 0.1))
        } else {
            0.0
        },
    });
}

/// A deliberate mistake, with the key the set-up error must name.
fn mistake(c: &mut Choices, s: &mut SceneDesc, family: Family) {
    if !c.chance(0.08) {
        return;
    }
    match c.below(7) {
        0 => {
            if let Kind::Rigid { mass, .. } = &mut s.bodies[0].kind {
                *mass = -*mass;
                s.mistake = Some(("a negative mass", "mass"));
            }
        }
        1 => {
            if let Some(j) = s.joints.iter_mut().find(|j| j.kind == "revolute") {
                // A driver that starts away from the assembled pose.
                j.driver = Some([5.0, 0.0, 0.0]);
                s.mistake = Some(("a driver starting at 5 degrees", "violate"));
            }
        }
        2 => {
            if let Some(j) = s
                .joints
                .iter()
                .find(|j| !matches!(j.kind, "revolute" | "cylindrical"))
            {
                s.latches.push(Latch {
                    joint: j.name.clone(),
                    angle_deg: 1.0,
                    kinematic: true,
                    stiffness: 0.0,
                    damping: 0.0,
                });
                s.mistake = Some(("a latch on a joint without an angle", "rotation angle"));
            }
        }
        3 => {
            if let Some(b) = s
                .bodies
                .iter_mut()
                .find(|b| matches!(b.kind, Kind::Flexible { .. }))
            {
                if let Kind::Flexible { eta, .. } = &mut b.kind {
                    eta.push(1e-4);
                    s.mistake = Some(("one modal coordinate too many", "modal_coordinates"));
                }
            }
        }
        4 => {
            if let Some(j) = s.joints.iter_mut().find(|j| j.kind == "universal") {
                j.axis2 = Some(j.axis);
                s.mistake = Some(("a universal joint with parallel axes", "axis2"));
            }
        }
        5 => {
            // A kinematic latch on a motion a driver prescribes: a generated driver, or
            // one added to a chain's first revolute (in a static structure a driver would
            // itself contradict the joints).
            if family == Family::Chain && s.joints.iter().all(|j| j.driver.is_none()) {
                if let Some(j) = s.joints.iter_mut().find(|j| j.kind == "revolute") {
                    j.driver = Some([0.0, 0.0, -100.0]);
                }
            }
            if let Some(j) = s
                .joints
                .iter()
                .find(|j| j.kind == "revolute" && j.driver.is_some())
                .cloned()
            {
                s.latches.push(Latch {
                    joint: j.name.clone(),
                    angle_deg: -1.0,
                    kinematic: true,
                    stiffness: 0.0,
                    damping: 0.0,
                });
                s.mistake = Some(("a kinematic latch on a driven joint", "latch"));
            }
        }
        _ => {
            // Different drivers on a coaxial pair (the chains' overconstrained twin, added
            // if the scene has none).
            if s.joints.first().is_some_and(|j| j.kind == "revolute") {
                s.joints[0].driver = Some([0.0, 0.0, -100.0]);
                let mut twin = s.joints[0].clone();
                twin.driver = Some([0.0, 0.0, 40.0]);
                match s.joints.iter().position(|j| j.name == "j0b") {
                    Some(k) => s.joints[k].driver = twin.driver,
                    None => {
                        let p = V3::from(twin.point) + V3::from(twin.axis) * 0.1;
                        twin.name = "j0b".into();
                        twin.point = a3(&p);
                        twin.interface2 = None;
                        s.joints.push(twin);
                    }
                }
                s.mistake = Some(("different drivers on a coaxial pair", "driver"));
            }
        }
    }
}

fn empty_scene(c: &mut Choices) -> SceneDesc {
    SceneDesc {
        sim: sim(c),
        gravity: None,
        flexibility: None,
        second_order: None,
        bodies: Vec::new(),
        joints: Vec::new(),
        forces: Vec::new(),
        latches: Vec::new(),
        mistake: None,
    }
}

fn any_kind(c: &mut Choices) -> &'static str {
    JOINT_KINDS[c.below(JOINT_KINDS.len())]
}

/// Generates a case of `family` from the choices.
pub fn generate(family: Family, c: &mut Choices, lib: &Library) -> Case {
    let mut s = empty_scene(c);
    match family {
        Family::Chain => {
            // One chain in ten is long (12 to 30 links: 60 to 150 rows and more), where the
            // constraint solve takes the sparse Schur complement and the rank test its
            // envelope factor; its links are rarely flexible (each one costs its modes).
            // One choice for the length, as before there were long chains: a zero still
            // gives one body, and the shrinker reaches it.
            let k = c.below(40);
            let long = k >= 36;
            let n = if long { 12 + c.below(19) } else { 1 + k % 4 };
            let flexible_chance = if long { 0.05 } else { 0.4 };
            let q0 = random_orientation(c);
            let ends = lay_chain(
                c,
                lib,
                &mut s,
                n,
                &q0,
                Some("ground"),
                &any_kind,
                flexible_chance,
            );
            for j in s.joints.iter_mut() {
                if matches!(j.kind, "revolute" | "translational") && c.chance(0.1) {
                    let scale = if j.kind == "revolute" { 200.0 } else { 0.5 };
                    j.driver = Some([0.0, 0.0, c.range(-1.0, 1.0) * scale]);
                }
            }
            // An overconstrained pair: a second revolute coaxial with the first, with the
            // same driver if it has one (different drivers are refused at set-up: a
            // deliberate mistake).
            if s.joints[0].kind == "revolute" && c.chance(0.15) {
                let mut j = s.joints[0].clone();
                let p = V3::from(j.point) + V3::from(j.axis) * c.range(0.05, 0.3);
                j.name = "j0b".into();
                j.point = a3(&p);
                j.interface2 = None;
                s.joints.push(j);
            }
            effects(c, &mut s, true);
            add_forces(c, lib, &mut s, &ends, true, false);
            modal_state(c, lib, &mut s);
        }
        Family::FourBar => four_bar(c, lib, &mut s),
        Family::FreeFloating => {
            let n = 1 + c.below(4);
            let q0 = random_orientation(c);
            let ends = lay_chain(c, lib, &mut s, n, &q0, None, &any_kind, 0.4);
            effects(c, &mut s, false);
            add_forces(c, lib, &mut s, &ends, false, false);
            modal_state(c, lib, &mut s);
            // One rigid motion of the whole: consistent with every joint.
            let v0 = random_direction(c) * c.range(0.0, 1.0);
            let w = random_direction(c) * c.range(0.0, 3.0);
            let centre = ends[0].0;
            for b in &mut s.bodies {
                let r = V3::from(b.position) - centre;
                b.velocity = a3(&(v0 + w.cross(&r)));
                b.angular_velocity = a3(&w);
            }
        }
        Family::Static => static_structure(c, lib, &mut s),
    }
    mistake(c, &mut s, family);
    friction(c, &mut s);
    Case { family, scene: s }
}

fn four_bar(c: &mut Choices, lib: &Library, s: &mut SceneDesc) {
    let q0 = random_orientation(c);
    let a0 = rot(&a4(&q0));
    let n = a0 * V3::z();
    let r1 = c.range(0.15, 0.4);
    let t1 = c.range(0.5, 2.6);
    let b_pt = V3::new(r1 * t1.cos(), r1 * t1.sin(), 0.0);
    let flex_coupler = c.chance(0.35);
    let coupler = if flex_coupler {
        flexible_link(c, lib, 1)
    } else {
        rigid_link(c, None)
    };
    let l2 = (coupler.end - coupler.start).norm();
    let t2 = c.range(-0.7, 0.7);
    let c_pt = b_pt + V3::new(l2 * t2.cos(), l2 * t2.sin(), 0.0);
    let mut d_pt = V3::new(c.range(0.3, 0.9), 0.0, 0.0);
    if (c_pt - d_pt).norm() < 0.1 {
        d_pt.x += 0.3;
    }
    let variant = c.below(3);
    // The three links, each laid along its direction in the plane.
    let mut links: Vec<(Link, V3, V3)> = Vec::new();
    let crank = rigid_link(c, Some(b_pt.norm()));
    let rocker = rigid_link(c, Some((d_pt - c_pt).norm()));
    links.push((crank, V3::zeros(), b_pt));
    links.push((coupler, b_pt, c_pt));
    links.push((rocker, c_pt, d_pt));
    let names = ["crank", "coupler", "rocker"];
    let mut ifaces: Vec<(Option<&'static str>, Option<&'static str>)> = Vec::new();
    for (k, (l, p, q)) in links.into_iter().enumerate() {
        let d = q - p;
        let qk = exact_unit(&quat_mul(&q0, &axis_angle(&V3::z(), d.y.atan2(d.x))));
        let a = rot(&a4(&qk));
        // The link's own start-to-end direction may not be its body x (the flexible
        // link's is): turn it onto the planar direction.
        let pos = a0 * p - a * l.start;
        s.bodies.push(Body {
            name: names[k].into(),
            kind: l.kind,
            position: a3(&pos),
            orientation: a4(&qk),
            velocity: [0.0; 3],
            angular_velocity: [0.0; 3],
        });
        ifaces.push((l.start_interface, l.end_interface));
    }
    let pts = [V3::zeros(), b_pt, c_pt, d_pt].map(|p| a0 * p);
    let kinds: [&'static str; 4] = match variant {
        0 => ["revolute", "revolute", "revolute", "revolute"],
        1 => ["revolute", "spherical", "spherical", "revolute"],
        _ => ["revolute", "universal", "spherical", "revolute"],
    };
    let pairs = [
        ("ground", "crank"),
        ("crank", "coupler"),
        ("coupler", "rocker"),
        ("rocker", "ground"),
    ];
    for (k, (b1, b2)) in pairs.iter().enumerate() {
        let iface = |body: &str, first: bool| -> Option<String> {
            let i = names.iter().position(|n| n == &body)?;
            let (st, en) = ifaces[i];
            if first { en } else { st }.map(str::to_string)
        };
        let axis2 = (kinds[k] == "universal").then(|| {
            let d = (pts[2] - pts[1]).normalize();
            a3(&d)
        });
        s.joints.push(Joint {
            name: ["A", "B", "C", "D"][k].into(),
            kind: kinds[k],
            body1: b1.to_string(),
            body2: b2.to_string(),
            point: a3(&pts[k]),
            interface1: iface(b1, true),
            interface2: iface(b2, false),
            axis: a3(&n),
            axis2,
            driver: None,
        });
    }
    // A driven crank, kept 5 cm from the dead points where coupler and rocker fold or
    // stretch into one line (the driver cannot pass them: no motion satisfies it; the
    // library's error there is `tests/scene_properties.rs`'s dead-point regression).
    let (bd, l3) = ((d_pt - b_pt).norm(), (d_pt - c_pt).norm());
    let margin = (bd - (l2 - l3).abs()).min(l2 + l3 - bd);
    if c.chance(0.1) && margin > 0.05 {
        s.joints[0].driver = Some([0.0, 0.0, c.range(-1.0, 1.0) * 200.0]);
    }
    effects(c, s, true);
    let ends = vec![(pts[0], pts[1]), (pts[1], pts[2]), (pts[2], pts[3])];
    let driven = s.joints[0].driver.is_some();
    add_forces(c, lib, s, &ends, true, driven);
    modal_state(c, lib, s);
}

fn static_structure(c: &mut Choices, lib: &Library, s: &mut SceneDesc) {
    // Baumgarte off: the check is on the reactions that hold the loads; with it on they
    // also carry the bodies' stabilisation accelerations (of the size of the integration
    // error, and not in the output rows), which no bound from the rows can separate.
    s.sim.baumgarte = Some(0.0);
    let n = 1 + c.below(3);
    let q0 = random_orientation(c);
    let ends = lay_chain(c, lib, s, n, &q0, Some("ground"), &|_| "fixed", 0.3);
    // Elastic modes would vibrate: flexible bodies here move as rigid ones, by the
    // effect switch or by an empty mode list.
    if s.has_flexible() {
        if c.chance(0.5) {
            s.flexibility = Some(false);
        } else {
            for b in &mut s.bodies {
                if let Kind::Flexible {
                    modes,
                    eta,
                    eta_dot,
                    damping,
                    ..
                } = &mut b.kind
                {
                    *modes = Some(Vec::new());
                    eta.clear();
                    eta_dot.clear();
                    *damping = None;
                }
            }
        }
    }
    // A redundant second support of the first body.
    if c.chance(0.3) {
        let kind = ["fixed", "revolute", "spherical"][c.below(3)];
        let p = ends[0].1;
        s.joints.push(Joint {
            name: "s2".into(),
            kind,
            body1: "ground".into(),
            body2: "b0".into(),
            point: a3(&p),
            interface1: None,
            interface2: None,
            axis: a3(&random_direction(c)),
            axis2: None,
            driver: None,
        });
    }
    if c.chance(0.7) {
        s.gravity = Some(a3(&(random_direction(c) * 9.81)));
    }
    let mass: f64 = s
        .bodies
        .iter()
        .map(|b| match &b.kind {
            Kind::Rigid { mass, .. } => *mass,
            Kind::Flexible { lib: k, .. } => lib.bodies[*k].modal.invariants.mass,
        })
        .sum();
    for _ in 0..c.below(3) {
        let i = c.below(n);
        let anchor = ends[i].1 + random_direction(c) * c.range(0.2, 1.0);
        let l = (ends[i].1 - anchor).norm();
        if c.chance(0.5) {
            s.forces.push(Force::Tsda {
                body1: "ground".into(),
                end1: End::Point(a3(&anchor)),
                body2: format!("b{i}"),
                end2: End::Point(a3(&ends[i].1)),
                stiffness: r4(mass * c.log(1.0, 100.0)),
                damping: c.range(0.0, 1.0),
                free_length: Some(r4(l * c.range(0.5, 1.5))),
                actuator: r4(c.range(-1.0, 1.0) * mass * 9.81),
            });
        } else {
            s.forces.push(Force::Cable {
                body: format!("b{i}"),
                end: End::Point(a3(&ends[i].1)),
                anchor: a3(&anchor),
                ea: r4(mass * 9.81 * c.log(10.0, 1000.0)),
                length: Some(r4(l * c.range(0.9, 0.999))),
                damping: c.range(0.0, 1.0),
            });
        }
    }
}

// ------------------------------------------------------------------------------------
// Running

/// The integrators every case runs with: name and `adaptive`.
pub const INTEGRATORS: [(&str, bool); 3] = [("dopri5", false), ("sdirk2", true), ("esdirk4", true)];

/// A finished run (mbd's one run type).
pub use mbd::simulate::Trajectory as Run;

/// How a run ended when it did not finish.
#[derive(Clone, Debug, PartialEq)]
pub enum RunError {
    /// Refused before the first step (`build`, or the initial assembly check).
    Setup(String),
    /// Stopped during the integration.
    Integration(String),
    Panic(String),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Setup(m) => write!(f, "set-up error: {m}"),
            RunError::Integration(m) => write!(f, "run stopped: {m}"),
            RunError::Panic(m) => write!(f, "panic: {m}"),
        }
    }
}

/// Reads, builds and runs a scene text, catching panics. Modal files are found in
/// `dir`.
pub fn run_text(text: &str, dir: &Path) -> Result<Run, RunError> {
    let path = dir.join("scene.toml");
    let r = catch_unwind(AssertUnwindSafe(|| {
        let scene = Scene::from_toml(text, &path).map_err(|e| RunError::Setup(e.to_string()))?;
        let (model, init) = scene
            .build("scene.toml")
            .map_err(|e| RunError::Setup(e.to_string()))?;
        let settings = Settings::from_spec(&scene.simulation);
        Run::simulate(&model, &init, &settings).map_err(|e| match e {
            mbd::MbdError::Integration(m) => RunError::Integration(m),
            e => RunError::Setup(e.to_string()),
        })
    }));
    match r {
        Ok(x) => x,
        Err(p) => Err(RunError::Panic(
            p.downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "(no message)".into()),
        )),
    }
}

// ------------------------------------------------------------------------------------
// Invariants

/// The tolerances, each with its reason (docs/scene-fuzzing.md).
pub mod tol {
    /// The structured Jacobian against central differences of the derivative, relative
    /// to the column's largest entry: its forward differences (`sqrt(eps)`, 1.5e-8)
    /// amplified by the conditioning of the constraint solve, up to 1e4 in these scenes
    /// (masses from 0.01 kg, inertias from 4e-8 kg m^2; 1.6e-5 measured in 300 scenes,
    /// 2e-6 in `crates/mbd/tests/jacobian.rs`).
    pub const JACOBIAN: f64 = 1e-4;
    /// ... plus this of the matrix's largest entry: the forward difference's truncation
    /// `h f''/2` in a column whose own entries are small beside a curvature of the matrix's
    /// scale (a Baumgarte term `beta^2 Phi` whose first derivative vanishes in that
    /// column), at most `7.5e-9` of it per unit of the coordinate.
    pub const JACOBIAN_FLOOR: f64 = 1e-7;
    /// ... plus this many `eps` of the terms an acceleration sums (`|M^-1 Q|` and the
    /// constraint forces' `|M^-1 Phi_q^T lambda|`) over the column's difference step: the
    /// forward difference's roundoff. A loaded static structure's accelerations are 0 and
    /// their Jacobian nearly so, while gravity and a spring's load on a 20 g body are
    /// differenced in them (seed 777 scene 823: 1.8e-7 = 3 ulps of g over 1.5e-8).
    pub const JACOBIAN_ROUNDOFF: f64 = 16.0;
    /// Energy balance: `max |E(t) - E(0)| <= ENERGY * N * sqrt(n) * rtol * E_scale` for
    /// dopri5 over a run of N steps of an n-component state, where `E_scale` is the
    /// largest kinetic energy plus the range and size of the potential plus the energy
    /// dissipated: what a state error of rtol can change. Each step's local error is held
    /// within rtol of the state in the RMS norm over the n components (so one component
    /// may carry sqrt(n) rtol); over N steps they add up (no error growth over these
    /// short runs). The long run's worst is 0.1 of this.
    pub const ENERGY: f64 = 1.0;
    /// The implicit integrators (L-stable, their step controlled by an estimate filtered
    /// through the iteration matrix) damp what they cannot resolve: their energy may
    /// only fall, never rise beyond `ENERGY_IMPLICIT_GAIN * N * sqrt(n) * rtol * E_scale`.
    pub const ENERGY_IMPLICIT_GAIN: f64 = 1.0;
    /// Momentum of free-floating scenes: `|P(t) - P(0)| <= MOMENTUM * rtol * P_scale`
    /// (`P_scale`: the sum of the bodies' momentum magnitudes), the same for the
    /// angular momentum about the origin.
    pub const MOMENTUM: f64 = 1e3;
    /// Constraint violation: `<= VIOLATION * (rtol * L + atol)`, L the scene's size
    /// (1 m at least): Baumgarte holds the violation at the integration error.
    pub const VIOLATION: f64 = 1e4;
    /// Static equilibrium (scenes with Baumgarte off): the ground reactions balance the
    /// loads to `STATIC` of the loads' size, the roundoff of the saddle-point solve; a
    /// wrong sign, point or lever arm shows at O(1).
    pub const STATIC: f64 = 1e-8;
    /// `flexibility = false` against the rigid twin: bit for bit the same when the
    /// twin's initial state is (always, unless a joint joins two flexible interfaces);
    /// else every column to `TWIN * rtol` of its kind's scale: the second interface's
    /// point differs by roundoff, which can flip a step decision, so the two runs agree
    /// to the integration error. A wrong mass, inertia, centre of mass or marker shows
    /// at 1e-3 or more.
    pub const TWIN: f64 = 1e3;
}

/// The measured checks: energy, momentum, violation, static, twin.
pub const CHECKS: [&str; 6] = [
    "energy",
    "momentum",
    "violation",
    "static",
    "twin",
    "jacobian",
];

/// What one case's checks measured: per check (index into [`CHECKS`]) and integrator
/// (index into [`INTEGRATORS`]) the worst measured value over its bound (a ratio above 1
/// is a failure) and how many runs it applied to.
#[derive(Clone, Debug, Default)]
pub struct Outcome {
    pub runs: usize,
    pub steps: usize,
    pub wall_s: f64,
    /// Runs refused at set-up as the scene's deliberate mistake required.
    pub refused: usize,
    /// Runs that hit a known open library failure ([`KNOWN`]), by its label.
    pub known: Vec<&'static str>,
    /// Runs with `second_order_coupling = false` stopped because the first-order inertia
    /// of a flexible body lost definiteness ([`first_order_limit`]).
    pub first_order_stops: usize,
    /// Runs whose constraint solve dropped a row that had become dependent
    /// (`Summary::dependent_row_solves` > 0), and of them those without a redundant
    /// equation at t = 0.
    pub dropped_runs: usize,
    pub dropped_runs_unredundant: usize,
    pub worst: [[f64; 3]; CHECKS.len()],
    pub applied: [[usize; 3]; CHECKS.len()],
}

impl Outcome {
    pub fn merge(&mut self, o: &Outcome) {
        self.runs += o.runs;
        self.steps += o.steps;
        self.wall_s += o.wall_s;
        self.refused += o.refused;
        self.known.extend(o.known.iter().copied());
        self.first_order_stops += o.first_order_stops;
        self.dropped_runs += o.dropped_runs;
        self.dropped_runs_unredundant += o.dropped_runs_unredundant;
        for c in 0..CHECKS.len() {
            for i in 0..3 {
                self.worst[c][i] = self.worst[c][i].max(o.worst[c][i]);
                self.applied[c][i] += o.applied[c][i];
            }
        }
    }
    fn record(&mut self, check: usize, integrator: usize, ratio: f64) {
        self.worst[check][integrator] = self.worst[check][integrator].max(ratio);
        self.applied[check][integrator] += 1;
    }
    /// The worst ratio of a check over the integrators.
    pub fn worst_of(&self, check: usize) -> f64 {
        self.worst[check].iter().fold(0.0, |m, x| m.max(*x))
    }
}

/// A violated invariant.
#[derive(Clone, Debug)]
pub struct Failure {
    /// Which check: "panic", "set-up", "run", "energy", "momentum", "violation",
    /// "non-finite", "static", "twin", "jacobian", "mistake accepted", "mistake error".
    pub check: &'static str,
    pub integrator: String,
    pub message: String,
    /// The scene text of the failing run.
    pub scene: String,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ({}): {}\n--- scene ---\n{}",
            self.check, self.integrator, self.message, self.scene
        )
    }
}

/// Known open library failures: label and a test on the scene, the error and the
/// library. A run that ends this way is counted in [`Outcome::known`], not failed.
/// Add one only beside an `#[ignore]`d regression test and a tripwire test that fails
/// once the library is fixed; delete both then. Empty today.
pub type KnownFailure = (&'static str, fn(&SceneDesc, &RunError, &Library) -> bool);

pub const KNOWN: &[KnownFailure] = &[];

/// Whether `e` is the documented limit of `second_order_coupling = false`: a set-up or
/// run error saying that a flexible body's mass matrix without the second-order terms is
/// not positive definite, in a scene that runs with them. A first-order inertia cannot be
/// positive definite at every deformation (a linear perturbation of a fixed matrix turns
/// indefinite along some direction), so a stop that names the switch is the right outcome
/// once the deformation makes the dropped terms matter (docs/scene-format.md).
pub fn first_order_limit(s: &SceneDesc, e: &RunError, lib: &Library) -> bool {
    let message = match e {
        RunError::Setup(m) | RunError::Integration(m) => m,
        RunError::Panic(_) => return false,
    };
    if s.second_order != Some(false)
        || !message.contains("effects.second_order_coupling = false leaves out")
    {
        return false;
    }
    let mut on = s.clone();
    on.second_order = Some(true);
    run_text(&on.to_toml(lib), &lib.dir).is_ok()
}

/// Runs `case` with every integrator and checks the invariants.
pub fn check(case: &Case, lib: &Library) -> Result<Outcome, Box<Failure>> {
    let mut total = Outcome::default();
    for (name, adaptive) in INTEGRATORS {
        let s = with_integrator(&case.scene, name, adaptive);
        let o = check_one(case.family, &s, lib)?;
        total.merge(&o);
    }
    Ok(total)
}

/// The scene set to run with integrator `name`. SDIRK2's step is controlled by a
/// first-order estimate, so its steps grow like rtol^-1/2: it runs at rtol 1e-5 or
/// looser (the tolerance its users give it; at 1e-9 a 0.2 s scene took 2.6M steps).
pub fn with_integrator(scene: &SceneDesc, name: &str, adaptive: bool) -> SceneDesc {
    let mut s = scene.clone();
    s.sim.integrator = name.to_string();
    s.sim.adaptive = adaptive;
    if name == "sdirk2" {
        s.sim.rtol = s.sim.rtol.max(SDIRK2_RTOL);
        s.sim.atol = s.sim.rtol * 1e-2;
    }
    s
}

/// The tightest rtol SDIRK2 runs with.
pub const SDIRK2_RTOL: f64 = 1e-5;

fn fail(check: &'static str, s: &SceneDesc, lib: &Library, message: String) -> Box<Failure> {
    Box::new(Failure {
        check,
        integrator: s.sim.integrator.clone(),
        message,
        scene: s.to_toml(lib),
    })
}

/// Checks one scene with the integrator it names.
pub fn check_one(family: Family, s: &SceneDesc, lib: &Library) -> Result<Outcome, Box<Failure>> {
    let mut out = Outcome {
        runs: 1,
        ..Default::default()
    };
    let it = INTEGRATORS
        .iter()
        .position(|(n, _)| *n == s.sim.integrator)
        .unwrap_or(0);
    let wall = std::time::Instant::now();
    let text = s.to_toml(lib);
    let result = run_text(&text, &lib.dir);
    if let Some((what, key)) = s.mistake {
        return match result {
            Err(RunError::Setup(m)) if m.contains(key) => {
                out.refused = 1;
                Ok(out)
            }
            Err(e) => Err(fail(
                "mistake error",
                s,
                lib,
                format!("with {what} the error must be a set-up error naming \"{key}\"; got {e}"),
            )),
            Ok(_) => Err(fail(
                "mistake accepted",
                s,
                lib,
                format!("a scene with {what} ran"),
            )),
        };
    }
    let run = match result {
        Ok(r) => r,
        Err(e) => {
            if let Some((label, _)) = KNOWN.iter().find(|(_, m)| m(s, &e, lib)) {
                out.known.push(label);
                return Ok(out);
            }
            if first_order_limit(s, &e, lib) {
                out.first_order_stops = 1;
                return Ok(out);
            }
            let check = match e {
                RunError::Panic(_) => "panic",
                RunError::Setup(_) => "set-up",
                RunError::Integration(_) => "run",
            };
            return Err(fail(check, s, lib, e.to_string()));
        }
    };
    out.steps = run.summary.steps;
    out.wall_s = wall.elapsed().as_secs_f64();
    if run.summary.dependent_row_solves > 0 {
        out.dropped_runs = 1;
        out.dropped_runs_unredundant = usize::from(run.summary.redundant_constraints.is_empty());
    }
    if !run.summary.completed || run.rows.is_empty() {
        return Err(fail("run", s, lib, "the run did not complete".into()));
    }
    // Every value finite, except reaction components the run reports indeterminate.
    let nan_ok: Vec<bool> = run
        .columns
        .iter()
        .map(|c| {
            let sm = &run.summary;
            sm.indeterminate_components
                .iter()
                .chain(&sm.indeterminate_components_final)
                .any(|x| x == c)
        })
        .collect();
    for (i, r) in run.rows.iter().enumerate() {
        for (k, x) in r.iter().enumerate() {
            if !x.is_finite() && !nan_ok[k] {
                return Err(fail(
                    "non-finite",
                    s,
                    lib,
                    format!("{} = {x} in row {i} (t = {})", run.columns[k], r[0]),
                ));
            }
        }
    }
    let rtol = s.sim.rtol;
    // Constraint violation.
    let size = s
        .bodies
        .iter()
        .map(|b| V3::from(b.position).norm())
        .fold(1.0, f64::max);
    let bound = tol::VIOLATION * (rtol * size + s.sim.atol);
    let viol = run.summary.max_constraint_violation;
    out.record(2, it, viol / bound);
    if !(viol <= bound) {
        return Err(fail(
            "violation",
            s,
            lib,
            format!("max constraint violation {viol:.3e} > {bound:.3e}"),
        ));
    }
    if s.conservative_or_dissipative() {
        let r = energy_check(s, lib, &run).map_err(|m| fail("energy", s, lib, m))?;
        out.record(0, it, r);
    }
    if s.free_of_external_loads() {
        let r = momentum_check(s, lib, &run).map_err(|m| fail("momentum", s, lib, m))?;
        out.record(1, it, r);
    }
    if family == Family::Static {
        let r = static_check(s, lib, &run).map_err(|m| fail("static", s, lib, m))?;
        out.record(3, it, r);
    }
    if s.flexibility == Some(false) && s.has_flexible() {
        let twin = rigid_twin(s, lib);
        let t = run_text(&twin.to_toml(lib), &lib.dir).map_err(|e| {
            fail(
                "twin",
                s,
                lib,
                format!(
                    "the rigid twin failed: {e}\n--- twin ---\n{}",
                    twin.to_toml(lib)
                ),
            )
        })?;
        let r = twin_check(s, lib, &run, &t).map_err(|m| {
            fail(
                "twin",
                s,
                lib,
                format!("{m}\n--- rigid twin ---\n{}", twin.to_toml(lib)),
            )
        })?;
        out.record(4, it, r);
    }
    // The structured Jacobian against differences at t = 0, once per scene (with the
    // sdirk2 run), where it is meant to be exact: no friction or stiffening (their loads
    // are held at the solution), no cable (its kink sits at the initial length).
    if s.sim.integrator == "sdirk2" {
        if let Some(r) = jacobian_check(&text, lib).map_err(|m| fail("jacobian", s, lib, m))? {
            out.record(5, it, r);
        }
    }
    Ok(out)
}

/// Column c of the derivative's Jacobian by central differences, the step chosen where
/// they converge: of `h = 10^-k max(|y_c|, 1)`, k = 3 to 8, the pair of neighbours that
/// agree best (the equations can be nonlinear on a scale far below 1, a light flexible
/// body's modal coordinate, or the differences drown in roundoff); their disagreement is
/// returned as the reference's own error. `None` if an evaluation fails.
fn central_column(
    model: &mbd::model::Model,
    st: &mbd::state::State,
    y: &[f64],
    c: usize,
    rows: usize,
    ws: &mut mbd::dae::Workspace,
) -> Option<(Vec<f64>, f64)> {
    let n = y.len();
    let (mut yp, mut fp, mut fm) = (y.to_vec(), vec![0.0; n], vec![0.0; n]);
    let mut estimates: Vec<Vec<f64>> = Vec::new();
    for k in 3..=8 {
        let h = 10f64.powi(-k) * y[c].abs().max(1.0);
        yp.copy_from_slice(y);
        yp[c] += h;
        let ok = mbd::dae::derivative(model, st, 0.0, &yp, &mut fp, ws);
        yp[c] -= 2.0 * h;
        if !(ok && mbd::dae::derivative(model, st, 0.0, &yp, &mut fm, ws)) {
            return None;
        }
        estimates.push((0..rows).map(|r| (fp[r] - fm[r]) / (2.0 * h)).collect());
    }
    let gap = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
    };
    let best = (0..estimates.len() - 1)
        .min_by(|&i, &j| {
            gap(&estimates[i], &estimates[i + 1]).total_cmp(&gap(&estimates[j], &estimates[j + 1]))
        })
        .expect("several steps");
    let noise = gap(&estimates[best], &estimates[best + 1]);
    Some((estimates.swap_remove(best + 1), noise))
}

/// The largest difference between the structured Jacobian (`mbd::jacobian`) and central
/// differences of the derivative at the initial state ([`central_column`]), over its
/// bound `JACOBIAN * (column's largest entry) + JACOBIAN_FLOOR * (matrix's largest
/// entry)` ([`tol`]) plus twice the differences' own error; `None` for a scene it does not
/// apply to.
fn jacobian_check(text: &str, lib: &Library) -> Result<Option<f64>, String> {
    use mbd::model::ForceElement;
    let scene = Scene::from_toml(text, &lib.dir.join("scene.toml")).map_err(|e| e.to_string())?;
    let (model, init) = scene.build("scene.toml").map_err(|e| e.to_string())?;
    let held = model.forces.iter().any(|f| {
        matches!(
            f,
            ForceElement::Friction { .. } | ForceElement::Cable { .. }
        )
    }) || model.flexible.iter().any(|f| f.geometric.is_some());
    if held {
        return Ok(None);
    }
    let settings = Settings::from_spec(&scene.simulation);
    let (st, y) =
        mbd::simulate::state_at(&model, &init, &settings, 0.0).map_err(|e| e.to_string())?;
    let mut ws = mbd::dae::Workspace::new(&model);
    let n = y.len();
    let nqv = ws.layout.dissipated();
    let mut sj = mbd::jacobian::StructuredJacobian::new(&model);
    let mut jac = faer::Mat::<f64>::zeros(n, n);
    let mut f0 = vec![0.0; n];
    if !sj.evaluate(&model, &st, (0.0, &y), &mut f0, &mut ws, &mut jac) {
        return Err(format!("the structured Jacobian failed: {:?}", ws.failure));
    }
    let global = (0..nqv)
        .flat_map(|c| (0..nqv).map(move |r| (r, c)))
        .fold(0.0f64, |m, (r, c)| m.max(jac[(r, c)].abs()));
    let terms = acceleration_terms(&model, &st, &y, &mut ws);
    let mut worst = 0.0f64;
    for c in 0..nqv {
        let Some((want, noise)) = central_column(&model, &st, &y, c, nqv, &mut ws) else {
            return Ok(None);
        };
        let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let bound = tol::JACOBIAN * scale + tol::JACOBIAN_FLOOR * global + 2.0 * noise;
        let step = sj.step_of(&y, c);
        for (r, w) in want.iter().enumerate() {
            let roundoff = tol::JACOBIAN_ROUNDOFF * f64::EPSILON * terms[r] / step;
            let e = (jac[(r, c)] - w).abs() / (bound + roundoff).max(f64::MIN_POSITIVE);
            if e > 1.0 {
                return Err(format!(
                    "d y_dot[{r}] / d y[{c}]: structured {} against differences {w} (column scale {scale:e}, their own error {noise:e})",
                    jac[(r, c)]
                ));
            }
            worst = worst.max(e);
        }
    }
    Ok(Some(worst))
}

/// Per row of y (positions and velocities), the size of the terms its derivative sums:
/// the rate itself, and for an acceleration `|M^-1 Q| + |M^-1 Phi_q^T lambda|` (the
/// constraint forces' part, summed by magnitude; in a loaded static structure both are
/// large and cancel). A forward difference of step h carries `eps` of them over h.
fn acceleration_terms(
    model: &mbd::model::Model,
    st: &mbd::state::State,
    y: &[f64],
    ws: &mut mbd::dae::Workspace,
) -> Vec<f64> {
    let mut f = vec![0.0; y.len()];
    let _ = mbd::dae::derivative(model, st, 0.0, y, &mut f, ws);
    let vel0 = ws.layout.vel0();
    let mut terms: Vec<f64> = f.iter().map(|v| v.abs()).collect();
    for (k, &row) in st.active().iter().enumerate() {
        let col = ws.minv_phit.col_as_slice(k);
        for (d, x) in col.iter().enumerate().take(y.len() - vel0) {
            terms[vel0 + d] += 2.0 * (x * ws.lambda[row]).abs();
        }
    }
    terms
}

fn energy_check(s: &SceneDesc, lib: &Library, run: &Run) -> Result<f64, String> {
    let (ke, pe, d) = (
        run.col("energy.kinetic"),
        run.col("energy.potential"),
        run.col("energy.dissipated"),
    );
    let t = run.col("time");
    let n = ke.len();
    let e: Vec<f64> = (0..n).map(|i| ke[i] + pe[i] + d[i]).collect();
    let kmax = ke.iter().fold(0.0f64, |m, x| m.max(*x));
    let (pmin, pmax) = pe
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(*x), b.max(*x)));
    // What the integration error can change: the energy that moves, and the potential's
    // size (a position error rtol |r| changes m g . r by rtol |m g . r|).
    let pabs = pe.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    // A floor of 1e-6 of the kinetic energy of moving the scene's size in its run time,
    // for scenes where nothing moves.
    let (l, tt, m) = natural_scales(s, lib);
    let scale = kmax + (pmax - pmin) + pabs + d[n - 1].abs() + 1e-6 * m * (l / tt).powi(2);
    // The local errors of N steps add up; each is held within rtol of the state in the
    // RMS norm over the n state components, so one component may carry sqrt(n) rtol.
    let steps = run.summary.steps.max(1) as f64;
    let per_step = s.sim.rtol * (state_dim(s, lib) as f64).sqrt();
    let bound_two = tol::ENERGY * per_step * scale * steps;
    let bound_gain = tol::ENERGY_IMPLICIT_GAIN * per_step * scale * steps;
    // Kinematic latch impacts are plastic: the kinetic energy they take is added to
    // energy.dissipated (the event's energy_lost), so the balance holds across them.
    let explicit = s.sim.integrator == "dopri5";
    let bound = if explicit { bound_two } else { bound_gain };
    let mut ratio = 0.0f64;
    for i in 1..n {
        let de = e[i] - e[0];
        let r = if explicit { de.abs() } else { de } / bound;
        ratio = ratio.max(r);
        if r > 1.0 {
            return Err(format!(
                "energy balance off by {de:.3e} at t = {} (kinetic + potential + dissipated {:.6e} -> {:.6e}; scale {scale:.3e}, bound {bound:.3e} at rtol {:e}{})",
                t[i],
                e[0],
                e[i],
                s.sim.rtol,
                if explicit { "" } else { ", gains only" }
            ));
        }
    }
    Ok(ratio)
}

/// The integrators' state size: per body position, Euler parameters, velocity and
/// angular velocity (13), per active mode its coordinate and rate, the dissipated energy.
fn state_dim(s: &SceneDesc, lib: &Library) -> usize {
    let modes: usize = s
        .bodies
        .iter()
        .map(|b| match &b.kind {
            Kind::Flexible { lib: k, modes, .. } if s.flexibility != Some(false) => modes
                .as_ref()
                .map_or(lib.bodies[*k].modal.modes.len(), |m| m.len()),
            _ => 0,
        })
        .sum();
    13 * s.bodies.len() + 2 * modes + 1
}

/// Mass and largest principal inertia (about the centre of mass) of each body.
fn mass_props(s: &SceneDesc, lib: &Library) -> Vec<(f64, f64)> {
    s.bodies
        .iter()
        .map(|b| match &b.kind {
            Kind::Rigid { mass, inertia } => (*mass, inertia[0] + inertia[1] + inertia[2]),
            Kind::Flexible { lib: k, .. } => {
                let inv = &lib.bodies[*k].modal.invariants;
                let c = V3::from(inv.center_of_mass);
                (
                    inv.mass,
                    inv.inertia_cm[0][0]
                        + inv.inertia_cm[1][1]
                        + inv.inertia_cm[2][2]
                        + inv.mass * c.norm_squared(),
                )
            }
        })
        .collect()
}

fn momentum_check(s: &SceneDesc, lib: &Library, run: &Run) -> Result<f64, String> {
    let props = mass_props(s, lib);
    let cols = |p: &str| -> Vec<Vec<f64>> {
        ["x", "y", "z"]
            .iter()
            .map(|a| run.col(&format!("momentum.{p}{a}")))
            .collect()
    };
    let (p, h) = (cols("p"), cols("h"));
    let (mut ps, mut hs) = (0.0f64, 0.0f64);
    for i in 0..run.rows.len() {
        let (mut a, mut b) = (0.0, 0.0);
        for (k, body) in s.bodies.iter().enumerate() {
            let g = |q: &str| run.rows[i][run.index(&format!("{}.{q}", body.name)).unwrap()];
            let r = V3::new(g("x"), g("y"), g("z"));
            let v = V3::new(g("vx"), g("vy"), g("vz"));
            let w = V3::new(g("wx"), g("wy"), g("wz"));
            a += props[k].0 * v.norm();
            b += props[k].0 * r.norm() * v.norm() + props[k].1 * w.norm();
        }
        ps = ps.max(a);
        hs = hs.max(b);
    }
    // Floors for scenes (nearly) at rest: 1e-6 of the momentum of moving the scene's
    // mass over its size in its run time.
    let (l, t, mass) = natural_scales(s, lib);
    let (ps, hs) = (ps + 1e-6 * mass * l / t, hs + 1e-6 * mass * l * l / t);
    let rtol = s.sim.rtol;
    let mut ratio = 0.0f64;
    for (what, m, scale) in [("linear", &p, ps), ("angular", &h, hs)] {
        let bound = tol::MOMENTUM * rtol * scale;
        for i in 0..run.rows.len() {
            let d = (0..3)
                .map(|k| (m[k][i] - m[k][0]).powi(2))
                .sum::<f64>()
                .sqrt();
            ratio = ratio.max(d / bound);
            if d > bound {
                return Err(format!(
                    "{what} momentum changed by {d:.3e} at t = {} (scale {scale:.3e}, bound {bound:.3e})",
                    run.rows[i][0]
                ));
            }
        }
    }
    Ok(ratio)
}

/// The world position of an interface of flexible body `b` simulated as rigid at t = 0,
/// computed as the scene builder does (frame at the centre of mass).
fn rigidised_interface(b: &Body, lb: &LibBody, iface: &str) -> V3 {
    let p = Vector4::from(b.orientation);
    let p = p / p.norm();
    let a = mbd::kinematics::rotation(&p);
    let cm = V3::from(lb.modal.invariants.center_of_mass);
    let r = V3::from(b.position) + a * cm;
    r + a * (V3::from(lb.interface_position(iface)) - cm)
}

/// The scene with every flexible body replaced by the rigid body of its file's mass
/// properties (centre of mass, inertia about it), its interfaces by their points.
pub fn rigid_twin(s: &SceneDesc, lib: &Library) -> SceneDesc {
    let mut t = s.clone();
    t.flexibility = None;
    t.second_order = None;
    let original = s.bodies.clone();
    let find = |name: &str| original.iter().find(|b| b.name == name);
    let point_of = |body: &str, e: &End| -> End {
        match (e, find(body)) {
            (End::Interface(i), Some(b)) => match &b.kind {
                Kind::Flexible { lib: k, .. } => {
                    End::Point(a3(&rigidised_interface(b, &lib.bodies[*k], i)))
                }
                Kind::Rigid { .. } => e.clone(),
            },
            _ => e.clone(),
        }
    };
    for fe in &mut t.forces {
        match fe {
            Force::Tsda {
                body1,
                end1,
                body2,
                end2,
                ..
            } => {
                *end1 = point_of(body1, end1);
                *end2 = point_of(body2, end2);
            }
            Force::Cable { body, end, .. } => *end = point_of(body, end),
            Force::Rsda { .. } | Force::Friction { .. } => {}
        }
    }
    // The joint point as the scene builder takes it: interface1's position, else
    // interface2's (each computed as the builder does for a rigidised body).
    for j in &mut t.joints {
        for (body, iface) in [(&j.body1, &j.interface1), (&j.body2, &j.interface2)] {
            if let (Some(i), Some(b)) = (iface, find(body)) {
                if let Kind::Flexible { lib: k, .. } = &b.kind {
                    j.point = a3(&rigidised_interface(b, &lib.bodies[*k], i));
                    break;
                }
            }
        }
        j.interface1 = None;
        j.interface2 = None;
    }
    for b in &mut t.bodies {
        if let Kind::Flexible { lib: k, .. } = b.kind {
            let inv = &lib.bodies[k].modal.invariants;
            let p = Vector4::from(b.orientation);
            let p = p / p.norm();
            let a = mbd::kinematics::rotation(&p);
            let cm = V3::from(inv.center_of_mass);
            let r0 = V3::from(b.position);
            let w = V3::from(b.angular_velocity);
            let j = inv.inertia_cm;
            b.position = a3(&(r0 + a * cm));
            b.velocity = a3(&(V3::from(b.velocity) + w.cross(&(a * cm))));
            b.kind = Kind::Rigid {
                mass: inv.mass,
                inertia: [j[0][0], j[1][1], j[2][2], j[0][1], j[1][2], j[2][0]],
            };
        }
    }
    t
}

fn twin_check(s: &SceneDesc, lib: &Library, flex: &Run, twin: &Run) -> Result<f64, String> {
    if flex.columns != twin.columns {
        return Err(format!(
            "columns differ: {:?} vs {:?}",
            flex.columns, twin.columns
        ));
    }
    if flex.rows.len() != twin.rows.len() {
        return Err(format!("{} rows vs {}", flex.rows.len(), twin.rows.len()));
    }
    // The twin reports centres of mass; the flexible body its FE origin r - A c.
    let mut t_rows = twin.rows.clone();
    for b in &s.bodies {
        let Kind::Flexible { lib: k, .. } = b.kind else {
            continue;
        };
        let cm = V3::from(lib.bodies[k].modal.invariants.center_of_mass);
        let at = |q: &str| twin.index(&format!("{}.{q}", b.name)).unwrap();
        for r in &mut t_rows {
            let p = Vector4::new(r[at("e0")], r[at("e1")], r[at("e2")], r[at("e3")]);
            let off = mbd::kinematics::rotation(&p) * cm;
            let w = V3::new(r[at("wx")], r[at("wy")], r[at("wz")]);
            let dv = w.cross(&off);
            for (k, q) in ["x", "y", "z"].iter().enumerate() {
                r[at(q)] -= off[k];
            }
            for (k, q) in ["vx", "vy", "vz"].iter().enumerate() {
                r[at(q)] -= dv[k];
            }
        }
    }
    // One scale per kind of quantity (positions, velocities, forces, ...: the largest of
    // that kind in either run), so a column that stays near zero compares against the
    // motion's size, not its own roundoff.
    let kinds: Vec<usize> = flex.columns.iter().map(|c| column_kind(c)).collect();
    let mut scale = [0.0f64; KINDS];
    for r in flex.rows.iter().chain(&t_rows) {
        for (k, x) in r.iter().enumerate() {
            if x.is_finite() {
                scale[kinds[k]] = scale[kinds[k]].max(x.abs());
            }
        }
    }
    // Floors: the scene's natural scales (its size L, run time T, total mass M), so a
    // quantity that stays at roundoff compares against what motion would make of it.
    let (l, t, m) = natural_scales(s, lib);
    let g = s.gravity.map_or(0.0, |g| V3::from(g).norm());
    let floors = [
        l,
        1.0,
        l / t,
        1.0 / t,
        m * (g + l / (t * t)),
        m * (g + l / (t * t)) * l,
        1.0,
        m * (g * l + l * l / (t * t)),
        m * l / t,
        m * l * l / t,
        l,
        1.0,
    ];
    for k in 0..KINDS {
        scale[k] = scale[k].max(floors[k]);
    }
    // Bit for bit the same initial state (every joint takes its point from at most one
    // flexible interface) gives bit for bit the same run; otherwise the roundoff of the
    // second interface's point can flip a step decision, and the runs agree to the
    // integration error.
    let exact = s.joints.iter().all(|j| {
        let flex_iface = |b: &str, i: &Option<String>| {
            i.is_some()
                && s.bodies
                    .iter()
                    .any(|x| x.name == b && matches!(x.kind, Kind::Flexible { .. }))
        };
        !(flex_iface(&j.body1, &j.interface1) && flex_iface(&j.body2, &j.interface2))
    });
    let allowed = if exact { 0.0 } else { tol::TWIN * s.sim.rtol };
    let mut worst = 0.0f64;
    for k in 1..flex.columns.len() {
        let sc = scale[kinds[k]].max(1e-300);
        for i in 0..flex.rows.len() {
            let (a, b) = (flex.rows[i][k], t_rows[i][k]);
            if a.is_nan() != b.is_nan() {
                return Err(format!(
                    "{} at t = {}: {a} vs the rigid twin's {b}",
                    flex.columns[k], flex.rows[i][0]
                ));
            }
            if a.is_nan() {
                continue;
            }
            let d = (a - b).abs() / sc;
            worst = worst.max(if exact { d } else { d / allowed });
            if d > allowed {
                return Err(format!(
                    "{} at t = {}: {a:e} vs the rigid twin's {b:e} (difference {d:.3e} of the scale {sc:.3e})",
                    flex.columns[k], flex.rows[i][0]
                ));
            }
        }
    }
    Ok(worst)
}

const KINDS: usize = 12;

/// The kind of an output column: 0 position, 1 Euler parameter, 2 velocity, 3 angular
/// velocity, 4 force, 5 torque, 6 angle, 7 energy, 8 linear momentum, 9 angular
/// momentum, 10 constraint violation, 11 other.
fn column_kind(c: &str) -> usize {
    let last = c.rsplit('.').next().unwrap_or("");
    if c.starts_with("energy.") {
        return 7;
    }
    if c.starts_with("momentum.p") {
        return 8;
    }
    if c.starts_with("momentum.h") {
        return 9;
    }
    if c == "constraint.violation" {
        return 10;
    }
    match last {
        "x" | "y" | "z" => 0,
        "e0" | "e1" | "e2" | "e3" => 1,
        "vx" | "vy" | "vz" => 2,
        "wx" | "wy" | "wz" => 3,
        "fx" | "fy" | "fz" | "jfx" | "jfy" | "jfz" => 4,
        "tx" | "ty" | "tz" | "jtx" | "jty" | "jtz" => 5,
        "angle" => 6,
        _ => 11,
    }
}

/// The scene's size L (1 m at least), run time T and total mass M.
fn natural_scales(s: &SceneDesc, lib: &Library) -> (f64, f64, f64) {
    let l = s
        .bodies
        .iter()
        .map(|b| V3::from(b.position).norm())
        .fold(1.0, f64::max);
    let m = mass_props(s, lib).iter().map(|p| p.0).sum();
    (l, s.sim.end_time, m)
}

/// The constant external loads of a static scene (it never moves): `(point, force)`.
fn static_loads(s: &SceneDesc, lib: &Library) -> Vec<(V3, V3)> {
    let mut loads = Vec::new();
    if let Some(g) = s.gravity {
        let g = V3::from(g);
        for b in &s.bodies {
            let (m, c) = match &b.kind {
                Kind::Rigid { mass, .. } => (*mass, V3::from(b.position)),
                Kind::Flexible { lib: k, .. } => {
                    let inv = &lib.bodies[*k].modal.invariants;
                    let p = Vector4::from(b.orientation);
                    let a = mbd::kinematics::rotation(&(p / p.norm()));
                    (
                        inv.mass,
                        V3::from(b.position) + a * V3::from(inv.center_of_mass),
                    )
                }
            };
            loads.push((c, m * g));
        }
    }
    for fe in &s.forces {
        match fe {
            Force::Tsda {
                end1: End::Point(p1),
                end2: End::Point(p2),
                stiffness,
                free_length,
                actuator,
                ..
            } => {
                let (p1, p2) = (V3::from(*p1), V3::from(*p2));
                let len = (p2 - p1).norm();
                let u = (p2 - p1) / len;
                let tension = stiffness * (len - free_length.unwrap_or(len)) - actuator;
                loads.push((p2, -tension * u));
            }
            Force::Cable {
                end: End::Point(p),
                anchor,
                ea,
                length,
                ..
            } => {
                let (p, a) = (V3::from(*p), V3::from(*anchor));
                let len = (p - a).norm();
                let l0 = length.unwrap_or(len);
                if len > l0 {
                    loads.push((p, -(ea / l0 * (len - l0)) * (p - a) / len));
                }
            }
            _ => {}
        }
    }
    loads
}

fn static_check(s: &SceneDesc, lib: &Library, run: &Run) -> Result<f64, String> {
    let loads = static_loads(s, lib);
    let (mut f_scale, mut m_scale) = (0.0, 0.0);
    let (mut f_load, mut m_load) = (V3::zeros(), V3::zeros());
    for (p, fl) in &loads {
        f_load += fl;
        m_load += p.cross(fl);
        f_scale += fl.norm();
        m_scale += p.cross(fl).norm() + fl.norm();
    }
    if f_scale == 0.0 {
        return Ok(0.0);
    }
    // Ground joints by body: a group of two or more reports its total at its first
    // joint's point.
    let ground: Vec<&Joint> = s.joints.iter().filter(|j| j.body1 == "ground").collect();
    let mut supports: Vec<(String, V3)> = Vec::new();
    let mut seen: Vec<&str> = Vec::new();
    for j in &ground {
        if seen.contains(&j.body2.as_str()) {
            continue;
        }
        seen.push(&j.body2);
        let group: Vec<&str> = ground
            .iter()
            .filter(|g| g.body2 == j.body2)
            .map(|g| g.name.as_str())
            .collect();
        supports.push((group.join("+"), V3::from(j.point)));
    }
    let l = natural_scales(s, lib).0;
    let f_allow = tol::STATIC * f_scale;
    let m_allow = tol::STATIC * m_scale.max(f_scale * l);
    let mut worst = 0.0f64;
    for r in &run.rows {
        let (mut f, mut m) = (f_load, m_load);
        for (name, p) in &supports {
            let c = |q: &str| -> Result<f64, String> {
                run.index(&format!("{name}.{q}"))
                    .map(|k| r[k])
                    .ok_or_else(|| format!("no column {name}.{q}"))
            };
            let fr = V3::new(c("fx")?, c("fy")?, c("fz")?);
            let tr = V3::new(c("tx")?, c("ty")?, c("tz")?);
            f += fr;
            m += p.cross(&fr) + tr;
        }
        let (ef, em) = (f.norm() / f_allow, m.norm() / m_allow);
        worst = worst.max(ef.max(em));
        if !(ef <= 1.0 && em <= 1.0) {
            return Err(format!(
                "at t = {} the ground reactions leave a net force {:?} ({ef:.2e} of the allowance) and moment {:?} about the origin ({em:.2e}); loads {:?}",
                r[0],
                a3(&f),
                a3(&m),
                loads.iter().map(|(p, f)| (a3(p), a3(f))).collect::<Vec<_>>()
            ));
        }
    }
    Ok(worst)
}

// ------------------------------------------------------------------------------------
// Shrinking (for the long run; the test suite uses proptest's)

/// Shrinks a failing choice sequence: `fails(data)` must stay true. Greedy passes of
/// truncation, deleting runs of choices, zeroing and halving values, until none helps or
/// `budget` evaluations are spent. Returns the smallest failing sequence found.
pub fn shrink(
    mut data: Vec<u64>,
    budget: usize,
    fails: &mut dyn FnMut(&[u64]) -> bool,
) -> Vec<u64> {
    let mut calls = 0usize;
    let mut improved = true;
    while improved && calls < budget {
        improved = false;
        // Delete runs of choices, longest first.
        for len in [16usize, 8, 4, 2, 1] {
            let mut i = 0;
            while i + len <= data.len() && calls < budget {
                let mut d = data.clone();
                d.drain(i..i + len);
                calls += 1;
                if fails(&d) {
                    data = d;
                    improved = true;
                } else {
                    i += 1;
                }
            }
        }
        // Make values smaller: zero, then halve.
        for i in 0..data.len() {
            if calls >= budget {
                break;
            }
            if data[i] == 0 {
                continue;
            }
            for cand in [0, data[i] / 2, data[i] - data[i] / 4] {
                if cand == data[i] {
                    continue;
                }
                let mut d = data.clone();
                d[i] = cand;
                calls += 1;
                if fails(&d) {
                    data = d;
                    improved = true;
                    break;
                }
            }
        }
    }
    while data.last() == Some(&0) {
        data.pop();
    }
    data
}

/// The scene text of a choice sequence (for reports).
pub fn scene_text(family: Family, data: &[u64], lib: &Library) -> String {
    generate(family, &mut Choices::new(data), lib)
        .scene
        .to_toml(lib)
}

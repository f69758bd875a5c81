//! The immutable multibody model: bodies, markers, joints, force elements, latches.
//! Built from a scene (the `scene` module); the state and workspace live elsewhere.

use nalgebra::{Matrix3, Vector3};

/// A body's rigid part. For a rigid body: mass and inertia about its centre of mass in
/// body axes, the body frame B at the centre of mass. For a flexible body (`flex` set),
/// B is the floating frame at the FE model's origin and `inertia_b` is the undeformed
/// inertia about that origin (used only to scale the rank test); the mass matrix is the
/// flexible body's own ([`crate::flexible`]).
#[derive(Clone, Debug)]
pub struct RigidBody {
    pub name: String,
    pub mass: f64,
    pub inertia_b: Matrix3<f64>,
    pub inertia_b_inv: Matrix3<f64>,
    /// The reported reference point in body axes: the outputs give the position and
    /// velocity of `r + A * output_point_b` (zero for a rigid body; minus the centre of
    /// mass for a flexible body simulated as rigid, so it reports its FE origin).
    pub output_point_b: Vector3<f64>,
    /// Index into [`Model::flexible`] if this body carries modal coordinates.
    pub flex: Option<usize>,
}

/// Which body a marker sits on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyRef {
    Ground,
    Body(usize),
}

/// A point and frame on a body: `s0_b` from the body origin, `frame_b` columns x, y, z
/// of the joint frame J in body axes (`R_BJ`), both in the undeformed body. On a
/// flexible body a marker at an interface (`interface = Some(k)`, the k-th interface of
/// the body's [`crate::flexible::FlexibleBody`]) moves with the interface node:
/// `s_b = s0_b + Phi_t eta` (the deformed point, `MarkerFrame::s_b`), axes
/// `f = f_b + (Phi_r eta) x f_b` (docs/theory.md section 7).
#[derive(Clone, Copy, Debug)]
pub struct Marker {
    pub body: BodyRef,
    /// The undeformed point (the `0` tells it from the deformed `MarkerFrame::s_b`).
    pub s0_b: Vector3<f64>,
    pub frame_b: Matrix3<f64>,
    pub interface: Option<usize>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum JointKind {
    Revolute,
    Cylindrical,
    Translational,
    Spherical,
    Universal,
    Fixed,
}

impl JointKind {
    /// Number of constraint equations.
    pub fn rows(self) -> usize {
        match self {
            Self::Spherical => 3,
            Self::Cylindrical | Self::Universal => 4,
            Self::Revolute | Self::Translational => 5,
            Self::Fixed => 6,
        }
    }
    /// Whether the joint has a rotation angle about its axis (revolute, cylindrical).
    pub fn has_angle(self) -> bool {
        matches!(self, Self::Revolute | Self::Cylindrical)
    }
}

/// A prescribed motion: the revolute's angle (rad) or the translational joint's
/// displacement along its axis as `a0 + a1 t + a2 t^2` (rad or length), plus an optional
/// smooth spin-up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Driver {
    pub coefficients: [f64; 3],
    /// `[rate, ramp_time]`: [`spin_up`]'s law, added to the polynomial.
    pub spin_up: Option<[f64; 2]>,
}

impl Driver {
    /// The prescribed value, its rate and its acceleration at t.
    pub fn value(&self, t: f64) -> (f64, f64, f64) {
        let [a0, a1, a2] = self.coefficients;
        let (s, sd, sdd) = self
            .spin_up
            .map_or((0.0, 0.0, 0.0), |[r, ramp]| spin_up(r, ramp, t));
        (
            a0 + a1 * t + a2 * t * t + s,
            a1 + 2.0 * a2 * t + sd,
            2.0 * a2 + sdd,
        )
    }
}

/// The smooth spin-up of Kane, Ryan and Banerjee (*J. Guidance* 10, 1987, eq. 59): from
/// rest to the rate `omega` over `ramp` with zero acceleration at both ends,
/// `theta = (omega / T) [t^2 / 2 + (T / 2 pi)^2 (cos(2 pi t / T) - 1)]` for `t < T`,
/// `omega (t - T / 2)` after; with its rate and acceleration.
pub fn spin_up(omega: f64, ramp: f64, t: f64) -> (f64, f64, f64) {
    if t >= ramp {
        return (omega * (t - 0.5 * ramp), omega, 0.0);
    }
    let k = 2.0 * std::f64::consts::PI / ramp;
    let (s, c) = (k * t).sin_cos();
    let w = omega / ramp;
    (
        w * (0.5 * t * t + (c - 1.0) / (k * k)),
        w * (t - s / k),
        w * (1.0 - c),
    )
}

#[derive(Clone, Debug)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    pub m1: Marker,
    pub m2: Marker,
    pub driver: Option<Driver>,
    /// First row of this joint in the constraint vector.
    pub row0: usize,
}

impl Joint {
    pub fn rows(&self) -> usize {
        self.kind.rows() + usize::from(self.driver.is_some())
    }
}

/// Piecewise-linear torque table `[angle_rad, torque]`, constant beyond its ends.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
}

impl Table {
    pub fn eval(&self, x: f64) -> f64 {
        let n = self.x.len();
        if x <= self.x[0] {
            return self.y[0];
        }
        if x >= self.x[n - 1] {
            return self.y[n - 1];
        }
        let k = self.x.partition_point(|&v| v <= x).min(n - 1).max(1);
        let t = (x - self.x[k - 1]) / (self.x[k] - self.x[k - 1]);
        self.y[k - 1] + t * (self.y[k] - self.y[k - 1])
    }
    /// `integral from x[0] to x` of the table (exact for the piecewise-linear function).
    pub fn integral(&self, x: f64) -> f64 {
        let n = self.x.len();
        let mut s = 0.0;
        if x < self.x[0] {
            return self.y[0] * (x - self.x[0]);
        }
        for k in 1..n {
            let (x0, x1) = (self.x[k - 1], self.x[k]);
            if x <= x0 {
                break;
            }
            let xe = x.min(x1);
            let ye = self.eval(xe);
            s += 0.5 * (self.y[k - 1] + ye) * (xe - x0);
        }
        if x > self.x[n - 1] {
            s += self.y[n - 1] * (x - self.x[n - 1]);
        }
        s
    }
}

/// Force elements; a model holds only those its scene names.
#[derive(Clone, Debug)]
pub enum ForceElement {
    /// Translational spring-damper-actuator between two marker points:
    /// tension `k (L - L0) + c L_dot - f_act` along the line.
    Tsda {
        name: String,
        m1: Marker,
        m2: Marker,
        stiffness: f64,
        damping: f64,
        free_length: f64,
        actuator: f64,
    },
    /// Rotational spring-damper-actuator on an angle joint: torque on body2 about the
    /// axis `table(theta) - k (theta - theta0) - c theta_dot`.
    Rsda {
        name: String,
        joint: usize,
        stiffness: f64,
        damping: f64,
        angle0: f64,
        table: Option<Table>,
    },
    /// Friction of a revolute, cylindrical or translational joint from its own reaction
    /// (the law in `force/friction.rs`): applied by the constraint solve, not with the other
    /// forces.
    Friction {
        name: String,
        joint: usize,
        friction: Friction,
    },
    /// Tension-only cable from a fixed world point to a body point: tension
    /// `EA/L0 (L - L0) + c L_dot` when `L > L0`, zero when slack.
    Cable {
        name: String,
        anchor_w: Vector3<f64>,
        m: Marker,
        ea: f64,
        damping: f64,
        length: f64,
    },
}

/// Coulomb-Stribeck-viscous friction of a joint from its own reaction
/// (`force/friction.rs` has the law): surface speeds `u` are `radius * omega` for
/// the rotation and `s_dot` for the slide.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Friction {
    /// Coulomb (kinetic) coefficient `mu_c`.
    pub mu: f64,
    /// Static coefficient `mu_s >= mu_c` (the Stribeck peak at zero speed).
    pub mu_static: f64,
    /// Stribeck velocity `v_s` (surface speed, length/s).
    pub stribeck_velocity: f64,
    /// Viscous coefficient `c`: torque `-c omega` on the rotation, force `-c s_dot` on
    /// the slide.
    pub viscous: f64,
    /// Regularisation speed `v_eps` of `tanh(u / v_eps)` (surface speed, length/s).
    pub stiction_velocity: f64,
    /// Pin radius `r` (revolute, cylindrical; 0 for translational).
    pub radius: f64,
    /// Thrust-bearing radius `r_b` (revolute): the axial reaction adds
    /// `mu r_b |F_axial|` to the friction torque; 0 ignores it.
    pub bearing_radius: f64,
}

/// A latch on an angle joint: engages when the angle passes `angle` in its `direction`.
#[derive(Clone, Debug)]
pub struct Latch {
    pub joint: usize,
    pub angle: f64,
    pub kind: LatchKind,
    pub direction: LatchDirection,
}

/// Which way the angle must pass the latch angle for the latch to engage.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LatchDirection {
    Increasing,
    Decreasing,
    /// Either way (a bilateral latch).
    Both,
}

impl LatchDirection {
    /// Whether a crossing that starts at `theta - angle = before` (non-zero) engages.
    pub fn engages(self, before: f64) -> bool {
        match self {
            Self::Increasing => before < 0.0,
            Self::Decreasing => before > 0.0,
            Self::Both => true,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LatchKind {
    /// After locking, a torque `-k (theta - angle) - c theta_dot`.
    Spring { stiffness: f64, damping: f64 },
    /// After locking, the angle is held by a constraint; velocities jump (plastic impact).
    Kinematic,
}

/// Baumgarte stabilisation `gamma - 2 alpha Phi_dot - beta^2 Phi`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Baumgarte {
    pub alpha: f64,
    pub beta: f64,
}

/// The model.
#[derive(Clone, Debug)]
pub struct Model {
    pub bodies: Vec<RigidBody>,
    /// The flexible bodies' modal data (each names its entry in `bodies`).
    pub flexible: Vec<crate::flexible::FlexibleBody>,
    /// Total number of modal coordinates.
    pub modal_dofs: usize,
    pub joints: Vec<Joint>,
    pub forces: Vec<ForceElement>,
    pub latches: Vec<Latch>,
    /// Gravity, if the scene asks for it.
    pub gravity: Option<Vector3<f64>>,
    pub baumgarte: Baumgarte,
    /// Number of joint constraint rows (without latch locks).
    pub rows: usize,
    pub units: String,
    /// Joints that connect the same two bodies (coaxial hinge pairs and the like), two or
    /// more each: their total reaction is reported even when the split is indeterminate.
    pub joint_groups: Vec<Vec<usize>>,
}

impl Model {
    /// The column scale of the rank test, per body `sqrt(m) M^-1/2` (modal coordinates have
    /// unit modal mass): translations 1, rotations `1 / max(rho_k, l)` with `rho_k` the radius
    /// of gyration and l the body's longest lever arm to a joint marker, modal coordinates
    /// `sqrt(m)`. Redundancy is a property of the constraint geometry, not of the masses, so
    /// no body outweighs another: with the plain `M^-1/2` a body 1e8 times heavier than its
    /// neighbour enters their joint's rows at 1e-4 and the rows look dependent; and with the
    /// plain `J^-1/2` a point mass (J = 1e-9 m L^2) weights its rotation columns 3e4 times
    /// its translation ones, so a pendulum's position rows look dependent on its orientation
    /// rows by 3e-5.
    pub fn rank_scale(&self) -> Vec<f64> {
        let model = self;
        let nb = model.bodies.len();
        let mut lever = vec![0.0f64; nb];
        for j in &model.joints {
            for m in [&j.m1, &j.m2] {
                if let BodyRef::Body(b) = m.body {
                    lever[b] = lever[b].max(m.s0_b.norm());
                }
            }
        }
        let mut scale: Vec<f64> = (0..model.dofs())
            .map(|d| {
                if d >= 6 * nb {
                    return 1.0; // set per flexible body below
                }
                let (b, k) = (d / 6, d % 6);
                let body = &model.bodies[b];
                if k < 3 {
                    1.0
                } else {
                    let floor = body.mass * lever[b] * lever[b];
                    (body.mass / body.inertia_b[(k - 3, k - 3)].max(floor)).sqrt()
                }
            })
            .collect();
        for (b, body) in model.bodies.iter().enumerate() {
            if body.flex.is_some() {
                let (_, modal) = model.body_dofs(b);
                scale[modal].iter_mut().for_each(|s| *s = body.mass.sqrt());
            }
        }
        scale
    }

    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }
    /// Generalised velocity count: 6 per body, then every flexible body's modal rates.
    pub fn dofs(&self) -> usize {
        6 * self.bodies.len() + self.modal_dofs
    }
    /// The generalised-velocity columns of body b: its six rigid ones and, for a
    /// flexible body, its modal ones (empty range otherwise).
    pub fn body_dofs(&self, b: usize) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
        let modal = match self.bodies[b].flex {
            Some(f) => {
                let fb = &self.flexible[f];
                let c0 = 6 * self.bodies.len() + fb.eta0;
                c0..c0 + fb.modes()
            }
            None => 0..0,
        };
        (6 * b..6 * b + 6, modal)
    }
}

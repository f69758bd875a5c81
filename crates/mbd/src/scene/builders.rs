//! Constructors of the scene's values ([`super::spec`]), so a scene can be built in Rust
//! without TOML: each fills in the same defaults as the file reader (the `default_*`
//! functions of `spec.rs`); nothing is checked until [`Scene::build`].

use super::spec::*;
use std::path::{Path, PathBuf};

impl Scene {
    /// A scene with these simulation settings and nothing else: units `"SI"`, no effects
    /// (no gravity; flexibility and second-order coupling on), no bodies, joints, forces
    /// or latches, `modal` paths relative to the current folder (`base_dir` empty), as a
    /// file with only `[simulation]` reads.
    pub fn new(simulation: SimulationSpec) -> Self {
        Self {
            units: default_units(),
            simulation,
            effects: EffectsSpec::default(),
            body: Vec::new(),
            joint: Vec::new(),
            force: Vec::new(),
            latch: Vec::new(),
            outputs: OutputsSpec::default(),
            base_dir: PathBuf::new(),
        }
    }
    /// Recovers the stresses of these flexible bodies during the run (`[outputs] stress`).
    pub fn stress_outputs(mut self, bodies: impl IntoIterator<Item = impl Into<String>>) -> Self {
        self.outputs.stress = bodies.into_iter().map(Into::into).collect();
        self
    }
    /// Sets the units label (`units`).
    pub fn units(mut self, units: impl Into<String>) -> Self {
        self.units = units.into();
        self
    }
    /// Sets the folder that the bodies' `modal` paths are relative to (`from_file` sets
    /// the scene file's folder).
    pub fn base_dir(mut self, dir: impl Into<PathBuf>) -> Self {
        self.base_dir = dir.into();
        self
    }
    /// Sets `[effects]` as a whole.
    pub fn effects(mut self, effects: EffectsSpec) -> Self {
        self.effects = effects;
        self
    }
    /// Sets `effects.gravity` (world); the other effects are kept.
    pub fn gravity(mut self, g: [f64; 3]) -> Self {
        self.effects.gravity = Some(g);
        self
    }
    /// Appends a `[[body]]`.
    pub fn body(mut self, body: BodySpec) -> Self {
        self.body.push(body);
        self
    }
    /// Appends a `[[joint]]`.
    pub fn joint(mut self, joint: JointSpec) -> Self {
        self.joint.push(joint);
        self
    }
    /// Appends a `[[force]]`.
    pub fn force(mut self, force: ForceSpec) -> Self {
        self.force.push(force);
        self
    }
    /// Appends a `[[latch]]`.
    pub fn latch(mut self, latch: LatchSpec) -> Self {
        self.latch.push(latch);
        self
    }
}

impl SimulationSpec {
    /// A run to `end_time` with a row every `output_step`: integrator `"dopri5"`,
    /// `rtol = 1e-8`, `atol = 1e-10`, `max_step` the output step, Baumgarte
    /// [`default_baumgarte`](super::default_baumgarte)`(end_time)`, no projection, not
    /// adaptive.
    pub fn new(end_time: f64, output_step: f64) -> Self {
        Self {
            end_time,
            output_step,
            integrator: default_integrator(),
            rtol: default_rtol(),
            atol: default_atol(),
            max_step: None,
            baumgarte_alpha: None,
            baumgarte_beta: None,
            projection: false,
            adaptive: false,
            jacobian: default_jacobian(),
        }
    }
    /// Sets how the implicit integrators form their Jacobian: `"structured"` (the
    /// default) or `"differences"`.
    pub fn jacobian(mut self, kind: impl Into<String>) -> Self {
        self.jacobian = kind.into();
        self
    }
    /// Sets the integrator: `"dopri5"`, `"sdirk2"` or `"esdirk4"`.
    pub fn integrator(mut self, name: impl Into<String>) -> Self {
        self.integrator = name.into();
        self
    }
    /// Sets `rtol` and `atol`.
    pub fn tolerances(mut self, rtol: f64, atol: f64) -> Self {
        self.rtol = rtol;
        self.atol = atol;
        self
    }
    /// Sets `max_step`: the largest dopri5 step, the sdirk2 / esdirk4 step.
    pub fn max_step(mut self, h: f64) -> Self {
        self.max_step = Some(h);
        self
    }
    /// Sets the Baumgarte rates `alpha` and `beta` (1/s; 0 disables).
    pub fn baumgarte(mut self, alpha: f64, beta: f64) -> Self {
        self.baumgarte_alpha = Some(alpha);
        self.baumgarte_beta = Some(beta);
        self
    }
    /// Sets `projection` (onto the constraints after every step).
    pub fn projection(mut self, on: bool) -> Self {
        self.projection = on;
        self
    }
    /// Sets `adaptive` (sdirk2, esdirk4: error-controlled step).
    pub fn adaptive(mut self, on: bool) -> Self {
        self.adaptive = on;
        self
    }
}

impl EffectsSpec {
    /// Sets `gravity` (world).
    pub fn gravity(mut self, g: [f64; 3]) -> Self {
        self.gravity = Some(g);
        self
    }
    /// Sets `flexibility` (`false`: flexible bodies move as rigid ones).
    pub fn flexibility(mut self, on: bool) -> Self {
        self.flexibility = Some(on);
        self
    }
    /// Sets `second_order_coupling` (`false`: the inertia terms quadratic in the
    /// deformation are left out).
    pub fn second_order_coupling(mut self, on: bool) -> Self {
        self.second_order_coupling = Some(on);
        self
    }
    /// Sets `geometric_stiffening` (`true`: flexible bodies are stiffened by the membrane
    /// stress of their inertia loads; their modal files must carry it).
    pub fn geometric_stiffening(mut self, on: bool) -> Self {
        self.geometric_stiffening = Some(on);
        self
    }
}

impl BodySpec {
    fn named(name: impl Into<String>, kind: &str, position: [f64; 3]) -> Self {
        Self {
            name: name.into(),
            kind: kind.into(),
            mass: None,
            inertia: None,
            position,
            orientation: None,
            velocity: None,
            angular_velocity: None,
            modal: None,
            modes: None,
            damping_ratio: None,
            modal_coordinates: None,
            modal_velocities: None,
        }
    }
    /// A rigid body (`kind = "rigid"`): `mass`, `inertia` about the centre of mass in body
    /// axes (`[Ixx, Iyy, Izz]` or `[Ixx, Iyy, Izz, Ixy, Iyz, Izx]`), the centre of mass at
    /// `position` (world); identity orientation, at rest.
    pub fn rigid(
        name: impl Into<String>,
        mass: f64,
        inertia: impl Into<Vec<f64>>,
        position: [f64; 3],
    ) -> Self {
        Self {
            mass: Some(mass),
            inertia: Some(inertia.into()),
            ..Self::named(name, "rigid", position)
        }
    }
    /// A flexible body (`kind = "flexible"`) from the modal file `modal` (relative to the
    /// scene's `base_dir`; stored as text, like the file's key), its FE origin at
    /// `position` (world); identity orientation, at rest, every mode of the file, the
    /// file's damping ratios, zero initial modal coordinates and rates.
    pub fn flexible(name: impl Into<String>, modal: impl AsRef<Path>, position: [f64; 3]) -> Self {
        Self {
            modal: Some(modal.as_ref().to_string_lossy().into_owned()),
            ..Self::named(name, "flexible", position)
        }
    }
    /// Sets the orientation (Euler parameters `[e0, e1, e2, e3]`, normalised by `build`).
    pub fn orientation(mut self, p: [f64; 4]) -> Self {
        self.orientation = Some(p);
        self
    }
    /// Sets the initial velocity (world; of the centre of mass, or of the FE origin).
    pub fn velocity(mut self, v: [f64; 3]) -> Self {
        self.velocity = Some(v);
        self
    }
    /// Sets the initial angular velocity (world axes).
    pub fn angular_velocity(mut self, w: [f64; 3]) -> Self {
        self.angular_velocity = Some(w);
        self
    }
    /// Flexible bodies: keeps only these modes of the file (1-based; empty: rigid).
    pub fn modes(mut self, numbers: impl Into<Vec<usize>>) -> Self {
        self.modes = Some(ModesSpec::List(numbers.into()));
        self
    }
    /// Flexible bodies: one damping ratio for every active mode.
    pub fn damping_ratio(mut self, zeta: f64) -> Self {
        self.damping_ratio = Some(RatioSpec::One(zeta));
        self
    }
    /// Flexible bodies: one damping ratio per active mode.
    pub fn damping_ratios(mut self, zeta: impl Into<Vec<f64>>) -> Self {
        self.damping_ratio = Some(RatioSpec::List(zeta.into()));
        self
    }
    /// Flexible bodies: the initial modal coordinates, one per active mode.
    pub fn modal_coordinates(mut self, eta: impl Into<Vec<f64>>) -> Self {
        self.modal_coordinates = Some(eta.into());
        self
    }
    /// Flexible bodies: the initial modal rates, one per active mode.
    pub fn modal_velocities(mut self, eta_dot: impl Into<Vec<f64>>) -> Self {
        self.modal_velocities = Some(eta_dot.into());
        self
    }
}

impl JointSpec {
    /// A joint of `kind` (`"revolute"`, `"cylindrical"`, `"translational"`,
    /// `"spherical"`, `"universal"`, `"fixed"`) between `body1` and `body2` (a body's
    /// name or `"ground"`): axis `[0, 0, 1]`, no point (give [`point`](Self::point) or an
    /// interface), no interfaces, no second axis, no driver.
    pub fn new(
        name: impl Into<String>,
        kind: impl Into<String>,
        body1: impl Into<String>,
        body2: impl Into<String>,
    ) -> Self {
        Self {
            name: name.into(),
            kind: kind.into(),
            body1: body1.into(),
            body2: body2.into(),
            point: None,
            interface1: None,
            interface2: None,
            axis: default_axis(),
            axis2: None,
            driver: None,
            spin_up: None,
        }
    }
    /// Sets the joint point (world, t = 0).
    pub fn point(mut self, p: [f64; 3]) -> Self {
        self.point = Some(p);
        self
    }
    /// Sets the joint axis (world, t = 0).
    pub fn axis(mut self, a: [f64; 3]) -> Self {
        self.axis = a;
        self
    }
    /// Sets the second axis of a universal joint (on body2, perpendicular to the axis).
    pub fn axis2(mut self, a: [f64; 3]) -> Self {
        self.axis2 = Some(a);
        self
    }
    /// Puts the joint on an interface of body1 (a flexible body).
    pub fn interface1(mut self, name: impl Into<String>) -> Self {
        self.interface1 = Some(name.into());
        self
    }
    /// Puts the joint on an interface of body2 (a flexible body).
    pub fn interface2(mut self, name: impl Into<String>) -> Self {
        self.interface2 = Some(name.into());
        self
    }
    /// Puts the joint on interfaces of both bodies; `None` leaves that side on the point.
    pub fn interfaces(mut self, on1: Option<&str>, on2: Option<&str>) -> Self {
        self.interface1 = on1.map(str::to_string);
        self.interface2 = on2.map(str::to_string);
        self
    }
    /// Prescribes the motion `a0 + a1 t + a2 t^2`: the angle in degrees (revolute) or the
    /// displacement (translational).
    pub fn driver(mut self, a: [f64; 3]) -> Self {
        self.driver = Some(a);
        self
    }
    /// Adds the smooth spin-up `[rate, ramp_time]` of `model::spin_up` to the driver.
    pub fn spin_up(mut self, rate: f64, ramp_time: f64) -> Self {
        self.spin_up = Some([rate, ramp_time]);
        self
    }
}

impl ForceSpec {
    fn of_kind(kind: &str) -> Self {
        Self {
            kind: kind.into(),
            name: None,
            joint: None,
            body1: None,
            body2: None,
            body: None,
            point1: None,
            point2: None,
            point: None,
            interface1: None,
            interface2: None,
            interface: None,
            anchor: None,
            stiffness: 0.0,
            damping: 0.0,
            free_length: None,
            actuator: 0.0,
            angle0_deg: 0.0,
            torque_table: None,
            ea: None,
            length: None,
            mu: None,
            mu_static: None,
            stribeck_velocity: None,
            stiction_velocity: None,
            radius: None,
            bearing_radius: None,
        }
    }
    /// A rotational spring-damper on the angle of `joint` (revolute or cylindrical):
    /// torque `-stiffness (theta - angle0) - damping theta_dot`; `angle0` 0, no torque
    /// table, named `"rsdaN"` (N its index among the forces).
    pub fn rsda(joint: impl Into<String>, stiffness: f64, damping: f64) -> Self {
        Self {
            joint: Some(joint.into()),
            stiffness,
            damping,
            ..Self::of_kind("rsda")
        }
    }
    /// A translational spring-damper between `body1` and `body2` (a name or `"ground"`):
    /// give its ends with [`point1`](Self::point1) / [`interface1`](Self::interface1) and
    /// [`point2`](Self::point2) / [`interface2`](Self::interface2); free length the
    /// initial distance, no actuator force, named `"tsdaN"`.
    pub fn tsda(
        body1: impl Into<String>,
        body2: impl Into<String>,
        stiffness: f64,
        damping: f64,
    ) -> Self {
        Self {
            body1: Some(body1.into()),
            body2: Some(body2.into()),
            stiffness,
            damping,
            ..Self::of_kind("tsda")
        }
    }
    /// A tension-only cable from the world point `anchor` to `body` with axial stiffness
    /// `ea` (E A): give its end with [`point`](Self::point) or
    /// [`interface`](Self::interface); rest length the initial distance, no damping,
    /// named `"cableN"`.
    pub fn cable(body: impl Into<String>, anchor: [f64; 3], ea: f64) -> Self {
        Self {
            body: Some(body.into()),
            anchor: Some(anchor),
            ea: Some(ea),
            ..Self::of_kind("cable")
        }
    }
    /// Coulomb friction of `joint` (revolute, cylindrical or translational) with the
    /// coefficient `mu` from the joint's reaction; static coefficient `mu`, default
    /// Stribeck and regularisation speeds, no viscous part, named `"frictionN"`. A revolute
    /// or cylindrical joint needs its pin [`radius`](Self::radius).
    pub fn friction(joint: impl Into<String>, mu: f64) -> Self {
        Self {
            joint: Some(joint.into()),
            mu: Some(mu),
            ..Self::of_kind("friction")
        }
    }
    /// friction: the static coefficient `mu_s` (the Stribeck peak at rest).
    pub fn mu_static(mut self, mu_s: f64) -> Self {
        self.mu_static = Some(mu_s);
        self
    }
    /// friction: the Stribeck speed `v_s` (surface speed).
    pub fn stribeck_velocity(mut self, v: f64) -> Self {
        self.stribeck_velocity = Some(v);
        self
    }
    /// friction: the regularisation speed `v_eps` of `tanh(u / v_eps)` (surface speed).
    pub fn stiction_velocity(mut self, v: f64) -> Self {
        self.stiction_velocity = Some(v);
        self
    }
    /// friction: the pin radius (revolute, cylindrical).
    pub fn radius(mut self, r: f64) -> Self {
        self.radius = Some(r);
        self
    }
    /// friction: the thrust-bearing radius (revolute): the axial reaction's friction
    /// torque `mu r_b |F_axial|`.
    pub fn bearing_radius(mut self, r: f64) -> Self {
        self.bearing_radius = Some(r);
        self
    }
    /// Names the element (default: its kind and index, `"tsda0"`).
    pub fn name(mut self, name: impl Into<String>) -> Self {
        self.name = Some(name.into());
        self
    }
    /// Sets the stiffness.
    pub fn stiffness(mut self, k: f64) -> Self {
        self.stiffness = k;
        self
    }
    /// Sets the damping.
    pub fn damping(mut self, c: f64) -> Self {
        self.damping = c;
        self
    }
    /// rsda: the angle (deg) at which the spring is relaxed.
    pub fn angle0_deg(mut self, angle: f64) -> Self {
        self.angle0_deg = angle;
        self
    }
    /// rsda: a torque table `[angle_deg, torque]`, angles increasing.
    pub fn torque_table(mut self, rows: impl Into<Vec<[f64; 2]>>) -> Self {
        self.torque_table = Some(rows.into());
        self
    }
    /// tsda: the first end's point (world, t = 0).
    pub fn point1(mut self, p: [f64; 3]) -> Self {
        self.point1 = Some(p);
        self
    }
    /// tsda: the second end's point (world, t = 0).
    pub fn point2(mut self, p: [f64; 3]) -> Self {
        self.point2 = Some(p);
        self
    }
    /// tsda: the first end on an interface of `body1` (a flexible body).
    pub fn interface1(mut self, name: impl Into<String>) -> Self {
        self.interface1 = Some(name.into());
        self
    }
    /// tsda: the second end on an interface of `body2` (a flexible body).
    pub fn interface2(mut self, name: impl Into<String>) -> Self {
        self.interface2 = Some(name.into());
        self
    }
    /// tsda: the free length (default: the initial distance).
    pub fn free_length(mut self, l: f64) -> Self {
        self.free_length = Some(l);
        self
    }
    /// tsda: a constant actuator force (subtracted from the tension).
    pub fn actuator(mut self, f: f64) -> Self {
        self.actuator = f;
        self
    }
    /// cable: the body end's point (world, t = 0).
    pub fn point(mut self, p: [f64; 3]) -> Self {
        self.point = Some(p);
        self
    }
    /// cable: the body end on an interface (a flexible body).
    pub fn interface(mut self, name: impl Into<String>) -> Self {
        self.interface = Some(name.into());
        self
    }
    /// cable: the rest length (default: the initial distance).
    pub fn length(mut self, l: f64) -> Self {
        self.length = Some(l);
        self
    }
}

impl LatchSpec {
    fn of_kind(kind: &str, joint: impl Into<String>, angle_deg: f64) -> Self {
        Self {
            joint: joint.into(),
            angle_deg,
            kind: kind.into(),
            stiffness: 0.0,
            damping: 0.0,
            direction: None,
        }
    }
    /// A spring latch (`kind = "spring"`) on the angle of `joint`: at `angle_deg` it locks
    /// with the torque `-stiffness (theta - angle) - damping theta_dot`; direction: the
    /// way from 0 to `angle_deg` (`"both"` for 0).
    pub fn spring(joint: impl Into<String>, angle_deg: f64, stiffness: f64, damping: f64) -> Self {
        Self {
            stiffness,
            damping,
            ..Self::of_kind("spring", joint, angle_deg)
        }
    }
    /// A kinematic latch (`kind = "kinematic"`) on the angle of `joint`: at `angle_deg` a
    /// constraint holds the angle (plastic impact); direction as for
    /// [`spring`](Self::spring).
    pub fn kinematic(joint: impl Into<String>, angle_deg: f64) -> Self {
        Self::of_kind("kinematic", joint, angle_deg)
    }
    /// Sets the direction: `"increasing"`, `"decreasing"` or `"both"`.
    pub fn direction(mut self, direction: impl Into<String>) -> Self {
        self.direction = Some(direction.into());
        self
    }
}

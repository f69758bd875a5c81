#!/usr/bin/env python3
"""The cross-code reference suite: flexmb's scenes in fixtures/crosscode run in Exudyn.

    sh peers/setup.sh                                           # target/peers-venv
    target/peers-venv/bin/python peers/crosscode.py scenes      # (re)write the scene files
    target/peers-venv/bin/python peers/crosscode.py check       # Exudyn's reaction conventions
    target/peers-venv/bin/python peers/crosscode.py reference   # run Exudyn, write reference.json
    target/peers-venv/bin/python peers/crosscode.py reference --models door,top

`scenes` writes fixtures/crosscode/NAME.toml from the geometric parameters below: the
assembled initial positions (loop closure) and consistent initial velocities are computed
here, printed with 17 significant digits, so that both codes start on the constraint
manifold. `reference` reads those same scene files (tomllib): masses, inertias, poses,
velocities, joint points and axes, springs, cables and gravity come from the file flexmb
reads, translated into Exudyn items (`build_rigid`). The flexible pendulum's FE input
(nodes, translational mass, mode shapes) is flexmb's own, written by
`cargo test -p flexmb --test crosscode -- --ignored write_ffrf_peer_input`; Exudyn's
3-DOF nodes take no rotary inertia, flexmb's shell nodes do, and `ffrf_lagrange` (an
independent planar Lagrange model with and without it) states that model difference.

Every model runs with Exudyn's implicit generalized-alpha (index 3, spectral radius 0.9,
fixed step, Newton tolerances 1e-12 / 1e-14) at the steps H / 2^k, k = 0..4. Each sampled
quantity is Richardson-extrapolated for the method's order 2 where four consecutive steps
show that order, else taken from the three steps that agree best with 3x their spread as
the error (`converge`; the rule, the steps, the observed orders and all five raw values
are recorded in reference.json). Positions and angles converge at order 2 down to the
finest step; reactions (index-3 multipliers) carry Newton noise growing as 1/h^2 (about
5e-6 N on the door's 140 N at h = 1e-4), so theirs is the 'spread' rule on coarser steps.

Reaction conventions (checked by `check_conventions`, run before every reference): the
flexmb reaction is the force and torque ON body2 (Exudyn's marker 1) at body2's joint
point, world axes. Exudyn's ObjectJointGeneric reports ForceLocal = the force on marker
0's body in joint frame J0 (so F_body2 = -R_J0 ForceLocal). TorqueLocal is in marker 1's
frame J1 and is not simply the torque on either body: with all three rotations
constrained (translational, fixed) tau_body2 (J1) = (-T[0], T[1], T[2]); with the z
rotation free (revolute, cylindrical) tau_body2 (J1) = (-T[1], T[0], 0). Found and
checked on static equilibria with a general joint axis, gravity and an applied torque
(the reaction exactly known; `check_conventions`); the J1 frame on the swinging door,
whose total hinge reaction follows from Newton-Euler on its motion.
ObjectJointRevolute2D reports Force = the force on marker 0's body in world axes.
"""
import argparse
import contextlib
import datetime
import json
import math
import os
import platform
import sys
import time
import tomllib

import numpy as np

import warnings

warnings.simplefilter("ignore", DeprecationWarning)

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
FIX = os.path.join(ROOT, "fixtures", "crosscode")

G = 9.81


# ----------------------------------------------------------------------------- geometry
def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def rot(axis, angle):
    """Rotation matrix about a unit axis (Rodrigues)."""
    a = unit(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def quat_from_matrix(r):
    """Euler parameters [e0, e1, e2, e3] (e0 >= 0) of a rotation matrix."""
    r = np.asarray(r)
    tr = np.trace(r)
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = [0.0] * 4
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    q = np.array(q)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def matrix_from_quat(q):
    e0, e1, e2, e3 = unit(q)
    return np.array([
        [1 - 2 * (e2 * e2 + e3 * e3), 2 * (e1 * e2 - e0 * e3), 2 * (e1 * e3 + e0 * e2)],
        [2 * (e1 * e2 + e0 * e3), 1 - 2 * (e1 * e1 + e3 * e3), 2 * (e2 * e3 - e0 * e1)],
        [2 * (e1 * e3 - e0 * e2), 2 * (e2 * e3 + e0 * e1), 1 - 2 * (e1 * e1 + e2 * e2)],
    ])


def inertia_matrix(v):
    if len(v) == 3:
        return np.diag(v)
    xx, yy, zz, xy, yz, zx = v
    return np.array([[xx, xy, zx], [xy, yy, yz], [zx, yz, zz]])


def joint_frame(axis):
    """flexmb's joint frame J (docs/scene-file.md): z = axis; x = the world axis least
    aligned with z, made orthogonal; y = z x x. Columns in world axes."""
    z = unit(axis)
    e = np.eye(3)[int(np.argmin(np.abs(z)))]
    x = unit(e - (e @ z) * z)
    return np.column_stack([x, np.cross(z, x), z])


def perp(e):
    return np.array([-e[1], e[0], 0.0])


def zcross(w, r):
    """(0, 0, w) x r."""
    return np.array([-w * r[1], w * r[0], 0.0])


# ----------------------------------------------------------------------------- scene files
def f17(x):
    return repr(float(x))


def vec(v):
    return "[" + ", ".join(f17(x) for x in v) + "]"


def body_toml(name, mass, inertia, r, v, w, q=None):
    s = f'[[body]]\nname = "{name}"\nmass = {f17(mass)}\ninertia = {vec(inertia)}\nposition = {vec(r)}\n'
    if q is not None:
        s += f"orientation = {vec(q)}\n"
    s += f"velocity = {vec(v)}\nangular_velocity = {vec(w)}\n"
    return s


def joint_toml(name, kind, b1, b2, point, axis=None):
    s = f'[[joint]]\nname = "{name}"\nkind = "{kind}"\nbody1 = "{b1}"\nbody2 = "{b2}"\npoint = {vec(point)}\n'
    if axis is not None:
        s += f"axis = {vec(axis)}\n"
    return s


def sim_toml(end, comment):
    return (f"# {comment}\n# Written by peers/crosscode.py scenes (do not edit by hand: change the parameters\n"
            "# there and regenerate the scene and reference.json).\n"
            f'units = "SI"\n[simulation]\nend_time = {end}\noutput_step = 0.001\nrtol = 1e-10\natol = 1e-12\n'
            f"[effects]\n")


def scene_fourbar():
    a_len, b_len, c_len = 0.31, 0.74, 0.52
    A = np.array([0.0, 0.0, 0.0])
    D = np.array([0.82, 0.13, 0.0])
    th = math.radians(70.0)
    B = A + a_len * np.array([math.cos(th), math.sin(th), 0.0])
    # C: circle(B, b) with circle(D, c), the upper branch.
    d = np.linalg.norm(D - B)
    ex = (D - B) / d
    x = (b_len ** 2 - c_len ** 2 + d ** 2) / (2 * d)
    h = math.sqrt(b_len ** 2 - x ** 2)
    C = B + x * ex + h * perp(ex)
    if C[1] < B[1] + x * ex[1]:
        C = B + x * ex - h * perp(ex)
    e1, e2, e3 = unit(B - A), unit(C - B), unit(C - D)
    g1 = A + 0.45 * (B - A) + 0.012 * perp(e1)
    g2 = B + 0.55 * (C - B) - 0.015 * perp(e2)
    g3 = D + 0.40 * (C - D) + 0.020 * perp(e3)
    w1 = -4.0
    vB = zcross(w1, B - A)
    # vB + w2 z x (C - B) = w3 z x (C - D)
    m = np.array([[-(C - B)[1], (C - D)[1]], [(C - B)[0], -(C - D)[0]]])
    w2, w3 = np.linalg.solve(m, -vB[:2])
    v1 = zcross(w1, g1 - A)
    v2 = vB + zcross(w2, g2 - B)
    v3 = zcross(w3, g3 - D)
    s = sim_toml(2.0, "A planar four-bar under gravity (xy plane, pivots on z axes), released with the crank turning\n"
                 "# at -4 rad/s. Four revolutes with parallel axes: 3 redundant equations (the out-of-plane\n"
                 "# reactions are indeterminate). Exudyn: the same mechanism in 2D (ObjectRigidBody2D).")
    s += "gravity = [0.0, -9.81, 0.0]\n"
    s += body_toml("crank", 0.62, [0.0042, 0.0039, 0.0061, 0.0007, 0.0, 0.0], g1, v1, [0, 0, w1])
    s += body_toml("coupler", 1.35, [0.043, 0.041, 0.071, -0.0052, 0.0, 0.0], g2, v2, [0, 0, w2])
    s += body_toml("rocker", 0.94, [0.015, 0.014, 0.025, 0.0021, 0.0, 0.0], g3, v3, [0, 0, w3])
    z = [0.0, 0.0, 1.0]
    s += joint_toml("crank_pivot", "revolute", "ground", "crank", A, z)
    s += joint_toml("crank_pin", "revolute", "crank", "coupler", B, z)
    s += joint_toml("rocker_pin", "revolute", "coupler", "rocker", C, z)
    s += joint_toml("rocker_pivot", "revolute", "ground", "rocker", D, z)
    return s


def scene_door():
    tilt, az = math.radians(15.0), math.radians(25.0)
    a = np.array([math.sin(tilt) * math.cos(az), math.sin(tilt) * math.sin(az), math.cos(tilt)])
    O = np.array([0.05, -0.02, 0.1])
    gdir = np.array([0.0, 0.0, -1.0])
    u_eq = unit(gdir - (gdir @ a) * a)
    u0 = rot(a, math.radians(50.0)) @ u_eq
    n0 = np.cross(a, u0)
    g = O + 0.9 * a + 0.41 * u0 + 0.012 * n0
    r_d = np.column_stack([u0, a, n0])
    s = sim_toml(3.0, "A door on an inclined axis (15 deg from vertical) hung on two coaxial revolutes 1.3 m apart,\n"
                 "# released 50 deg from its equilibrium: 5 redundant equations; the pair's total reaction\n"
                 "# (h1+h2 columns) is determinate, each hinge's share along the axis is not.")
    s += "gravity = [0.0, 0.0, -9.81]\n"
    s += body_toml("door", 14.2, [4.5, 0.86, 5.3, 0.013, -0.021, 0.017], g, [0, 0, 0], [0, 0, 0], quat_from_matrix(r_d))
    s += joint_toml("h1", "revolute", "ground", "door", O + 0.25 * a, a)
    s += joint_toml("h2", "revolute", "ground", "door", O + 1.55 * a, a)
    return s


def scene_slider_crank():
    th = math.radians(35.0)
    r, zpin, ysl, rod = 0.12, 0.05, -0.03, 0.38
    A = np.array([0.0, 0.0, 0.0])
    B = np.array([r * math.cos(th), r * math.sin(th), zpin])
    xc = B[0] + math.sqrt(rod ** 2 - (B[1] - ysl) ** 2)
    C = np.array([xc, ysl, zpin])
    g1 = np.array([0.04 * math.cos(th + math.radians(10)), 0.04 * math.sin(th + math.radians(10)), 0.02])
    e2 = unit(C - B)
    g2 = B + 0.45 * (C - B) + 0.01 * perp(e2) + np.array([0, 0, 0.004])
    g3 = np.array([xc, ysl, 0.0])
    w1 = 7.0
    vB = zcross(w1, B - A)
    w2 = -vB[1] / (C - B)[0]
    vC = vB + zcross(w2, C - B)
    v1 = zcross(w1, g1 - A)
    v2 = vB + zcross(w2, g2 - B)
    v3 = np.array([vC[0], 0.0, 0.0])
    s = sim_toml(1.5, "An offset slider-crank with a spatial joint set that is not redundant: crank revolute to\n"
                 "# ground (pin 5 cm out of the crank plane), spherical crank-rod, cylindrical rod-slider\n"
                 "# (axis z), translational slider-ground (along x); a spring pushes the slider; gravity -y;\n"
                 "# the crank starts at 7 rad/s.")
    s += "gravity = [0.0, -9.81, 0.0]\n"
    s += body_toml("crank", 0.55, [6.1e-4, 5.4e-4, 9.8e-4, 4e-5, -3e-5, 2e-5], g1, v1, [0, 0, w1])
    s += body_toml("rod", 0.42, [2.1e-4, 5.3e-3, 5.4e-3, 1.5e-4, 2e-5, -1e-5], g2, v2, [0, 0, w2])
    s += body_toml("slider", 0.9, [4e-4, 6e-4, 5e-4, 2e-5, 1e-5, -3e-5], g3, v3, [0, 0, 0])
    s += joint_toml("crank_pivot", "revolute", "ground", "crank", A, [0, 0, 1])
    s += joint_toml("crank_pin", "spherical", "crank", "rod", B)
    s += joint_toml("rod_slider", "cylindrical", "rod", "slider", C, [0, 0, 1])
    s += joint_toml("guide", "translational", "ground", "slider", g3, [1, 0, 0])
    s += ('[[force]]\nkind = "tsda"\nname = "spring"\nbody1 = "ground"\nbody2 = "slider"\n'
          f"point1 = {vec([0.62, ysl, 0.0])}\npoint2 = {vec(g3)}\nstiffness = 260.0\ndamping = 1.5\nfree_length = 0.22\n")
    return s


def scene_top():
    O = np.array([0.013, -0.021, 0.004])
    r0 = rot([math.cos(math.radians(30)), math.sin(math.radians(30)), 0.0], math.radians(25.0))
    g = O + r0 @ np.array([0.0, 0.0, 0.07])
    w = 55.0 * r0[:, 2] + np.array([0.0, 0.0, 1.1])
    v = np.cross(w, g - O)
    s = sim_toml(1.2, "A heavy top: a spinning body on a spherical joint to ground, its centre of mass 7 cm up its\n"
                 "# figure axis (body z), tilted 25 deg, spin 55 rad/s plus 1.1 rad/s about the vertical;\n"
                 "# slightly asymmetric inertia with products.")
    s += "gravity = [0.0, 0.0, -9.81]\n"
    s += body_toml("top", 0.5, [4.6e-4, 4.1e-4, 7.4e-4, 1.2e-5, -0.8e-5, 0.6e-5], g, v, w, quat_from_matrix(r0))
    s += joint_toml("pivot", "spherical", "ground", "top", O)
    return s


def scene_cable():
    anchor = np.array([0.05, -0.03, 2.2])
    r0 = rot([1.0, 2.0, 0.5], math.radians(10.0))
    g = np.array([0.21, 0.12, 1.05])
    p = g + r0 @ np.array([0.03, -0.02, 0.11])
    l_init = np.linalg.norm(p - anchor)
    l0 = round(l_init - 0.05, 6)
    s = sim_toml(1.5, "A body hanging on a cable (tension only, no damping) from a fixed anchor, released with the\n"
                 "# cable 5 cm stretched and a sideways velocity and spin: it bounces, the cable goes slack and\n"
                 "# taut again, and it swings and tumbles.")
    s += "gravity = [0.0, 0.0, -9.81]\n"
    s += body_toml("box", 2.3, [0.031, 0.024, 0.017, 0.0021, -0.0013, 0.0009], g, [0.35, -0.2, 0.0],
                   [0.4, -0.9, 1.3], quat_from_matrix(r0))
    s += (f'[[force]]\nkind = "cable"\nname = "cable"\nbody = "box"\npoint = {vec(p)}\nanchor = {vec(anchor)}\n'
          f"ea = 3400.0\nlength = {f17(l0)}\ndamping = 0.0\n")
    return s


SCENES = {
    "fourbar": scene_fourbar,
    "door": scene_door,
    "slider_crank": scene_slider_crank,
    "top": scene_top,
    "cable": scene_cable,
}


def write_scenes():
    os.makedirs(FIX, exist_ok=True)
    for name, f in SCENES.items():
        path = os.path.join(FIX, name + ".toml")
        with open(path, "w") as fh:
            fh.write(f())
        print("wrote", os.path.relpath(path, ROOT))


# ----------------------------------------------------------------------------- Exudyn side
@contextlib.contextmanager
def stdout_to_stderr():
    """Everything Exudyn prints (C++ std::cout too) goes to stderr."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def settings(end, h, redundant=False):
    import exudyn as exu
    ss = exu.SimulationSettings()
    ti = ss.timeIntegration
    ti.endTime = end
    ti.numberOfSteps = int(round(end / h))
    ti.verboseMode = 0
    ti.adaptiveStep = False
    ti.newton.relativeTolerance = 1e-12
    ti.newton.absoluteTolerance = 1e-14
    ti.generalizedAlpha.spectralRadius = 0.9
    ss.solution.file.write = False
    ss.solution.sensors.writePeriod = OUT_DT
    ss.displayStatistics = False
    ss.displayComputationTime = False
    if redundant:
        # dependent constraint equations: a dense solver that tolerates the singular rows
        ss.linearSolverType = exu.LinearSolverType.EigenDense
        ss.linearSolver.ignoreSingularJacobian = True
    return ss


OUT_DT = 1e-3


class Run:
    """Exudyn sensors sampled every OUT_DT: `series[name]` over `t`."""

    def __init__(self, mbs, sensors, post):
        self.mbs, self.sensors, self.post = mbs, sensors, post

    def collect(self, end):
        data = {k: np.asarray(self.mbs.GetSensorStoredData(s)) for k, s in self.sensors.items()}
        t = next(iter(data.values()))[:, 0]
        n = int(round(end / OUT_DT)) + 1
        # the sensor rows are written at the steps that reach each multiple of OUT_DT
        want = np.arange(n) * OUT_DT
        idx = [int(np.argmin(np.abs(t - w))) for w in want]
        if max(abs(t[i] - w) for i, w in zip(idx, want)) > 1e-9:
            raise RuntimeError("sensor rows do not fall on the output times")
        raw = {k: v[idx, 1:] for k, v in data.items()}
        return want, self.post(want, raw)


def sensor(mbs, kind, number, var, **kw):
    import exudyn as exu
    import exudyn.itemInterface as eii
    ov = getattr(exu.OutputVariableType, var)
    if kind == "body":
        return mbs.AddSensor(eii.SensorBody(bodyNumber=number, outputVariableType=ov, storeInternal=True, **kw))
    if kind == "node":
        return mbs.AddSensor(eii.SensorNode(nodeNumber=number, outputVariableType=ov, storeInternal=True, **kw))
    if kind == "object":
        return mbs.AddSensor(eii.SensorObject(objectNumber=number, outputVariableType=ov, storeInternal=True, **kw))
    if kind == "superelement":
        return mbs.AddSensor(eii.SensorSuperElement(bodyNumber=number, outputVariableType=ov, storeInternal=True, **kw))
    raise ValueError(kind)


CONSTRAINED = {
    "revolute": [1, 1, 1, 1, 1, 0],
    "cylindrical": [1, 1, 0, 1, 1, 0],
    "translational": [0, 1, 1, 1, 1, 1],
    "spherical": [1, 1, 1, 0, 0, 0],
    "fixed": [1, 1, 1, 1, 1, 1],
}


def exudyn_joint_frame(kind, axis):
    """The Exudyn joint frame J0 (world, t = 0): z = axis for revolute / cylindrical (the free
    rotation and translation axis of ObjectJointGeneric), x = axis for translational."""
    if kind == "spherical" or kind == "fixed":
        return np.eye(3)
    j = joint_frame(axis)
    if kind == "translational":
        return np.column_stack([j[:, 2], j[:, 0], j[:, 1]])
    return j


def body2_reaction(kind, r_j0, r_j1, force_local, torque_local):
    """Reaction on body2 (marker 1) in world axes from Exudyn's generic-joint outputs:
    ForceLocal in J0 (marker 0's frame), TorqueLocal in J1 (marker 1's frame; the two
    differ by the free rotation of a revolute or cylindrical joint)."""
    f = -r_j0 @ force_local
    if kind in ("revolute", "cylindrical"):
        t = r_j1 @ np.array([-torque_local[1], torque_local[0], 0.0])
    else:
        t = r_j1 @ (np.array([-1.0, 1.0, 1.0]) * torque_local)
    return f, t


def build_rigid(scene, h, planar=False):
    """Exudyn model of a rigid-body scene; returns (mbs, ss, Run)."""
    import exudyn as exu
    import exudyn.itemInterface as eii
    from exudyn.utilities import RigidBodyInertia

    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    end = scene["simulation"]["end_time"]
    gvec = np.array(scene.get("effects", {}).get("gravity", [0.0, 0.0, 0.0]))
    ground = mbs.AddObject(eii.ObjectGround())
    bodies = {}
    sensors = {}
    for b in scene["body"]:
        q = b.get("orientation", [1.0, 0.0, 0.0, 0.0])
        a = matrix_from_quat(q)
        r = np.array(b["position"])
        v = np.array(b.get("velocity", [0, 0, 0]))
        w = np.array(b.get("angular_velocity", [0, 0, 0]))
        ib = inertia_matrix(b["inertia"])
        if planar:
            assert np.allclose(a, np.eye(3)) and abs(r[2]) < 1e-14
            n = mbs.AddNode(eii.NodeRigidBody2D(referenceCoordinates=[r[0], r[1], 0.0],
                                                initialVelocities=[v[0], v[1], w[2]]))
            o = mbs.AddObject(eii.ObjectRigidBody2D(nodeNumber=n, physicsMass=b["mass"], physicsInertia=ib[2, 2]))
            if gvec @ gvec > 0:
                mm = mbs.AddMarker(eii.MarkerBodyMass(bodyNumber=o))
                mbs.AddLoad(eii.LoadMassProportional(markerNumber=mm, loadVector=list(gvec)))
            sensors[b["name"] + ":coords"] = sensor(mbs, "node", n, "Coordinates")
            sensors[b["name"] + ":vel"] = sensor(mbs, "node", n, "Coordinates_t")
        else:
            d = mbs.CreateRigidBody(inertia=RigidBodyInertia(mass=b["mass"], inertiaTensor=ib),
                                    referencePosition=list(r), referenceRotationMatrix=a,
                                    initialVelocity=list(v), initialAngularVelocity=list(w),
                                    gravity=list(gvec), returnDict=True)
            n, o = d["nodeNumber"], d["bodyNumber"]
            sensors[b["name"] + ":pos"] = sensor(mbs, "body", o, "Position")
            sensors[b["name"] + ":rot"] = sensor(mbs, "node", n, "RotationMatrix")
            sensors[b["name"] + ":vel"] = sensor(mbs, "body", o, "Velocity")
            sensors[b["name"] + ":omega"] = sensor(mbs, "body", o, "AngularVelocity")
        bodies[b["name"]] = dict(node=n, obj=o, r0=r, a0=a, mass=b["mass"], inertia=ib)
    joints = []
    for j in scene.get("joint", []):
        if j["name"] in scene.get("_skip_joints", []):
            continue
        kind = j["kind"]
        p = np.array(j["point"])
        item = lambda name: ground if name == "ground" else bodies[name]["obj"]
        frame0 = lambda name: (np.zeros(3), np.eye(3)) if name == "ground" else (bodies[name]["r0"], bodies[name]["a0"])
        if planar:
            assert kind == "revolute"
            m = []
            for bn in (j["body1"], j["body2"]):
                r0, _ = frame0(bn)
                m.append(mbs.AddMarker(eii.MarkerBodyPosition(bodyNumber=item(bn), localPosition=list(p - r0))))
            o = mbs.AddObject(eii.ObjectJointRevolute2D(markerNumbers=m))
            sensors[j["name"] + ":force"] = sensor(mbs, "object", o, "Force")
            joints.append(dict(name=j["name"], kind=kind, obj=o, b1=j["body1"], b2=j["body2"]))
            continue
        aj = exudyn_joint_frame(kind, j.get("axis", [0, 0, 1]))
        m = []
        for bn in (j["body1"], j["body2"]):
            r0, a0 = frame0(bn)
            m.append(mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=item(bn),
                                                       localHT=exu.HT(rotation=a0.T @ aj, translation=list(a0.T @ (p - r0))))))
        o = mbs.AddObject(eii.ObjectJointGeneric(markerNumbers=m, constrainedAxes=CONSTRAINED[kind]))
        sensors[j["name"] + ":force"] = sensor(mbs, "object", o, "ForceLocal")
        sensors[j["name"] + ":torque"] = sensor(mbs, "object", o, "TorqueLocal")
        joints.append(dict(name=j["name"], kind=kind, obj=o, b1=j["body1"], b2=j["body2"], aj=aj, point=p))
    springs = []
    for f in scene.get("force", []):
        if f["kind"] == "tsda":
            mk = []
            for bn, pt in ((f.get("body1", "ground"), f["point1"]), (f["body2"], f["point2"])):
                if bn == "ground":
                    mk.append(mbs.AddMarker(eii.MarkerBodyPosition(bodyNumber=ground, localPosition=list(pt))))
                else:
                    bb = bodies[bn]
                    mk.append(mbs.AddMarker(eii.MarkerBodyPosition(bodyNumber=bb["obj"],
                                                                   localPosition=list(bb["a0"].T @ (np.array(pt) - bb["r0"])))))
            mbs.AddObject(eii.ObjectConnectorSpringDamper(markerNumbers=mk, referenceLength=f["free_length"],
                                                          stiffness=f["stiffness"], damping=f["damping"]))
            springs.append(("tsda", f))
        elif f["kind"] == "cable":
            bb = bodies[f["body"]]
            local = bb["a0"].T @ (np.array(f["point"]) - bb["r0"])
            m0 = mbs.AddMarker(eii.MarkerBodyPosition(bodyNumber=ground, localPosition=list(f["anchor"])))
            m1 = mbs.AddMarker(eii.MarkerBodyPosition(bodyNumber=bb["obj"], localPosition=list(local)))

            def cable_force(mbs_, t, item, dl, dl_t, k, c, f0):
                # flexmb: tension max(0, EA/L0 (L - L0) + c L_dot) when L > L0, else 0
                if dl <= 0.0:
                    return 0.0
                return max(0.0, k * dl + c * dl_t)

            mbs.AddObject(eii.ObjectConnectorSpringDamper(markerNumbers=[m0, m1], referenceLength=f["length"],
                                                          stiffness=f["ea"] / f["length"], damping=f.get("damping", 0.0),
                                                          springForceUserFunction=cable_force))
            springs.append(("cable", dict(f, local=local)))
        else:
            raise ValueError("force kind " + f["kind"])
    mbs.Assemble()
    ss = settings(end, h, redundant=scene.get("_redundant", False))

    def post(t, raw):
        """Exudyn's sensors -> flexmb's results.csv columns."""
        out = {}
        rots = {}
        for name, bd in bodies.items():
            if planar:
                c = raw[name + ":coords"]
                cv = raw[name + ":vel"]
                out[name + ".x"] = bd["r0"][0] + c[:, 0]
                out[name + ".y"] = bd["r0"][1] + c[:, 1]
                out[name + ".z"] = np.zeros(len(t))
                out[name + ".vx"], out[name + ".vy"], out[name + ".wz"] = cv[:, 0], cv[:, 1], cv[:, 2]
                out[name + ".phi"] = c[:, 2]
                rots[name] = np.array([rot([0, 0, 1], ph) for ph in c[:, 2]])
                ke = 0.5 * bd["mass"] * (cv[:, 0] ** 2 + cv[:, 1] ** 2) + 0.5 * bd["inertia"][2, 2] * cv[:, 2] ** 2
            else:
                pos = raw[name + ":pos"]
                for k, ax in enumerate("xyz"):
                    out[f"{name}.{ax}"] = pos[:, k]
                    out[f"{name}.v{ax}"] = raw[name + ":vel"][:, k]
                    out[f"{name}.w{ax}"] = raw[name + ":omega"][:, k]
                rm = raw[name + ":rot"].reshape(-1, 3, 3)
                rots[name] = rm
                qs = []
                prev = quat_from_matrix(bd["a0"])
                for r_ in rm:
                    qq = quat_from_matrix(r_)
                    if qq @ prev < 0:
                        qq = -qq
                    qs.append(qq)
                    prev = qq
                qs = np.array(qs)
                for k in range(4):
                    out[f"{name}.e{k}"] = qs[:, k]
                om = raw[name + ":omega"]
                v_ = raw[name + ":vel"]
                ke = np.array([0.5 * bd["mass"] * v_[i] @ v_[i]
                               + 0.5 * (rm[i].T @ om[i]) @ bd["inertia"] @ (rm[i].T @ om[i]) for i in range(len(t))])
            out.setdefault("energy.kinetic", np.zeros(len(t)))
            out["energy.kinetic"] = out["energy.kinetic"] + ke
            pe = -bd["mass"] * np.array([gvec @ np.array([out[name + ".x"][i], out[name + ".y"][i], out[name + ".z"][i]])
                                         for i in range(len(t))])
            out.setdefault("energy.potential", np.zeros(len(t)))
            out["energy.potential"] = out["energy.potential"] + pe
        for kind, f in springs:
            if kind == "tsda":
                p1 = np.array(f["point1"])
                bb = bodies[f["body2"]]
                loc = bb["a0"].T @ (np.array(f["point2"]) - bb["r0"])
                p2 = np.array([[out[f["body2"] + "." + ax][i] for ax in "xyz"] for i in range(len(t))]) + \
                    np.einsum("nij,j->ni", rots[f["body2"]], loc)
                ln = np.linalg.norm(p2 - p1, axis=1)
                out["energy.potential"] = out["energy.potential"] + 0.5 * f["stiffness"] * (ln - f["free_length"]) ** 2
            else:
                nm = f["body"]
                p2 = np.array([[out[nm + "." + ax][i] for ax in "xyz"] for i in range(len(t))]) + \
                    np.einsum("nij,j->ni", rots[nm], f["local"])
                ln = np.linalg.norm(p2 - np.array(f["anchor"]), axis=1)
                out["cable.length"] = ln
                k = f["ea"] / f["length"]
                out["energy.potential"] = out["energy.potential"] + 0.5 * k * np.maximum(ln - f["length"], 0.0) ** 2
        for jd in joints:
            nm = jd["name"]
            if planar:
                fo = -raw[nm + ":force"]
                out[nm + ".fx"], out[nm + ".fy"] = fo[:, 0], fo[:, 1]
                phi1 = out[jd["b1"] + ".phi"] if jd["b1"] != "ground" else 0.0
                out[nm + ".angle"] = np.degrees(out[jd["b2"] + ".phi"] - phi1)
                continue
            fs, ts = [], []
            for i in range(len(t)):
                r_j0 = jd["aj"] if jd["b1"] == "ground" else rots[jd["b1"]][i] @ bodies[jd["b1"]]["a0"].T @ jd["aj"]
                r_j1 = rots[jd["b2"]][i] @ bodies[jd["b2"]]["a0"].T @ jd["aj"]
                f_, t_ = body2_reaction(jd["kind"], r_j0, r_j1, raw[nm + ":force"][i], raw[nm + ":torque"][i])
                fs.append(f_)
                ts.append(t_)
            fs, ts = np.array(fs), np.array(ts)
            for k, ax in enumerate("xyz"):
                out[f"{nm}.f{ax}"] = fs[:, k]
                out[f"{nm}.t{ax}"] = ts[:, k]
            # body2's joint point now (the torque's reference point)
            bb = bodies[jd["b2"]]
            loc = bb["a0"].T @ (jd["point"] - bb["r0"])
            out[nm + ":p2"] = np.array([[out[jd["b2"] + "." + ax][i] for ax in "xyz"] for i in range(len(t))]) + \
                np.einsum("nij,j->ni", rots[jd["b2"]], loc)
            if jd["kind"] in ("revolute", "cylindrical"):
                # relative rotation angle about the axis, from t = 0 (flexmb's NAME.angle)
                ang = []
                for i in range(len(t)):
                    a1 = np.eye(3) if jd["b1"] == "ground" else rots[jd["b1"]][i] @ bodies[jd["b1"]]["a0"].T
                    a2 = rots[jd["b2"]][i] @ bodies[jd["b2"]]["a0"].T
                    rel = a1.T @ a2  # world-at-t0 axes
                    xj, yj = jd["aj"][:, 0], jd["aj"][:, 1]
                    ang.append(math.atan2(yj @ rel @ xj, xj @ rel @ xj))
                out[nm + ".angle"] = np.degrees(np.unwrap(np.array(ang)))
        return out

    return mbs, ss, Run(mbs, sensors, post)


# ----------------------------------------------------------------------------- the flexible pendulum
def build_ffrf(h):
    """The FFRF pendulum (as xtask/bench/exudyn_ffrf.py): FEMinterface with flexmb's nodes,
    translational mass and fixed-interface modes; reduced stiffness diag(omega^2); gravity as
    exact nodal forces; the hinge a MarkerSuperElementRigid on the root nodes."""
    import exudyn as exu
    import exudyn.itemInterface as eii
    import scipy.sparse as sp
    from exudyn.FEM import FEMinterface, ObjectFFRFreducedOrderInterface

    scene = load_scene("ffrf")
    with open(os.path.join(FIX, "ffrf", "fe-input.json")) as f:
        d = json.load(f)
    nodes = np.asarray(d["nodes"], dtype=float)
    nn = nodes.shape[0]
    trip = np.asarray(d["mass_triplets"], dtype=float)
    mmat = sp.csr_matrix((trip[:, 2], (trip[:, 0].astype(int), trip[:, 1].astype(int))), shape=(3 * nn, 3 * nn))
    phi = np.asarray(d["modes"], dtype=float).T
    lam = np.asarray(d["eigenvalues"], dtype=float)
    root = [int(i) for i in d["root_nodes"]]
    tip = int(d["tip_node"])
    gvec = np.array(scene["effects"]["gravity"])
    hinge_axis = np.array(scene["joint"][0]["axis"])
    hinge_point = np.array(d["hinge_point"])
    end = scene["simulation"]["end_time"]

    fem = FEMinterface()
    fem.nodes = {"Position": nodes}
    fem.massMatrix = mmat
    fem.stiffnessMatrix = sp.csr_matrix((3 * nn, 3 * nn))
    fem.modeBasis = {"matrix": phi, "type": "NormalModes"}
    fem.eigenValues = lam.copy()
    cms = ObjectFFRFreducedOrderInterface(fem)
    cms.stiffnessMatrixReduced = np.diag(lam)
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    ffrf = cms.AddObjectFFRFreducedOrder(mbs, positionRef=[0, 0, 0], initialVelocity=[0, 0, 0],
                                         initialAngularVelocity=[0, 0, 0], massProportionalDamping=0,
                                         stiffnessProportionalDamping=0, gravity=[0, 0, 0])
    o = ffrf["oFFRFreducedOrder"]
    f_grav = np.asarray(mmat @ np.tile(gvec, nn)).reshape(nn, 3)
    m_nodal = f_grav @ gvec / (gvec @ gvec)
    assert np.abs(f_grav - np.outer(m_nodal, gvec)).max() <= 1e-12 * np.abs(f_grav).max()
    mg = mbs.AddMarker(eii.MarkerSuperElementPosition(bodyNumber=o, meshNodeNumbers=list(range(nn)),
                                                      weightingFactors=list(m_nodal / m_nodal.sum())))
    mbs.AddLoad(eii.LoadForceVector(markerNumber=mg, loadVector=list(m_nodal.sum() * gvec)))
    w = np.ones(len(root)) / len(root)
    avg = w @ nodes[root]
    aj = joint_frame(hinge_axis)
    m_root = mbs.AddMarker(eii.MarkerSuperElementRigid(bodyNumber=o, meshNodeNumbers=root, weightingFactors=list(w),
                                                       localHT=exu.HT(rotation=aj, translation=list(hinge_point - avg)),
                                                       useAlternativeApproach=False))
    ground = mbs.AddObject(eii.ObjectGround())
    m_ground = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=ground, localHT=exu.HT(rotation=aj, translation=list(hinge_point))))
    j = mbs.AddObject(eii.ObjectJointGeneric(markerNumbers=[m_ground, m_root], constrainedAxes=CONSTRAINED["revolute"]))
    sensors = {
        "tip": sensor(mbs, "superelement", o, "Position", meshNodeNumber=tip),
        "rot": sensor(mbs, "node", ffrf["nRigidBody"], "RotationMatrix"),
        "q": sensor(mbs, "node", ffrf["nGenericODE2"], "Coordinates"),
        "force": sensor(mbs, "object", j, "ForceLocal"),
        "torque": sensor(mbs, "object", j, "TorqueLocal"),
    }
    mbs.Assemble()
    ss = settings(end, h)
    ss.timeIntegration.newton.relativeTolerance = 1e-10
    ss.timeIntegration.newton.absoluteTolerance = 1e-12

    def post(t, raw):
        out = {}
        for k, ax in enumerate("xyz"):
            out["panel.tip." + ax] = raw["tip"][:, k]
        q = raw["q"]
        defl = q @ phi[3 * tip:3 * tip + 3, :].T  # body axes
        for k, ax in enumerate("uvw"):
            out["panel.tip." + ax] = defl[:, k]
        rm = raw["rot"].reshape(-1, 3, 3)
        xj, yj = aj[:, 0], aj[:, 1]
        out["hinge.angle"] = np.degrees(np.unwrap([math.atan2(yj @ r_ @ xj, xj @ r_ @ xj) for r_ in rm]))
        fs, ts = [], []
        for i in range(len(t)):
            f_, t_ = body2_reaction("revolute", aj, rm[i] @ aj, raw["force"][i], raw["torque"][i])
            fs.append(f_)
            ts.append(t_)
        fs = np.array(fs)
        for k, ax in enumerate("xyz"):
            out["hinge.f" + ax] = fs[:, k]
        return out

    return mbs, ss, Run(mbs, sensors, post)


def ffrf_lagrange(rotary):
    """An independent model of the flexible pendulum: the planar Lagrange equations of the
    panel (hinge angle theta about y, modal coordinates q; the load and the hinge are
    symmetric about the panel's centre line, so the motion is planar and torsion is not
    excited) from the same FE data, T = 1/2 xdot^T M(q) xdot with the nodal mass exactly
    (M_ij = m_ij I3 on the translations: r_i = A(theta) (x_i + Phi_i q)), gravity from the
    first mass moment, K = diag(omega^2); with `rotary`, the shell's rotational mass block too
    (the node rotations theta e_y + Phi_r q: flexmb's model; without it, Exudyn's 3-DOF
    nodes). Integrated by scipy's DOP853 at rtol 1e-12. Returns the suite's ffrf columns
    at the output times."""
    import scipy.sparse as sp
    from scipy.integrate import solve_ivp
    scene = load_scene("ffrf")
    with open(os.path.join(FIX, "ffrf", "fe-input.json")) as f:
        d = json.load(f)
    x_nodes = np.asarray(d["nodes"], dtype=float)
    nn = len(x_nodes)

    def dense(key):
        t = np.asarray(d[key], dtype=float)
        return sp.csr_matrix((t[:, 2], (t[:, 0].astype(int), t[:, 1].astype(int))), shape=(3 * nn, 3 * nn)).toarray()

    m = dense("mass_triplets")
    phi = np.asarray(d["modes"], dtype=float).T
    lam = np.asarray(d["eigenvalues"], dtype=float)
    n = phi.shape[1]
    tip = int(d["tip_node"])
    g = np.array(scene["effects"]["gravity"])
    x0 = x_nodes.flatten()
    s_y = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])  # e_y x
    ss = np.kron(np.eye(nn), s_y)
    sphi = ss @ phi
    mqq = phi.T @ m @ phi
    mcol = m @ np.tile(np.eye(3), (nn, 1))
    rtt, rtq = 0.0, np.zeros(n)
    if rotary:
        mr = dense("rotary_mass_triplets")
        pr = np.asarray(d["modes_rotations"], dtype=float).T
        e = np.tile([0.0, 1.0, 0.0], nn)
        rtt, rtq, mqq = e @ mr @ e, e @ mr @ pr, mqq + pr.T @ mr @ pr

    def rot_y(th):
        c, s_ = math.cos(th), math.sin(th)
        return np.array([[c, 0, s_], [0, 1, 0], [-s_, 0, c]])

    def accel(y):
        th, q, thd, qd = y[0], y[1:1 + n], y[1 + n], y[2 + n:]
        u = x0 + phi @ q
        su = ss @ u
        mg = np.empty((n + 1, n + 1))
        mg[0, 0] = su @ m @ su + rtt
        mg[0, 1:] = mg[1:, 0] = su @ m @ phi + rtq
        mg[1:, 1:] = mqq
        d_tt = 2 * sphi.T @ m @ su
        d_tq = sphi.T @ m @ phi
        c = np.zeros(n + 1)
        c[0] = (d_tt @ qd) * thd + (qd @ d_tq) @ qd
        c[1:] = (qd @ d_tq) * thd - 0.5 * d_tt * thd ** 2 - thd * (d_tq @ qd)
        a = rot_y(th)
        da = np.array([[-math.sin(th), 0, math.cos(th)], [0, 0, 0], [-math.cos(th), 0, -math.sin(th)]])
        dv = np.zeros(n + 1)
        dv[0] = -(da.T @ g) @ (mcol.T @ u)
        dv[1:] = -(mcol @ (a.T @ g)) @ phi + lam * q
        return np.linalg.solve(mg, -c - dv)

    def rhs(t, y):
        return np.concatenate([y[1 + n:], accel(y)])

    end = scene["simulation"]["end_time"]
    t_out = np.arange(int(round(end / OUT_DT)) + 1) * OUT_DT
    sol = solve_ivp(rhs, (0.0, end), np.zeros(2 * n + 2), method="DOP853", rtol=1e-12, atol=1e-14, t_eval=t_out)
    out = {k: [] for k in ("panel.tip.x", "panel.tip.z", "panel.tip.w", "hinge.angle", "hinge.fx", "hinge.fz")}
    m_total = mcol[0::3, 0].sum()
    for k in range(len(t_out)):
        y = sol.y[:, k]
        th, q, thd, qd = y[0], y[1:1 + n], y[1 + n], y[2 + n:]
        acc = accel(y)
        a = rot_y(th)
        u = x0 + phi @ q
        tip_w = a @ u[3 * tip:3 * tip + 3]
        out["panel.tip.x"].append(tip_w[0])
        out["panel.tip.z"].append(tip_w[2])
        out["panel.tip.w"].append(phi[3 * tip + 2] @ q)
        out["hinge.angle"].append(math.degrees(th))
        # the hinge force on the panel: dp/dt - m g, p the linear momentum
        su = ss @ u
        rdd_b = thd ** 2 * (ss @ su) + acc[0] * su + 2 * thd * (sphi @ qd) + phi @ acc[1:]
        pdot = a @ (mcol.T @ rdd_b)
        f = pdot - m_total * g
        out["hinge.fx"].append(f[0])
        out["hinge.fz"].append(f[2])
    return t_out, {k: np.array(v) for k, v in out.items()}


# ----------------------------------------------------------------------------- the suite
def load_scene(name):
    path = os.path.join(FIX, name + ".toml") if name != "ffrf" else os.path.join(FIX, "ffrf", "ffrf.toml")
    with open(path, "rb") as f:
        return tomllib.load(f)


def samples(columns, times):
    return [dict(kind="value", column=c, t=t) for c in columns for t in times]


def crossings(column, level, count):
    return [dict(kind="crossing", column=column, level=level, index=k) for k in range(1, count + 1)]


MODELS = {
    "fourbar": dict(
        h=1e-3, planar=True,
        quantities=samples(["crank_pivot.angle", "rocker_pivot.angle", "coupler.x", "coupler.y",
                            "crank_pivot.fx", "crank_pivot.fy", "rocker_pivot.fx", "rocker_pivot.fy",
                            "energy.kinetic"], [0.5, 1.0, 1.5, 2.0])
        + crossings("crank_pivot.angle", -180.0, 1) + crossings("rocker_pivot.angle", 30.0, 3)),
    "door": dict(
        # Exudyn: h1 alone (see group_columns); h2 is the same constraint manifold
        h=1e-3, skip_joints=["h2"],
        quantities=samples(["h1.angle", "door.x", "door.y", "door.z", "h1+h2.fx", "h1+h2.fy", "h1+h2.fz",
                            "h1+h2.tx", "h1+h2.ty", "h1+h2.tz", "energy.kinetic"], [0.75, 1.5, 2.25, 3.0])
        + crossings("h1.angle", -90.0, 2)),
    # not in the default run: the door with both hinges in Exudyn (EigenDense with
    # ignoreSingularJacobian), to show that its reactions do not converge (docs/crosscode.md)
    "door_redundant": dict(
        h=1e-3, redundant=True, scene="door",
        quantities=samples(["h1.angle", "h1+h2.fx", "h1+h2.fz", "h1+h2.tx"], [0.75, 1.5])),
    "slider_crank": dict(
        h=1e-3,
        # (crank_pivot.fz, guide.fz and guide.tz are zero: the cylindrical joint passes no
        # force along z nor torque about it; not sampled)
        quantities=samples(["slider.x", "crank_pivot.angle", "rod.wz", "crank_pivot.fx", "crank_pivot.fy",
                            "crank_pivot.tx", "crank_pivot.ty", "guide.fy", "guide.tx", "guide.ty",
                            "crank_pin.fx", "crank_pin.fy", "energy.kinetic"],
                           [0.3, 0.6, 0.9, 1.2, 1.5])),
    "top": dict(
        h=5e-4,
        quantities=samples(["top.x", "top.y", "top.z", "top.e1", "top.e2", "top.e3", "pivot.fx", "pivot.fy",
                            "pivot.fz"], [0.3, 0.6, 0.9, 1.2])
        + crossings("top.z", 0.03, 3)),
    "cable": dict(
        # the slack kinks limit the order: smaller steps
        h=1.25e-4,
        quantities=samples(["box.x", "box.y", "box.z", "box.e1", "box.e2", "box.e3", "box.wx", "box.wz",
                            "cable.length"], [0.25, 0.5, 0.75, 1.0, 1.25, 1.5])
        + crossings("cable.length", "length", 4)),
    "ffrf": dict(
        # the 192 Hz mode's phase error ~ (omega h)^2 omega t: order 2 sets in below 3e-5
        h=6.25e-5,
        quantities=samples(["panel.tip.x", "panel.tip.z", "panel.tip.w", "hinge.angle", "hinge.fx", "hinge.fz"],
                           [0.25, 0.5, 0.75, 1.0])),
}


def crossing_time(t, x, level, index):
    """Time of the index-th crossing of `level` (either direction), linear between samples."""
    s = x - level
    k = 0
    for i in range(len(s) - 1):
        if s[i] == 0.0 or s[i] * s[i + 1] < 0.0:
            k += 1
            if k == index:
                return t[i] + (t[i + 1] - t[i]) * s[i] / (s[i] - s[i + 1])
    return float("nan")


def evaluate(q, t, series, scene):
    if q["kind"] == "value":
        i = int(round(q["t"] / OUT_DT))
        return float(series[q["column"]][i])
    level = scene["force"][0]["length"] if q["level"] == "length" else q["level"]
    q["level_value"] = level
    return float(crossing_time(t, series[q["column"]], level, q["index"]))


DEFAULT = ["fourbar", "door", "slider_crank", "top", "cable", "ffrf"]


def group_columns(name, series):
    """The door's coaxial pair: flexmb's `h1+h2.*` columns are the pair's total reaction on
    the door at h1's point. Exudyn runs the door on h1 alone: its reaction is that total
    (the same rigid door, the same constraint manifold: h2 adds only dependent equations).
    With both hinges (ObjectJointGeneric x 2, EigenDense with ignoreSingularJacobian) the
    motion is the same to 1e-12 but the reactions' sum does not converge with the step
    (the multipliers of the dropped rows are noise): not a reference."""
    if name == "door_redundant":
        p1, p2 = series["h1:p2"], series["h2:p2"]
        f2 = np.column_stack([series["h2.f" + a] for a in "xyz"])
        arm = np.cross(p2 - p1, f2)
        for k, a in enumerate("xyz"):
            series["h1+h2.f" + a] = series["h1.f" + a] + series["h2.f" + a]
            series["h1+h2.t" + a] = series["h1.t" + a] + series["h2.t" + a] + arm[:, k]
        return
    if name != "door":
        return
    for a in "xyz":
        series["h1+h2.f" + a] = series["h1.f" + a]
        series["h1+h2.t" + a] = series["h1.t" + a]


def run_model(name, h):
    spec = MODELS[name]
    if name == "ffrf":
        mbs, ss, run = build_ffrf(h)
        scene = load_scene("ffrf")
    else:
        scene = load_scene(spec.get("scene", name))
        scene["_redundant"] = spec.get("redundant", False)
        scene["_skip_joints"] = spec.get("skip_joints", [])
        mbs, ss, run = build_rigid(scene, h, planar=spec.get("planar", False))
    t0 = time.perf_counter()
    with stdout_to_stderr():
        ok = mbs.SolveDynamic(ss)
    wall = time.perf_counter() - t0
    if not ok:
        raise RuntimeError(f"{name}: SolveDynamic failed at h = {h}")
    t, series = run.collect(scene["simulation"]["end_time"])
    group_columns(name, series)
    e = series["energy.kinetic"] + series["energy.potential"] if "energy.potential" in series else None
    drift = float(np.max(np.abs(e - e[0]))) if e is not None else None
    return t, series, scene, wall, drift


LEVELS = 5


def converge(x, hs):
    """The reference value and its estimated error from one quantity at the step ladder
    hs[k] = H / 2^k (generalized-alpha is of order 2).

    'richardson': for three consecutive steps (x1, x2, x3) the observed order is
    p = log2 |x1 - x2| / |x2 - x3| and the extrapolated values R12 = x2 + (x2 - x1)/3,
    R23 = x3 + (x3 - x2)/3. Where two overlapping triples (four consecutive steps) both
    have 1.5 <= p <= 2.6 (the asymptotic range, not a chance ratio), the value is the finer
    triple's R23 and the error the larger of the two |R23 - R12|; of several such
    windows the one with the smallest error.
    'spread': otherwise (index-3 Lagrange multipliers, i.e. reactions, whose Newton noise
    grows as 1/h^2 and hides the h^2 trend; kinks), the triple whose values differ least:
    the value is its finest, the error 3 x its largest difference."""
    n = len(x)
    rich = []
    for k in range(n - 2):
        x1, x2, x3 = x[k], x[k + 1], x[k + 2]
        d12, d23 = x1 - x2, x2 - x3
        if d12 == 0.0 or d23 == 0.0 or not all(map(math.isfinite, (x1, x2, x3))):
            rich.append(None)
            continue
        p = math.log2(abs(d12) / abs(d23))
        r12, r23 = x2 + (x2 - x1) / 3, x3 + (x3 - x2) / 3
        rich.append((p, r23, abs(r23 - r12)))
    best = None
    for k in range(len(rich) - 1):
        a, b = rich[k], rich[k + 1]
        if a is None or b is None or not (1.5 <= a[0] <= 2.6 and 1.5 <= b[0] <= 2.6):
            continue
        err = max(a[2], b[2])
        if best is None or err < best["error"]:
            best = dict(value=b[1], error=err, method="richardson", window=hs[k:k + 4],
                        observed_order=[a[0], b[0]])
    if best is not None:
        return best
    for k in range(n - 2):
        spread = max(abs(x[k] - x[k + 1]), abs(x[k + 1] - x[k + 2]))
        if math.isfinite(spread) and (best is None or 3 * spread < best["error"]):
            best = dict(value=x[k + 2], error=3 * spread, method="spread", window=hs[k:k + 3],
                        observed_order=None)
    return best


def reference(names):
    import exudyn as exu
    check_conventions()
    out = {
        "peer": "Exudyn",
        "exudyn_version": exu.__version__,
        "numpy_version": np.__version__,
        "python_version": platform.python_version(),
        "script": "peers/crosscode.py",
        "command": "target/peers-venv/bin/python peers/crosscode.py reference",
        "date": datetime.date.today().isoformat(),
        "integrator": "generalized-alpha (index 3, spectral radius 0.9), fixed step, Newton rtol 1e-12 atol 1e-14 (ffrf: 1e-10 / 1e-12)",
        "error_estimate": "each model at the steps H / 2^k, k = 0..4 ('steps', all five values in 'runs'); per quantity (peers/crosscode.py converge): 'richardson' where four consecutive steps converge at order 2 (both observed orders in [1.5, 2.6]): value R23 = x3 + (x3 - x2)/3 of the finer triple, error the larger |R23 - R12| of the two triples ('window', 'observed_order'); else 'spread': of the three consecutive steps that differ least, the finest value, error 3 x their largest difference",
        "output_step": OUT_DT,
        "models": {},
    }
    path = os.path.join(FIX, "reference.json")
    if os.path.exists(path) and set(names) != set(DEFAULT):
        with open(path) as f:
            old = json.load(f)
        out["models"] = {k: v for k, v in old.get("models", {}).items() if k not in names}
    for name in names:
        spec = MODELS[name]
        hs = [spec["h"] / 2 ** k for k in range(LEVELS)]
        runs = []
        for hk in hs:
            t, series, scene, wall, drift = run_model(name, hk)
            sys.stderr.write(f"{name}: h {hk:.3e} wall {wall:.2f} s energy drift {drift}\n")
            runs.append((t, series, wall, drift))
        qs = []
        for q in spec["quantities"]:
            q = dict(q)
            x = [evaluate(dict(q), r[0], r[1], scene) for r in runs]
            evaluate(q, runs[-1][0], runs[-1][1], scene)  # sets level_value
            q.update(converge(x, hs))
            q["runs"] = x
            q.pop("level", None)
            qs.append(q)
        extra = {}
        if name == "ffrf":
            # Exudyn's 3-DOF nodes carry no rotary inertia, flexmb's shell nodes do: the model
            # difference from the independent Lagrange model with and without it
            t_l, full = ffrf_lagrange(True)
            _, trans = ffrf_lagrange(False)
            for q in qs:
                i = int(round(q["t"] / OUT_DT))
                c = q["column"]
                q["independent"] = float(full[c][i])
                q["independent_translational"] = float(trans[c][i])
                q["model_difference"] = float(full[c][i] - trans[c][i])
            extra["model_difference"] = (
                "flexmb's panel keeps the shell's rotary inertia (rho t^3 / 12 per area), Exudyn's "
                "FFRFreducedOrder nodes have translations only. 'independent' is a planar Lagrange model "
                "of the panel (peers/crosscode.py ffrf_lagrange, scipy DOP853 rtol 1e-12) with the full FE "
                "mass, 'independent_translational' the same without the rotational block (Exudyn's model); "
                "'model_difference' = their difference, which flexmb minus Exudyn should equal")
        out["models"][name] = {
            **extra,
            "scene": f"fixtures/crosscode/{'ffrf/ffrf' if name == 'ffrf' else spec.get('scene', name)}.toml",
            "steps": hs,
            "wall_s": [r[2] for r in runs],
            "energy_drift": [r[3] for r in runs],
            "quantities": qs,
        }
    out["models"] = dict(sorted(out["models"].items()))
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    print("wrote", os.path.relpath(path, ROOT))


def check_conventions():
    """The reaction conventions of the module docstring, on static equilibria whose reaction
    is known exactly: a body on a generic joint to ground (at the origin, a general axis),
    gravity and an applied torque chosen so that the free directions carry no load. The
    body stays at rest and the reaction on it is F = -m g, T = -(tau + r_cm x m g)."""
    import exudyn as exu
    import exudyn.itemInterface as eii
    from exudyn.utilities import RigidBodyInertia
    axis = unit([0.3, -0.4, 0.85])
    other = unit(np.cross(axis, [0.2, 0.9, -0.1]))  # a direction normal to the axis
    for kind in ("revolute", "cylindrical", "translational", "fixed", "spherical"):
        m = 2.0
        tau = np.array([0.7, -1.1, 1.9])
        if kind == "revolute":
            g, rc = -9.81 * axis, np.array([0.3, 0.2, -1.0])
            tau = tau - (tau @ axis) * axis
        elif kind == "cylindrical":
            g, rc = -9.81 * other, 0.7 * axis - 0.4 * other
            tau = tau - (tau @ axis) * axis
        elif kind == "translational":
            g, rc = -9.81 * other, np.array([0.3, 0.2, -1.0])
        elif kind == "spherical":
            g, rc, tau = -9.81 * other, 0.6 * other, np.zeros(3)
        else:
            g, rc = np.array([0.2, -3.0, -9.0]), np.array([0.3, 0.2, -1.0])
        sc = exu.SystemContainer()
        mbs = sc.AddSystem()
        ground = mbs.AddObject(eii.ObjectGround())
        d = mbs.CreateRigidBody(inertia=RigidBodyInertia(mass=m, inertiaTensor=np.diag([0.1, 0.2, 0.3])),
                                referencePosition=list(rc), gravity=list(g), returnDict=True)
        aj = exudyn_joint_frame(kind, axis)
        mg = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=ground, localHT=exu.HT(rotation=aj, translation=[0, 0, 0])))
        mb = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=d["bodyNumber"], localHT=exu.HT(rotation=aj, translation=list(-rc))))
        j = mbs.AddObject(eii.ObjectJointGeneric(markerNumbers=[mg, mb], constrainedAxes=CONSTRAINED[kind]))
        mm = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=d["bodyNumber"]))
        mbs.AddLoad(eii.LoadTorqueVector(markerNumber=mm, loadVector=list(tau)))
        sf = sensor(mbs, "object", j, "ForceLocal")
        st = sensor(mbs, "object", j, "TorqueLocal")
        mbs.Assemble()
        ss = settings(0.01, 1e-3)
        with stdout_to_stderr():
            mbs.SolveDynamic(ss)
        moved = np.linalg.norm(np.asarray(mbs.GetObjectOutputBody(d["bodyNumber"], exu.OutputVariableType.Position, [0, 0, 0])) - rc)
        f, t = body2_reaction(kind, aj, aj, np.asarray(mbs.GetSensorValues(sf)), np.asarray(mbs.GetSensorValues(st)))
        f_exp = -m * g
        t_exp = -(tau + np.cross(rc, m * g))
        if kind == "spherical":
            t_exp = np.zeros(3)
        if moved > 1e-10 or not (np.allclose(f, f_exp, rtol=1e-7, atol=1e-7) and np.allclose(t, t_exp, rtol=1e-7, atol=1e-7)):
            raise AssertionError(f"reaction convention check failed for {kind}: moved {moved}, force {f} "
                                 f"(expected {f_exp}), torque {t} (expected {t_exp})")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("what", choices=["scenes", "reference", "check"],
                    help="scenes: write the scene files; check: Exudyn's reaction conventions; reference: reference.json")
    ap.add_argument("--models", default=",".join(DEFAULT),
                    help=f"comma-separated, of {', '.join(MODELS)} (default: {', '.join(DEFAULT)})")
    a = ap.parse_args()
    if a.what == "scenes":
        write_scenes()
    elif a.what == "check":
        check_conventions()
        print("reaction conventions: ok")
    else:
        import warnings
        warnings.simplefilter("ignore", DeprecationWarning)
        names = [n for n in a.models.split(",") if n]
        for n in names:
            if n not in MODELS:
                sys.exit(f"unknown model {n}; available: {', '.join(MODELS)}")
        reference(names)


if __name__ == "__main__":
    main()

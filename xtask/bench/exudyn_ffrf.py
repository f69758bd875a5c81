#!/usr/bin/env python3
"""Peer benchmark: flexible hinged panel (pendulum) in Exudyn, floating frame of
reference with modal reduction (ObjectFFRFreducedOrder), built the Exudyn way:
exudyn.FEM.FEMinterface -> ObjectFFRFreducedOrderInterface -> AddObjectFFRFreducedOrder.

Usage:  python exudyn_ffrf.py INPUT.json H

INPUT.json (written by flexmb) holds nodes, the translational FE mass matrix as
triplets, fixed-interface mode shapes, their eigenvalues (omega^2), the root node
set, hinge axis/point, tip node, gravity and end time (see README of the bench).
Optional: "bodies" (default 1), "link_nodes", "link_offset": a chain of that many
copies of the body, body k at k * link_offset, each hinged (same axis) at its root
nodes to the previous body's link nodes; the tip, modal coordinates and hinge angle
reported are the last body's, the energy the whole chain's.

Prints exactly one JSON object on stdout; everything Exudyn itself prints (C++
std::cout or Python print) is redirected to stderr while the model is built and
solved.

Model (Exudyn classes / calls):
  * FEMinterface: nodes={'Position': N x 3}, massMatrix = scipy CSR of the given
    3N x 3N translational mass matrix, modeBasis = {'matrix': Phi (3N x n)},
    eigenValues = given omega^2.
  * ObjectFFRFreducedOrderInterface(fem): computes Phi^T M Phi, rigid-body mass,
    COM, inertia (from xRef and M) and the FFRF coupling integrals
    (mPsiTildePsi, mPsiTildePsiTilde, mPhitTPsi, mPhitTPsiTilde, mXRefTildePsi,
    mXRefTildePsiTilde) from M and Phi.
  * cms.AddObjectFFRFreducedOrder(mbs, gravity=[0,0,0]): rigid-body node (Euler
    parameters, the Exudyn default) + NodeGenericODE2 (modal coords) +
    ObjectFFRFreducedOrder with computeFFRFterms=True (C++ terms, no Python user
    functions). No damping (massProportionalDamping = stiffnessProportionalDamping = 0).
  * Gravity as constant nodal forces f_i = (M (1 (x) g))_i (no user functions).
    For a mass matrix of the form m_ij (x) I3 (checked), f_i = m_i g, applied as
    ONE MarkerSuperElementPosition on all nodes with weights m_i/m (the deformed
    centre of mass) + LoadForceVector m g, which gives the same generalised force
    as the nodal forces; otherwise one marker + load per node.
    NOT via AddObjectFFRFreducedOrder(gravity=g): that adds MarkerBodyMass +
    LoadMassProportional, whose generalised force on the ROTATION coordinates
    uses only the undeformed centre of mass chiU (cf. the Python reference
    UFforceFFRFreducedOrder: G^T chiU~ (m A^T g)); the gravity moment of the
    deformation, (A s) x g with s = Phit^T M Phi q (first mass moment of the
    elastic displacement), is missing, while the modal part Phi^T M A^T g is
    complete. That makes gravity non-conservative
    (energy error -7e-4 m g d at t = 0.5 s here, which cancels by symmetry at
    the end of the half swing, so an end-time energy check cannot see it) and
    changed q1(1 s) by ~30 %. The nodal forces are the exact generalised
    gravity force for a consistent mass matrix (gravity is uniform, so
    delta W = sum_ij du_i^T M_ij g = sum_i du_i . f_i), and the
    MarkerSuperElementPosition Jacobian [I, -A x~ G, A Phi_i] uses the deformed
    local position x = x_ref + Phi q, so the deformation moment is included.
  * MarkerSuperElementRigid on the root nodes (equal weights), joint frame
    rotated so its local z is the hinge axis; ground MarkerBodyRigid at the
    hinge point with the same rotation; ObjectJointRevoluteZ between them.
    The root nodes are collinear (the root edge), so the marker uses the
    "standard" rotation approach (useAlternativeApproach=False): the
    alternative approach needs an invertible 3x3 weighting "inertia" of the
    node set, which is singular for collinear nodes. The standard approach only
    divides by sum w_i |p_i|^2 (nonzero). Since all modes vanish at the root
    nodes, the marker frame is exactly the floating frame shifted to the hinge
    point, so this choice does not affect the physics.
  * Tip: mbs.GetObjectOutputSuperElement(oFFRF, OutputVariableType.Position,
    meshNodeNumber=tip) = p_frame + A (x_ref + Phi q), the deformed world position.

Reduced stiffness = diag(eigenvalues):
  No physical K is available (the shell bending stiffness lives in rotational
  DOFs that are not exported). ObjectFFRFreducedOrderInterface.__init__ insists
  on computing Phi^T K Phi from fem.stiffnessMatrix, so we give it an all-zero
  sparse 3N x 3N placeholder and afterwards overwrite the attribute
  cms.stiffnessMatrixReduced (this is exactly the attribute that
  AddObjectFFRFreducedOrder passes to ObjectFFRFreducedOrder as
  stiffnessMatrixReduced) with np.diag(eigenvalues).
  The reduced mass is Exudyn's own Phi^T M_tt Phi (close to, not exactly, I,
  because the modes were mass-normalised including rotary inertia).

Solver: mbs.SolveDynamic with the default implicit generalized-alpha
(spectralRadius 0.9 default, index-3 constraints default, modified Newton
default), fixed step: numberOfSteps = round(endTime/H), adaptiveStep = False
(so a Newton failure is reported instead of silently halving the step).
Newton: relativeTolerance 1e-10, absoluteTolerance 1e-12 (defaults 1e-8/1e-10);
tightened so that step size, not Newton, limits accuracy.
"""
import sys
import os
import json
import resource
import time
import contextlib

import numpy as np
import scipy.sparse as sp


@contextlib.contextmanager
def stdout_to_stderr():
    """Redirect the process-level stdout (fd 1, also C++ std::cout) to stderr."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def frame_with_z_along(axis):
    """Rotation matrix whose third column is the (normalised) axis."""
    z = np.asarray(axis, dtype=float)
    z = z / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = helper - (helper @ z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def add_gravity(mbs, eii, oFFRF, fGrav, gvec, N):
    """Gravity as the exact nodal forces f_i = (M (1 x g))_i on a body (see docstring)."""
    if gvec @ gvec == 0:
        return
    mNodal = fGrav @ gvec / (gvec @ gvec)                     # f_i = m_i g if M is m_ij (x) I3
    if np.abs(fGrav - np.outer(mNodal, gvec)).max() <= 1e-12 * np.abs(fGrav).max():
        # one marker at the mass-weighted mean of the deformed nodes (= deformed COM),
        # loaded with m g: generalised force sum_i J_i^T m_i g, identical to the nodal forces
        # and ~2.5x cheaper than one marker + load per node
        mTot = mNodal.sum()
        mGrav = mbs.AddMarker(eii.MarkerSuperElementPosition(
            bodyNumber=oFFRF, meshNodeNumbers=list(range(N)), weightingFactors=list(mNodal / mTot)))
        mbs.AddLoad(eii.LoadForceVector(markerNumber=mGrav, loadVector=list(mTot * gvec)))
    else:
        for i in range(N):
            if not fGrav[i].any():
                continue
            mNode = mbs.AddMarker(eii.MarkerSuperElementPosition(bodyNumber=oFFRF, meshNodeNumbers=[i],
                                                                 weightingFactors=[1.0]))
            mbs.AddLoad(eii.LoadForceVector(markerNumber=mNode, loadVector=list(fGrav[i])))


def rigid_marker(mbs, eii, exu, oFFRF, nodes, members, R, point):
    """MarkerSuperElementRigid on the member nodes (equal weights), its frame at `point`
    (body-local) with local z along the hinge axis (standard approach: see docstring)."""
    w = np.ones(len(members)) / len(members)
    avg = w @ nodes[members]
    return mbs.AddMarker(eii.MarkerSuperElementRigid(
        bodyNumber=oFFRF, meshNodeNumbers=members, weightingFactors=list(w),
        localHT=exu.HT(rotation=R, translation=list(np.asarray(point) - avg)),
        useAlternativeApproach=False))


def run(input_path, H):
    import exudyn as exu
    import exudyn.itemInterface as eii
    from exudyn.FEM import FEMinterface, ObjectFFRFreducedOrderInterface

    with open(input_path) as f:
        d = json.load(f)

    nodes = np.asarray(d["nodes"], dtype=float)              # N x 3
    N = nodes.shape[0]
    trip = np.asarray(d["mass_triplets"], dtype=float)
    M = sp.csr_matrix((trip[:, 2], (trip[:, 0].astype(int), trip[:, 1].astype(int))),
                      shape=(3 * N, 3 * N))
    Phi = np.asarray(d["modes"], dtype=float).T               # 3N x n
    lam = np.asarray(d["eigenvalues"], dtype=float)           # omega^2
    nModes = Phi.shape[1]
    root = [int(i) for i in d["root_nodes"]]
    tip = int(d["tip_node"])
    g = [float(v) for v in d["gravity"]]
    hinge_axis = np.asarray(d["hinge_axis"], dtype=float)
    hinge_point = np.asarray(d["hinge_point"], dtype=float)
    end_time = float(d["end_time"])
    nSteps = int(round(end_time / H))

    # ---- FEMinterface, the Exudyn container for FE data ----
    fem = FEMinterface()
    fem.nodes = {"Position": nodes}
    fem.massMatrix = M
    # zero placeholder, see module docstring: reduced stiffness overwritten below
    fem.stiffnessMatrix = sp.csr_matrix((3 * N, 3 * N))
    fem.modeBasis = {"matrix": Phi, "type": "NormalModes"}
    fem.eigenValues = lam.copy()

    cms = ObjectFFRFreducedOrderInterface(fem)
    cms.stiffnessMatrixReduced = np.diag(lam)                 # K_red = diag(omega_a^2)

    SC = exu.SystemContainer()
    mbs = SC.AddSystem()

    # ---- the bodies: a chain of nBodies copies of the same reduced body, body k at
    # k * link_offset, each hinged at its root edge to the previous body's link nodes
    # (the first to ground); one body is the single pendulum ----
    nBodies = int(d.get("bodies", 1))
    link_nodes = [int(i) for i in d.get("link_nodes", [])]
    link_offset = np.asarray(d.get("link_offset", [0.0, 0.0, 0.0]), dtype=float)
    if nBodies > 1 and not link_nodes:
        raise ValueError("bodies > 1 needs link_nodes (where the next body is hinged)")
    R = frame_with_z_along(hinge_axis)                         # joint z = hinge axis
    gvec = np.asarray(g, dtype=float)
    fGrav = np.asarray(M @ np.tile(gvec, N)).reshape(N, 3)
    oGround = mbs.AddObject(eii.ObjectGround())
    bodies = []
    for k in range(nBodies):
        ffrf = cms.AddObjectFFRFreducedOrder(mbs, positionRef=list(k * link_offset),
                                             initialVelocity=[0, 0, 0],
                                             initialAngularVelocity=[0, 0, 0],
                                             massProportionalDamping=0, stiffnessProportionalDamping=0,
                                             gravity=[0, 0, 0])     # gravity: nodal forces below
        oFFRF = ffrf["oFFRFreducedOrder"]
        bodies.append((oFFRF, ffrf["nRigidBody"], ffrf["nGenericODE2"]))
        add_gravity(mbs, eii, oFFRF, fGrav, gvec, N)
        # hinge: super-element rigid marker on the root edge <-> ground or the previous
        # body's link nodes (local coordinates: every body's own are those of the mesh)
        mRoot = rigid_marker(mbs, eii, exu, oFFRF, nodes, root, R, hinge_point)
        if k == 0:
            mParent = mbs.AddMarker(eii.MarkerBodyRigid(
                bodyNumber=oGround, localHT=exu.HT(rotation=R, translation=list(hinge_point))))
        else:
            mParent = rigid_marker(mbs, eii, exu, bodies[k - 1][0], nodes, link_nodes, R,
                                   hinge_point + link_offset)
        mbs.AddObject(eii.ObjectJointRevoluteZ(markerNumbers=[mParent, mRoot]))
    oFFRF, nRigid, nModal = bodies[-1]                          # the compared body: the last

    mbs.Assemble()

    ss = exu.SimulationSettings()
    ti = ss.timeIntegration
    ti.numberOfSteps = nSteps
    ti.endTime = end_time
    ti.verboseMode = 0
    ti.adaptiveStep = False
    ti.newton.relativeTolerance = 1e-10
    ti.newton.absoluteTolerance = 1e-12
    ss.solutionSettings.writeSolutionToFile = False
    ss.solutionSettings.sensorsWriteFileHeader = False
    ss.displayStatistics = False
    ss.displayComputationTime = False

    t0 = time.perf_counter()
    ok = mbs.SolveDynamic(ss)
    wall = time.perf_counter() - t0

    it = mbs.sys["dynamicSolver"].it if "dynamicSolver" in mbs.sys else None

    tipPos = np.array(mbs.GetObjectOutputSuperElement(
        objectNumber=oFFRF, variableType=exu.OutputVariableType.Position, meshNodeNumber=tip))

    # ---- post-processing (not timed): energy over all bodies, consistency checks ----
    gv = np.array(g)

    def potential(x_flat):
        """-sum_k (M x)_k . g: gravity's potential of one body (translational mass)."""
        Mx = M @ x_flat
        return -float(sum(Mx[k::3].sum() * gv[k] for k in range(3)))

    E0 = pot0 = potf = kin = strain = 0.0
    for k, (oB, _, nB) in enumerate(bodies):
        X = np.zeros((N, 3))
        V = np.zeros((N, 3))
        for i in range(N):
            X[i] = mbs.GetObjectOutputSuperElement(oB, exu.OutputVariableType.Position, i)
            V[i] = mbs.GetObjectOutputSuperElement(oB, exu.OutputVariableType.Velocity, i)
        qB = np.array(mbs.GetNodeOutput(nB, exu.OutputVariableType.Coordinates))
        pot0 += potential((nodes + k * link_offset).flatten())
        potf += potential(X.flatten())
        kin += 0.5 * float(V.flatten() @ (M @ V.flatten()))
        strain += 0.5 * float(qB @ (lam * qB))
    q = np.array(mbs.GetNodeOutput(nModal, exu.OutputVariableType.Coordinates))
    E0 = pot0
    Ef = potf + kin + strain

    # energy scale m |g| d (d = COM distance from the hinge axis) to normalise the drift
    ax = hinge_axis / np.linalg.norm(hinge_axis)
    com_rel = np.asarray(cms.chiU) - hinge_point
    com_rad = com_rel - (com_rel @ ax) * ax
    E_scale = float(nBodies * cms.totalMass * np.linalg.norm(gv) * np.linalg.norm(com_rad))

    # floating frame state and an independent reconstruction of the tip position
    pF = np.array(mbs.GetNodeOutput(nRigid, exu.OutputVariableType.Position))
    AF = np.array(mbs.GetNodeOutput(nRigid, exu.OutputVariableType.RotationMatrix)).reshape(3, 3)
    tipCheck = pF + AF @ (nodes[tip] + Phi[3 * tip:3 * tip + 3, :] @ q)
    e = R[:, 0]                                   # a unit vector normal to the hinge axis
    Ae = AF @ e
    hinge_angle = float(np.arctan2(np.cross(e, Ae) @ ax, e @ Ae))

    hp = hinge_point
    rel = tipPos - hp
    radial = rel - (rel @ ax) * ax

    Mred = Phi.T @ (M @ Phi)
    out = {
        "wall_s": wall,
        "steps": nSteps,
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "H": H,
        "success": bool(ok),
        "tip_position": tipPos.tolist(),
        "exudyn": exu.GetVersionString(),
        "newton_iterations": int(it.newtonStepsCount) if it is not None else None,
        "jacobian_evaluations": int(it.newtonJacobiCount) if it is not None else None,
        "rejected_modified_newton_steps": int(it.rejectedModifiedNewtonSteps) if it is not None else None,
        "final_time": float(it.currentTime) if it is not None else None,
        "modal_coordinates": q.tolist(),
        "hinge_angle_rad": hinge_angle,          # frame rotation about hinge axis, in (-pi, pi]
        "frame_position": pF.tolist(),
        "tip_reconstruction_error": float(np.linalg.norm(tipCheck - tipPos)),
        "tip_distance_from_hinge_axis": float(np.linalg.norm(radial)),
        "energy": {"initial": E0, "final": Ef, "kinetic": kin, "strain": strain,
                   "potential": potf, "scale_m_g_d": E_scale,
                   "relative_drift": (Ef - E0) / E_scale if E_scale > 0 else None},
        "total_mass": float(cms.totalMass),
        "reduced_mass_max_dev_from_identity": float(np.abs(Mred - np.eye(nModes)).max()),
        "settings": {"solver": str(ti.solverType), "spectralRadius": ti.generalizedAlpha.spectralRadius,
                     "useModifiedNewton": bool(ti.newton.useModifiedNewton),
                     "newton_relTol": ti.newton.relativeTolerance,
                     "newton_absTol": ti.newton.absoluteTolerance,
                     "rigidBodyNode": str(cms.rigidBodyNodeType)},
    }
    return out


def main():
    if len(sys.argv) != 3:
        sys.stderr.write("usage: exudyn_ffrf.py INPUT.json H\n")
        sys.exit(2)
    input_path = sys.argv[1]
    H = float(sys.argv[2])
    import warnings
    warnings.simplefilter("ignore", DeprecationWarning)   # GetVersionString deprecation note
    with stdout_to_stderr():
        out = run(input_path, H)
    sys.stdout.write(json.dumps(out) + "\n")
    sys.stdout.flush()
    if not out["success"]:
        # fixed step (adaptiveStep=False): a Newton failure ends the run early
        sys.stderr.write("exudyn_ffrf: SolveDynamic failed, stopped at t = %s\n" % out["final_time"])
        sys.exit(1)


if __name__ == "__main__":
    main()

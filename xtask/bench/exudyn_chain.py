"""Peer benchmark: the n-link pendulum chain of `cargo xtask bench mbd` in Exudyn
(rigid bodies with Euler parameters, revolute joints, the default implicit
generalized-alpha solver with fixed step h). Prints one JSON object.

usage: python exudyn_chain.py N T_END H
"""
import json
import resource
import sys
import time

import exudyn as exu
import numpy as np
from exudyn.utilities import RigidBodyInertia

n, t_end, h = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
sc = exu.SystemContainer()
mbs = sc.AddSystem()
ground = mbs.CreateGround(referencePosition=[0, 0, 0])
prev = ground
L = 0.5
bodies = []
for k in range(n):
    m = 1.0 + 0.1 * k
    i = m * L * L / 12.0
    inertia = RigidBodyInertia(mass=m, inertiaTensor=np.diag([1e-3, i, i]))
    b = mbs.CreateRigidBody(inertia=inertia, referencePosition=[k * L + L / 2, 0, 0], gravity=[0, 0, -9.81])
    mbs.CreateRevoluteJoint(itemNumbers=[prev, b], position=[k * L, 0, 0], axis=[0, 1, 0])
    prev = b
    bodies.append(b)
mbs.Assemble()
s = exu.SimulationSettings()
s.timeIntegration.numberOfSteps = int(round(t_end / h))
s.timeIntegration.endTime = t_end
s.timeIntegration.verboseMode = 0
s.solutionSettings.writeSolutionToFile = False
s.solutionSettings.sensorsWritePeriod = t_end
t0 = time.perf_counter()
mbs.SolveDynamic(s)
wall = time.perf_counter() - t0
pos = mbs.GetObjectOutputBody(bodies[-1], exu.OutputVariableType.Position, localPosition=[0, 0, 0])
print(json.dumps({"wall_s": wall, "last_body_position": [float(v) for v in pos], "steps": s.timeIntegration.numberOfSteps, "exudyn": exu.GetVersionString(), "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}))

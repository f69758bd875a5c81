"""Peer benchmark: scipy.sparse.linalg.eigsh (ARPACK, shift-invert) on the same Matrix
Market files flexmb solves. Prints one JSON object.

usage: python eigsh.py K.mtx M.mtx NMODES SIGMA [SOLVER]

SOLVER: "superlu" (default: eigsh's own factorisation of K - sigma M) or "cholmod"
(scikit-sparse's CHOLMOD Cholesky of K - sigma M as eigsh's OPinv, for a sigma below the
lowest eigenvalue). Without scikit-sparse the object is {"unavailable": reason}. Run it
with one BLAS thread (OMP_NUM_THREADS=1 and the like: the bench sets them).
"""
import json
import resource
import sys
import time

import numpy as np
import scipy
import scipy.io
import scipy.sparse.linalg as sla

k_path, m_path, nev, sigma = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
solver = sys.argv[5] if len(sys.argv) > 5 else "superlu"
if solver == "cholmod":
    try:
        from sksparse.cholmod import cholesky
    except ImportError as e:
        print(json.dumps({"unavailable": f"scikit-sparse not importable: {e}"}))
        sys.exit(0)
K = scipy.io.mmread(k_path).tocsc()
M = scipy.io.mmread(m_path).tocsc()
t0 = time.perf_counter()
if solver == "cholmod":
    factor = cholesky((K - sigma * M).tocsc())
    n = K.shape[0]
    opinv = sla.LinearOperator((n, n), matvec=factor, dtype=float)
    vals, vecs = sla.eigsh(K, k=nev, M=M, sigma=sigma, which="LM", OPinv=opinv)
else:
    vals, vecs = sla.eigsh(K, k=nev, M=M, sigma=sigma, which="LM")
elapsed = time.perf_counter() - t0
order = np.argsort(vals)
vals = vals[order]
vecs = vecs[:, order]
res = []
for i in range(nev):
    phi = vecs[:, i]
    kphi = K @ phi
    r = kphi - vals[i] * (M @ phi)
    res.append(float(np.linalg.norm(r) / np.linalg.norm(kphi)))
freqs = [float(np.sign(v) * np.sqrt(abs(v)) / (2 * np.pi)) for v in vals]
print(json.dumps({
    "time_s": elapsed,
    "frequencies_hz": freqs,
    "residuals": res,
    "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    "scipy": scipy.__version__,
    "solver": solver,
    "sigma": sigma,
}))

"""Peer benchmark: scipy.sparse.linalg.eigsh (ARPACK, shift-invert with SuperLU) on the
same Matrix Market files flexmb solves. Prints one JSON object.

usage: python eigsh.py K.mtx M.mtx NMODES SIGMA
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
K = scipy.io.mmread(k_path).tocsc()
M = scipy.io.mmread(m_path).tocsc()
t0 = time.perf_counter()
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
}))

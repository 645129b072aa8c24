"""CHOLMOD vs PARDISO vs SuperLU on partfrac's reference stiffness (3A, free DOFs).

One factorization and 200 solves of the elastic stiffness the fast path factors. PARDISO is
measured where pypardiso is importable (it is not a dependency: ≈700 MB of MKL); run it in a
throw-away venv::

    python -m venv --system-site-packages /tmp/pvenv && /tmp/pvenv/bin/pip install pypardiso
    OPENBLAS_NUM_THREADS=1 /tmp/pvenv/bin/python benchmarks/linear_solvers.py
"""

import time

import numpy as np
import scipy.sparse as sp

from partfrac.solvers.assembly import Assembler
from partfrac.solvers.linear import factorize
from partfrac.specimens import direct_tension

spec = direct_tension("3A", seed=0)
prob = spec.problem
Bf = prob.network.B.tocsr()[:, prob.free].tocsr()
K = Assembler(Bf).assemble(prob.law.S)
n = K.shape[0]
b = np.random.default_rng(0).normal(size=n)


def bench(name, fac, solve, reps=200):
    t = time.perf_counter()
    F = fac()
    tf = time.perf_counter() - t
    t = time.perf_counter()
    for _ in range(reps):
        x = solve(F, b)
    ts = (time.perf_counter() - t) / reps
    r = np.linalg.norm(K @ x - b) / np.linalg.norm(b)
    print(f"{name:10s} n={n} factor {tf * 1e3:7.2f} ms  solve {ts * 1e3:6.3f} ms  residual {r:.1e}")


bench("superlu", lambda: factorize(K, "superlu"), lambda F, b: F.solve(b))
bench("cholmod", lambda: factorize(K, "cholmod"), lambda F, b: F.solve(b))
try:
    import pypardiso

    def pf():
        s = pypardiso.PyPardisoSolver(mtype=2)
        A = sp.triu(K, format="csr")
        A.sort_indices()
        s.factorize(A)
        return (s, A)

    def ps(F, b):
        s, A = F
        return s.solve(A, b)

    bench("pardiso", pf, ps)
except ImportError as e:
    print("pypardiso not importable:", e)

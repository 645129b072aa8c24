"""Speed of the direct-tension solver: the fast path against a straightforward baseline.

The baseline is kept here on purpose: the obvious implementation a newcomer would write —
fixed load steps, Newton–Raphson at each step with the tangent of the trial state
re-assembled from COO and factored with SuperLU (``spsolve``) at every iteration, steps
halved when an iteration fails, to the same relative residual tolerance. It runs the same
steps as the fast run (the control values of the fast run's converged steps, each cut into
``--substeps`` equal substeps, since Newton needs small steps to stay on the same branch),
so both do the same job; its curve is compared with the fast one and the difference printed.

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/tension_speed.py            # 1A 2A 3A
    python benchmarks/tension_speed.py --sizes 1A 2A --baseline-sizes 1A 2A

The baseline on 3A takes many minutes; by default it is measured on 1A and 2A only.
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from partfrac.loading.problem import Problem
from partfrac.solvers.events import EventDriver, SolverOptions
from partfrac.specimens import direct_tension


def _assemble_coo(B: sp.coo_matrix, k: np.ndarray, n_dof: int, dim: int) -> sp.csr_matrix:
    """Straightforward COO assembly of ``Bᵀ diag(k) B`` (entries per strut row: 2·dim)."""
    e = B.row
    w = 2 * dim
    r_idx, c_idx, vals = [], [], []
    for a in range(w):  # a tiny fixed axis, not a loop over struts
        sa = slice(a, None, w)
        for b in range(w):
            sb = slice(b, None, w)
            r_idx.append(B.col[sa])
            c_idx.append(B.col[sb])
            vals.append(B.data[sa] * B.data[sb] * k[e[sa]])
    return sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(r_idx), np.concatenate(c_idx))), shape=(n_dof, n_dof)
    ).tocsr()


def baseline_newton(problem: Problem, u_steps: np.ndarray, tol: float, max_iter: int = 30) -> dict:
    """Newton–Raphson at each prescribed step with the tangent of the trial state, the tangent
    re-assembled and factored (SuperLU, ``spsolve``) at every iteration, steps halved (up to
    8 times) when an iteration does not converge."""

    net, law = problem.network, problem.law
    B = net.B.tocsr()
    Bcoo = net.B.tocoo()
    free, presc, pat = problem.free, problem.prescribed, problem.pattern
    kappa = law.initial_kappa()
    u = np.zeros(problem.n_dof)
    lam = 0.0
    P_out, n_solves, n_cut, n_fail = [], 0, 0, 0
    for target in u_steps[1:]:
        pending = [target]
        cuts = 0
        while pending:
            lam_new = pending[-1]
            u_try = u.copy()
            u_try[presc] = lam_new * pat
            ok = False
            for _ in range(max_iter):
                delta = B @ u_try
                kap = law.update_kappa(delta, kappa)
                P = law.force(delta, kap)
                f = B.T @ P
                load = float(pat @ f[presc])
                res = np.linalg.norm(f[free]) / max(abs(load), float(law.P_t.max()))
                if res <= tol:
                    ok = True
                    break
                k = law.tangent(law.branch(delta, kap), kap)
                K = _assemble_coo(Bcoo, k, problem.n_dof, net.dim)
                Kff = K[free][:, free].tocsc()
                u_try[free] += spsolve(Kff, -f[free])
                n_solves += 1
            if ok:
                u, kappa, lam = u_try, law.update_kappa(B @ u_try, kappa), lam_new
                pending.pop()
            elif cuts < 8:
                cuts += 1
                n_cut += 1
                pending.append(0.5 * (lam + lam_new))
            else:
                n_fail += 1
                u, kappa, lam = u_try, law.update_kappa(B @ u_try, kappa), lam_new
                pending.pop()
        P_out.append(float(pat @ (B.T @ law.force(B @ u, kappa))[presc]))
    P_all = np.concatenate([[0.0], P_out])
    return {"P": P_all, "n_solves": n_solves, "n_cuts": n_cut, "failed_steps": n_fail}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=["1A", "2A", "3A"])
    ap.add_argument("--baseline-sizes", nargs="*", default=["1A", "2A"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--factorization", default="auto")
    ap.add_argument("--substeps", type=int, default=50, help="baseline substeps per fast step")
    args = ap.parse_args()
    rows = []
    for name in args.sizes:
        spec = direct_tension(name, seed=args.seed)
        prob = spec.problem
        opts = SolverOptions(linear="lowrank", factorization=args.factorization)
        t0 = time.perf_counter()
        out = EventDriver(prob, opts).run()
        t_fast = time.perf_counter() - t0
        h = out.history
        u_steps = h.column("u")
        P_fast = h.column("P")
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        row = {
            "specimen": name,
            "particles": spec.particles.n_particles,
            "struts": prob.network.n_struts,
            "steps": h.n_steps,
            "fast_s": t_fast,
            "fast_solves": out.n_solves,
            "fast_fact": out.n_factorizations,
            "solves_per_step": out.n_solves / h.n_steps,
            "status": out.status,
            "balance": float(np.abs(h.column("energy_balance_error")).max()),
            "peak_rss_MB": rss,
        }
        if name in args.baseline_sizes:
            # the fast run's steps, each cut into equal substeps (secant iteration needs
            # small steps to converge to the same branch)
            fine = np.concatenate(
                [[0.0]]
                + [
                    np.linspace(a, b, args.substeps + 1)[1:]
                    for a, b in zip(u_steps[:-1], u_steps[1:], strict=True)
                ]
            )
            t0 = time.perf_counter()
            base = baseline_newton(prob, fine, opts.tol)
            base["P"] = base["P"][:: args.substeps]
            row["base_steps"] = fine.size
            row["base_s"] = time.perf_counter() - t0
            row["base_solves"] = base["n_solves"]
            row["base_failed_steps"] = base["failed_steps"]
            row["ratio"] = row["base_s"] / t_fast
            row["max_dP_rel"] = float(np.abs(base["P"] - P_fast).max() / P_fast.max())
        rows.append(row)
    hdr = (
        f"{'spec':>4} {'particles':>9} {'struts':>6} {'steps':>5} {'fast s':>7} {'solves':>6} "
        f"{'fact':>4} {'solv/st':>7} {'peakMB':>6} {'base s':>8} {'b.solves':>8} {'ratio':>7} "
        f"{'max|dP|/Pu':>10} {'balance':>8}"
    )
    print(hdr)
    for r in rows:
        print(
            f"{r['specimen']:>4} {r['particles']:>9} {r['struts']:>6} {r['steps']:>5} "
            f"{r['fast_s']:>7.3f} {r['fast_solves']:>6} {r['fast_fact']:>4} "
            f"{r['solves_per_step']:>7.2f} {r['peak_rss_MB']:>6.0f} "
            f"{r.get('base_s', float('nan')):>8.2f} {r.get('base_solves', 0):>8} "
            f"{r.get('ratio', float('nan')):>7.1f} {r.get('max_dP_rel', float('nan')):>10.1e} "
            f"{r['balance']:>8.1e}"
        )


if __name__ == "__main__":
    main()

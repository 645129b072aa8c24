"""Prototype: finite steps solved by Newton on the step's potential, the factor kept equal to
the tangent of the iterate by rank updates (3D tension), what they cost.

The step and its control are those of ``benchmarks/potential_prototype_3d.py`` (its docstring):
under load-point displacement control each step minimises the step's potential ``Π``, C¹ and
piecewise quadratic, every direction searched exactly. What changes is the matrix. There, a
Cholesky factor of some earlier tangent preconditioned nonlinear conjugate gradients, and the
iterations a step took grew with the number of struts that changed branch in it, because each
change is a change of the tangent that the factor lacks. Here the factor *is* the tangent of
the piece the iterate is on:

* **A live factor.** CHOLMOD's LDLᵀ of ``Bfᵀ diag(k) Bf`` is brought to the slopes ``k`` of the
  iterate's piece by rank updates and downdates of the struts whose slope changed
  (``cholmod_updown``: a strut is a rank-one term ``k bbᵀ``), or refactored where the rank of
  the change costs more than a numeric factorization (the cost of one rank and of one
  factorization are timed on the specimen at the start). LDLᵀ stays exact through an
  indefinite tangent (a downdate is not a Cholesky step), so the signs of ``D`` are the
  tangent's inertia: a positive definite tangent is known without another factorization.
* **Newton.** Where the tangent is positive definite the direction is Newton's, ``−K_t⁻¹ g``;
  where not, the softening struts are taken at zero stiffness in the factor (the tangent of the
  open crack, positive definite) and the direction is Polak–Ribière+ conjugate gradients
  preconditioned by it. Either way the exact line search over the struts' knots follows, so
  ``Π`` falls at every iteration and nothing cycles.

Run (``{size}`` in the cache name replaced by the size; an integer size is the 1A box scaled to
hold that many spheres)::

    OPENBLAS_NUM_THREADS=1 python benchmarks/newton_updown_3d.py --sizes 1A \\
        --exact-cache /tmp/exact_{size}.npz --exact --steps-per-crack 10 20
    OPENBLAS_NUM_THREADS=1 python benchmarks/newton_updown_3d.py --sizes 1A 8000 14000 2A \\
        --steps-per-crack 20 --du-post 0.5
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from potential_prototype_3d import (  # noqa: E402
    GHOST,
    compare,
    crack_energy,
    operators,
    specimen,
)
from sksparse.cholmod import CholmodNotPositiveDefiniteError, cholesky  # noqa: E402

import partfrac  # noqa: E402
from partfrac.solvers.assembly import Assembler  # noqa: E402
from partfrac.solvers.live_factor import LiveFactor as PackageFactor  # noqa: E402
from partfrac.solvers.potential_step import minimise_step  # noqa: E402
from partfrac.solvers.step_law import StepLaw  # noqa: E402

PROGRESS = False  # a line every ten steps
UPDATE_EVERY = 1  # "always": bring the factor to the iterate's slopes every this many iterations
INDEFINITE = "open"  # where the tangent is not positive definite: "open" or "flip"


class LiveTangent:
    """An LDLᵀ factor of ``Bfᵀ diag(k) Bf + ghost`` kept equal to a wanted ``k`` by rank updates
    of the struts whose slope changed, or by a numeric refactorization where that is cheaper."""

    def __init__(self, Bf: sp.csr_matrix, S: np.ndarray) -> None:
        self.BfT = Bf.T.tocsc()
        BfT_r = Bf.T.tocsr()
        self.ghost = GHOST * np.asarray(BfT_r.multiply(BfT_r) @ S).ravel()
        self.asm = Assembler(Bf)
        self.S = S
        t = time.perf_counter()
        self.Fs = cholesky(self.asm.assemble(S, self.ghost))  # supernodal, for refactoring
        self.setup_s = time.perf_counter() - t
        self.F = self.Fs.copy()
        self.k = S.copy()
        self.n_refactor = 0
        self.n_updates = 0
        self.rank = 0
        self.refactor_s = 0.0
        self.update_s = 0.0
        self.solve_s = 0.0
        self.n_solve = 0
        self.failed = 0
        # the costs: one numeric refactorization (and the copy), one rank of an update
        t = time.perf_counter()
        self._refactor(S)
        self.t_refactor = time.perf_counter() - t
        rng = np.random.default_rng(0)
        idx = rng.choice(S.size, size=min(64, S.size), replace=False)
        t = time.perf_counter()
        self._updown(idx, -0.5 * S[idx])
        self._updown(idx, 0.5 * S[idx])
        self.t_rank = (time.perf_counter() - t) / (2 * idx.size)
        self.max_rank = max(1, int(self.t_refactor / self.t_rank))
        self.n_refactor = self.n_updates = self.rank = 0
        self.refactor_s = self.update_s = 0.0
        self.pd = True

    def _refactor(self, k: np.ndarray) -> bool:
        try:
            self.Fs.cholesky_inplace(self.asm.assemble(k, self.ghost))
        except CholmodNotPositiveDefiniteError:
            self.failed += 1
            return False
        self.F = self.Fs.copy()
        self.k = k.copy()
        return True

    def _updown(self, idx: np.ndarray, dk: np.ndarray) -> None:
        up, dn = dk > 0, dk < 0
        if up.any():
            C = (self.BfT[:, idx[up]] @ sp.diags(np.sqrt(dk[up]))).tocsc()
            self.F.update_inplace(C, subtract=False)
        if dn.any():
            C = (self.BfT[:, idx[dn]] @ sp.diags(np.sqrt(-dk[dn]))).tocsc()
            self.F.update_inplace(C, subtract=True)
        self.k[idx] += dk

    def set(self, k: np.ndarray) -> bool:
        """Bring the factor to the slopes ``k``; returns whether the matrix is positive
        definite (the factor then holds it; where not, it holds what it was asked)."""
        idx = np.flatnonzero(k != self.k)
        if idx.size == 0:
            return self.pd
        if idx.size > self.max_rank:
            t = time.perf_counter()
            ok = self._refactor(k)
            self.refactor_s += time.perf_counter() - t
            self.n_refactor += 1
            if not ok:
                self.pd = False
                return False
            self.pd = True
            return True
        t = time.perf_counter()
        self._updown(idx, k[idx] - self.k[idx])
        self.update_s += time.perf_counter() - t
        self.n_updates += 1
        self.rank += idx.size
        self.pd = bool(self.F.D().min() > 0.0)
        return self.pd

    def __call__(self, b: np.ndarray) -> np.ndarray:
        t = time.perf_counter()
        x = np.asarray(self.F(b)).ravel()
        self.solve_s += time.perf_counter() - t
        self.n_solve += 1
        return x


@dataclass
class Stats:
    steps: int = 0
    iterations: int = 0
    newton_its: int = 0
    cut: int = 0
    unconverged: int = 0
    status: str = ""
    wall_s: float = 0.0
    setup_s: float = 0.0
    max_energy_error: float = 0.0
    its_per_step: list[int] = field(default_factory=list)
    rank_per_step: list[int] = field(default_factory=list)
    u: list[float] = field(default_factory=list)
    P: list[float] = field(default_factory=list)
    D: list[float] = field(default_factory=list)
    E_err: list[float] = field(default_factory=list)


def minimise(step, Bf, BfT, bc, q0, lam, M, tol, max_its, P_scale, load, st):  # noqa: ANN001, ANN201
    """Minimise the step's potential at the load factor ``lam``: Newton where the iterate's
    tangent is positive definite, PR+ conjugate gradients preconditioned by the tangent of the
    open crack where not, each direction searched exactly. Returns ``(q, iterations,
    converged)``."""
    q = q0.copy()
    d = Bf @ q + bc * lam
    P = step.force(d)
    g = BfT @ P
    p = None
    z_old = None
    gz_old = 0.0
    for it in range(max_its + 1):
        scale = max(abs(load(P)), P_scale)
        if float(np.linalg.norm(g)) <= tol * scale:
            return q, it, True
        if it == max_its:
            break
        k = step.slope(d, None if p is None else Bf @ p)
        k_was = M.k.copy() if INDEFINITE == "new" else None
        if INDEFINITE == "always":  # never Newton: the tangent of the open crack throughout
            if it % UPDATE_EVERY == 0:
                M.set(np.where(k < 0, 0.0, k))
            newton_k = False
        else:
            newton_k = M.set(k)
        if not newton_k and INDEFINITE == "new":
            # the struts that turned to softening in this update carry nothing instead;
            # where that is still not positive definite, every softening strut
            fresh = (k < 0) & (k_was >= 0)
            if not M.set(np.where(fresh, 0.0, k)):
                M.set(np.where(k < 0, 0.0, k))
        elif not newton_k and INDEFINITE == "open":
            M.set(np.where(k < 0, 0.0, k))
        z = M(g)
        gz = float(g @ z)
        if newton_k or INDEFINITE == "flip" or p is None or gz_old <= 0:
            p = -z
        else:
            beta = max(0.0, float(g @ (z - z_old)) / gz_old)
            p = -z + beta * p
        st.newton_its += int(newton_k)
        g0 = float(g @ p)
        if g0 >= 0:  # an indefinite tangent's Newton direction that ascends: the other way
            p = -p if INDEFINITE == "flip" else -z
            g0 = float(g @ p)
        dd = Bf @ p
        t = step.line_search(d, dd, P, g0).t
        if not np.isfinite(t):
            break
        q = q + t * p
        d = d + t * dd
        P = step.force(d)
        g = BfT @ P
        z_old, gz_old = z, gz
    return q, max_its, False


def run(
    problem,  # noqa: ANN001
    steps_per_crack: float,
    *,
    du_fraction: float,
    du_post: float | None,
    tol: float,
    max_its: int,
    stop_fraction: float = 0.1,
    max_steps: int = 5000,
    max_wall: float = 1800.0,
    overshoot: float = 2.0,
) -> tuple[Stats, LiveTangent]:
    t0 = time.perf_counter()
    law = problem.law
    S, d_p = law.S, law.d_p
    _, Bf, bc = operators(problem)
    BfT = Bf.T.tocsr()
    st = Stats()
    M = LiveTangent(Bf, S)
    live = PackageFactor(Bf, S) if INDEFINITE == "package" else None
    P_scale = float(law.P_t.max())
    dD_target = crack_energy(problem) / steps_per_crack

    def load(P: np.ndarray) -> float:
        return float(bc @ P)

    kap = law.initial_kappa()
    x = -M(BfT @ (S * bc))
    d1 = Bf @ x + bc
    lam = float(np.min(d_p[d1 > 0] / d1[d1 > 0]))
    q = x * lam
    P_n = load(S * (Bf @ q + bc * lam))
    W = 0.5 * P_n * lam
    max_du = du_fraction * lam
    max_du_post = max_du if du_post is None else du_post * lam
    st.u += [0.0, lam]
    st.P += [0.0, P_n]
    st.D += [0.0, 0.0]
    st.E_err += [0.0, 0.0]
    dlam = max_du
    D_n = 0.0
    peak = P_n
    past_peak = False
    dq_prev, dlam_prev = x * lam, lam
    st.setup_s = time.perf_counter() - t0
    while st.steps < max_steps:
        if time.perf_counter() - t0 > max_wall:
            st.status = "wall limit"
            break
        step = StepLaw(law, kap)
        rank0 = M.rank + M.n_refactor * M.max_rank
        while True:
            lam_new = lam + dlam
            q0 = q + (dlam / dlam_prev) * dq_prev
            if live is not None:
                m = minimise_step(
                    step,
                    Bf,
                    BfT,
                    bc,
                    q0,
                    lam_new,
                    live,
                    tol=tol,
                    max_iterations=max_its,
                    force_scale=P_scale,
                )
                q_new, its, conv = m.q, m.iterations, m.converged
            else:
                q_new, its, conv = minimise(
                    step, Bf, BfT, bc, q0, lam_new, M, tol, max_its, P_scale, load, st
                )
            st.iterations += its
            d_new = Bf @ q_new + bc * lam_new
            kap_new = law.update_kappa(d_new, kap)
            dD = float(law.dissipated_energy(kap_new).sum()) - D_n
            if conv and dD <= overshoot * dD_target or dlam <= 1e-3 * max_du:
                break
            st.cut += 1
            dlam *= 0.5 if conv else 0.25
        st.unconverged += int(not conv)
        P_ix = step.force(d_new)
        P_new = load(P_ix)
        W += 0.5 * (P_n + P_new) * dlam
        E = float(law.stored_energy(d_new, kap_new).sum())
        D_new = dD + D_n
        err = (W - E - D_new) / W
        st.E_err.append(err)
        st.max_energy_error = max(st.max_energy_error, abs(err))
        if dD > 0:
            dlam = dlam * min(2.0, max(0.25, dD_target / dD))
        else:
            dlam = 2.0 * dlam
        dlam = min(dlam, max_du_post if past_peak else max_du)
        dq_prev, dlam_prev = q_new - q, lam_new - lam
        q, lam, kap, P_n, D_n = q_new, lam_new, kap_new, P_new, D_new
        st.steps += 1
        st.its_per_step.append(its)
        st.rank_per_step.append(M.rank + M.n_refactor * M.max_rank - rank0)
        st.u.append(lam), st.P.append(P_new), st.D.append(D_n)
        if PROGRESS and st.steps % 10 == 0:
            print(
                f"    step {st.steps}: u {lam:.5g} mm, P {P_new:.5g} N, {its} iterations, "
                f"{time.perf_counter() - t0:.0f} s, RSS "
                f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6:.2f} GB",
                flush=True,
            )
        if P_new > peak:
            peak = P_new
        elif P_new < 0.999 * peak:
            past_peak = True
        if past_peak and P_new <= stop_fraction * peak:
            st.status = "completed"
            break
    else:
        st.status = "step limit"
    st.wall_s = time.perf_counter() - t0
    if live is not None:  # report the package factor's counts in the same fields
        M.n_solve, M.n_updates, M.rank = live.n_solves, live.n_updates, live.rank
        M.n_refactor = live.n_factorizations - 1
    return st, M


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", nargs="+", default=["1A"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dim", type=int, choices=(2, 3), default=3, help="2: the 2D specimens")
    ap.add_argument("--steps-per-crack", type=float, nargs="+", default=[20.0])
    ap.add_argument("--du-fraction", type=float, default=None)
    ap.add_argument("--du-post", type=float, default=None)
    ap.add_argument("--tol", type=float, default=1e-4)
    ap.add_argument("--max-its", type=int, default=100)
    ap.add_argument("--max-wall", type=float, default=1800.0)
    ap.add_argument(
        "--indefinite", choices=("open", "flip", "new", "always", "package"), default="open"
    )
    ap.add_argument("--update-every", type=int, default=1)
    ap.add_argument("--progress", action="store_true", help="a line every ten steps")
    ap.add_argument("--exact", action="store_true")
    ap.add_argument("--exact-cache", default=None)
    args = ap.parse_args()
    global INDEFINITE, UPDATE_EVERY, PROGRESS
    INDEFINITE, UPDATE_EVERY, PROGRESS = args.indefinite, args.update_every, args.progress
    for size in args.sizes:
        if args.dim == 2:
            spec = partfrac.direct_tension(size, dim=2, seed=args.seed)
        else:
            spec = specimen(size, args.seed)
        prob = spec.problem
        print(
            f"{args.dim}D {size} seed {args.seed}: {prob.network.n_nodes} particles, "
            f"{prob.network.n_struts} struts, load {os.getloadavg()[0]:.1f}",
            flush=True,
        )
        ref = None
        tag = f"{size}_2d_seed{args.seed}" if args.dim == 2 else size
        cache = args.exact_cache.format(size=tag) if args.exact_cache else None
        if cache and os.path.exists(cache):
            z = np.load(cache)
            ref = (z["u"], z["P"], z["D"])
        elif args.exact:
            t = time.perf_counter()
            ex = partfrac.run(spec, driver="events")
            r = ex.history.rows
            ref = (np.asarray(r["u"]), np.asarray(r["P"]), np.asarray(r["dissipated_energy"]))
            print(
                f"  event driver: {ex.status}, {len(ref[0])} steps, {time.perf_counter() - t:.1f} s"
            )
            if cache:
                np.savez(cache, u=ref[0], P=ref[1], D=ref[2])
        for spc in args.steps_per_crack:
            du = args.du_fraction if args.du_fraction is not None else 2.0 / spc
            st, M = run(
                prob,
                spc,
                du_fraction=du,
                du_post=args.du_post,
                tol=args.tol,
                max_its=args.max_its,
                max_wall=args.max_wall,
            )
            its = np.asarray(st.its_per_step)
            rk = np.asarray(st.rank_per_step)
            ipk = max(int(np.argmax(st.P)) - 1, 1)
            print(
                f"  steps/crack {spc:g}: {st.status}, {st.steps} steps ({ipk} to the peak, "
                f"{st.cut} cut, {st.unconverged} unconverged); iterations/step mean "
                f"{its.mean():.2f} (pre {its[:ipk].mean():.2f}, post {its[ipk:].mean():.2f}, "
                f"max {its.max()}), Newton {st.newton_its}/{st.iterations}; rank/step mean "
                f"{rk.mean():.0f} max {rk.max()}; solves {M.n_solve} ({M.solve_s:.2f} s), "
                f"updates {M.n_updates} of rank {M.rank} ({M.update_s:.2f} s), refactors "
                f"{M.n_refactor} ({M.refactor_s:.2f} s, {M.failed} not PD); costs: refactor "
                f"{M.t_refactor:.3f} s, rank {1e3 * M.t_rank:.3f} ms, max rank {M.max_rank}; "
                f"wall {st.wall_s:.1f} s (setup {st.setup_s:.1f}); energy err max "
                f"{st.max_energy_error:.1e}; RSS "
                f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6:.2f} GB; load "
                f"{os.getloadavg()[0]:.1f}",
                flush=True,
            )
            if ref is not None and st.status == "completed":
                c = compare(st, *ref)  # type: ignore[arg-type]
                print("    vs exact: " + ", ".join(f"{k} {v:+.3f}" for k, v in c.items()))


if __name__ == "__main__":
    main()

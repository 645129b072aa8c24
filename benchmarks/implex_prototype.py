"""Prototype: implicit–explicit (IMPL-EX) finite steps with dissipation control, what they cost.

The method (Oliver, Huespe & Cante 2008, "An implicit/explicit integration scheme to increase
computability of non-linear material and contact/friction problems", CMAME 197): within a
step every strut's history is *extrapolated* from the two last step ends,
``κ̃ = κ_n + r (κ_n − κ_{n−1})``, and its law is linearised on the branch its last elongation
lies on, with that history: closed or elastic ``P = S Δ``; unloading, reloading or softening
``P = S (Δ − Δ_pl(κ̃))`` (the paper's unloading parallel to ``S``); open ``P = 0``. The step is
then one *linear* problem in the free displacements and the load factor: two solves with the
matrix ``Bfᵀ diag(k) Bf`` (``k`` = S or 0: the initial stiffness without the open struts), no
Newton iteration, nothing to cycle. The history is then updated implicitly,
``κ_{n+1} = max(κ_n, Δ_{n+1})``, for the next extrapolation.

Control: the step's load factor is the root of a scalar equation, the dissipation
``D(κ_{n+1}(λ)) = D_n + ΔD`` (a dissipation-based arc length, after Gutiérrez 2004 and
Verhoosel, Remmers & Gutiérrez 2009), found by bisection on the vectorised law; a snapback
is the root below ``λ_n``. Before any damage one elastic step goes to the first strength;
a step that would move the load point by more than ``max_du`` is taken under displacement
control instead. ``ΔD`` is the fracture energy of the struts crossing the middle
cross-section over ``--steps-per-crack``.

Linear algebra: CHOLMOD, the symbolic analysis done once on the fixed pattern, a numeric
refactorization whenever the set of open struts changed (``--refactor always``), or PCG
preconditioned by the last factor (``--refactor pcg``, refactoring when a solve takes more
than ``--refactor-its`` iterations).

Printed per run: steps, factorizations, solves (and PCG iterations), wall time split into
linear algebra and the rest, the largest energy-balance error ``(W − E − D)/W`` with the
law's forces, the largest equilibrium residual of the law's forces (the IMPL-EX error), and,
with ``--exact``, the differences against the exact event driver (peak, displacement at the
peak, dissipated energy at the stop, largest pre-peak load difference at equal displacement
over the peak).

Run (``--steps-per-crack 1e-6`` makes every step a displacement step of ``max_du``, the
fraction ``--du-fraction`` of the load-point displacement at the first strength)::

    OPENBLAS_NUM_THREADS=1 python benchmarks/implex_prototype.py --dim 3 --sizes 1A --exact \
        --steps-per-crack 1e-6 --du-fraction 0.1 0.05 0.02
    OPENBLAS_NUM_THREADS=1 python benchmarks/implex_prototype.py --dim 3 --sizes 1A --exact \
        --steps-per-crack 20 50 --corrections 3

Measured 2026-12-24 on 3D 1A (seed 0, 2 609 particles, 12 660 struts; the exact event driver
3 527 steps), 2 cores shared (load 5-7), displacement steps, no corrector sweeps:

======  =====  =======  =====  ======  =======  ========  ==========  ======
max_du  steps  factors  peak   u@peak  D@stop   pre-peak  energy err  wall s
======  =====  =======  =====  ======  =======  ========  ==========  ======
0.1      327     243    +0.55  +3.02    +9.27    0.46     4.9e-1       24
0.05     537     284    +0.15  -0.01   +14.4     0.18     diverged     29
0.02    2173    1000    +0.05  -0.13    +0.93    0.06     1.8e-2      143
======  =====  =======  =====  ======  =======  ========  ==========  ======

(differences against the exact driver in %, pre-peak: the largest load difference at equal
displacement over the peak, %; energy error: ``(W − E − D)/W`` at the stop; the event driver
took 80 s in the same run.) Before the peak the method is accurate from a few hundred steps;
after it the explicit history is unstable at ``max_du = 0.05`` (the error grows without
bound), and at 0.02 it needs 2 173 steps, 0.6 of the exact driver's event count, with a
refactorization at every other step (the set of open struts changes), and still misses the
energy target (1e-3) by 18x. With dissipation control (``--steps-per-crack 20``/``50``) the
steps hit ``max_du`` almost everywhere, so the control does not set their number; corrector
sweeps with the same matrix (``--corrections 3``/``10``) do not converge after the peak (with
``--corrections 10`` the steps used 98 % of the sweeps allowed) and cost 155 s.
"""

from __future__ import annotations

import argparse
import resource
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from sksparse.cholmod import cholesky

import partfrac
from partfrac.solvers.assembly import Assembler

GHOST = 1e-12  # the drivers' ghost stiffness, times the elastic diagonal


@dataclass
class Stats:
    steps: int = 0
    factorizations: int = 0
    solves: int = 0
    pcg_iterations: int = 0
    linear_s: float = 0.0
    control_s: float = 0.0
    wall_s: float = 0.0
    max_energy_error: float = 0.0
    max_residual: float = 0.0
    backward: int = 0
    sweeps: int = 0
    capped: int = 0
    status: str = ""
    u: list[float] = field(default_factory=list)
    P: list[float] = field(default_factory=list)
    D: list[float] = field(default_factory=list)
    E_err: list[float] = field(default_factory=list)


class Solver:
    """Solves with ``Bfᵀ diag(k) Bf + ghost`` for strut stiffnesses ``k``."""

    def __init__(self, Bf: sp.csr_matrix, S: np.ndarray, mode: str, refactor_its: int) -> None:
        self.Bf, self.BfT = Bf, Bf.T.tocsr()
        self.ghost = GHOST * np.asarray(self.BfT.multiply(self.BfT) @ S).ravel()
        self.asm = Assembler(Bf)
        self.mode, self.refactor_its = mode, refactor_its
        self.F = cholesky(self.asm.assemble(S, self.ghost))
        self.k_f = S.copy()
        self.n_factor = 1
        self.n_solve = 0
        self.n_its = 0
        self.want = False

    def solve(self, k: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        same = np.array_equal(k, self.k_f)
        if not same and (self.mode == "always" or self.want):
            self.F.cholesky_inplace(self.asm.assemble(k, self.ghost))
            self.k_f = k.copy()
            self.n_factor += 1
            self.want = False
            same = True
        self.n_solve += rhs.shape[1]
        if same:
            return np.asarray(self.F(rhs))
        Bf, BfT, g = self.Bf, self.BfT, self.ghost
        n = Bf.shape[1]
        A = spla.LinearOperator((n, n), matvec=lambda x: BfT @ (k * (Bf @ x)) + g * x)
        M = spla.LinearOperator((n, n), matvec=lambda x: self.F(x))
        out = []
        for j in range(rhs.shape[1]):
            b = rhs[:, j]
            count = [0]

            def cb(_: object, count: list[int] = count) -> None:
                count[0] += 1

            x, _ = spla.cg(A, b, x0=self.F(b), rtol=1e-10, atol=0.0, maxiter=500, M=M, callback=cb)
            self.n_its += count[0]
            if count[0] > self.refactor_its:
                self.want = True
            out.append(x)
        return np.column_stack(out)


def operators(problem):  # noqa: ANN001, ANN201
    B = problem.network.B.tocsr()
    Bf = B[:, problem.free].tocsr()
    bc = np.asarray(B[:, problem.prescribed] @ problem.pattern).ravel()
    return B, Bf, bc


def crack_energy(problem) -> float:  # noqa: ANN001
    net = problem.network
    x = net.particles.centres[:, 0]
    i, j = net.pairs[:, 0], net.pairs[:, 1]
    mid = 0.5 * (float(x.min()) + float(x.max()))
    return float(problem.law.fracture_energy[(x[i] - mid) * (x[j] - mid) < 0].sum())


def implex(
    problem,  # noqa: ANN001
    steps_per_crack: float,
    *,
    mode: str = "always",
    refactor_its: int = 20,
    stop_fraction: float = 0.1,
    max_steps: int = 20000,
    max_wall: float = 1800.0,
    corrections: int = 0,
    corr_tol: float = 1e-6,
    du_fraction: float = 0.1,
) -> Stats:
    t0 = time.perf_counter()
    law = problem.law
    S, d_p, d_f = law.S, law.d_p, law.d_f
    B, Bf, bc = operators(problem)
    BT = B.T.tocsr()
    st = Stats()
    solver = Solver(Bf, S, mode, refactor_its)
    dD = crack_energy(problem) / steps_per_crack

    def load(P: np.ndarray) -> float:
        return problem.load(BT @ P)

    kap = law.initial_kappa()
    kap_prev = kap.copy()
    delta = np.zeros_like(S)
    lam = 0.0
    F_n = 0.0
    W = 0.0
    D_n = 0.0
    peak = 0.0
    past_peak = False
    max_du = None
    st.u.append(0.0), st.P.append(0.0), st.D.append(0.0)
    while st.steps < max_steps:
        if time.perf_counter() - t0 > max_wall:
            st.status = "wall limit"
            break
        kt = np.maximum(kap + (kap - kap_prev), kap)
        kt = np.minimum(kt, np.maximum(d_f, kap))
        d_branch = delta
        for sweep in range(corrections + 1):
            damaged = kt > d_p
            dpl = law.delta_pl(kt)
            closed = d_branch <= 0.0
            open_ = damaged & ~closed & ((d_branch < dpl) | (kt >= d_f))
            k = np.where(open_, 0.0, S)
            o = np.where(damaged & ~closed & ~open_, dpl, 0.0)
            t = time.perf_counter()
            q = solver.solve(k, np.column_stack([solver.BfT @ (k * o), -(solver.BfT @ (k * bc))]))
            st.linear_s += time.perf_counter() - t
            t = time.perf_counter()
            a = Bf @ q[:, 0]
            b = Bf @ q[:, 1] + bc

            if not np.any(kap > d_p):  # elastic: to the first strength
                pos = b > 0
                lam_new = float(np.min((d_p[pos] - a[pos]) / b[pos]))
                if max_du is None:
                    max_du = du_fraction * lam_new
                lam_new = lam_new * (1 + 1e-12)
            else:

                def Dof(
                    x: float, a: np.ndarray = a, b: np.ndarray = b, kap: np.ndarray = kap
                ) -> float:
                    kk = law.update_kappa(a + x * b, kap)
                    return float(law.dissipated_energy(kk).sum())

                target = D_n + dD
                if Dof(lam) >= target:  # the extrapolated offsets dissipate enough: back
                    st.backward += 1
                    lo, hi = lam - max_du, lam
                    j = 0
                    while Dof(lo) > target and j < 30:
                        lo = lam - max_du * 2.0 ** (j + 1)
                        j += 1
                    if Dof(lo) > target:  # no root: the least dissipating load factor
                        lam_new = lo
                    else:
                        for _ in range(60):
                            mid = 0.5 * (lo + hi)
                            if Dof(mid) > target:
                                hi = mid
                            else:
                                lo = mid
                        lam_new = 0.5 * (lo + hi)
                else:
                    lo, hi = lam, lam + max_du
                    if Dof(hi) <= target:
                        lam_new = hi
                        st.capped += 1
                    else:
                        for _ in range(60):
                            mid = 0.5 * (lo + hi)
                            if Dof(mid) > target:
                                hi = mid
                            else:
                                lo = mid
                        lam_new = 0.5 * (lo + hi)
            d_try = a + lam_new * b
            kap_try = law.update_kappa(d_try, kap)
            if sweep == corrections:
                break
            r_true = np.abs(solver.BfT @ law.force(d_try, kap_try)).max() / max(
                float(law.P_t.max()), 1e-300
            )
            st.sweeps += 1
            if r_true <= corr_tol:
                break
            kt, d_branch = kap_try, d_try
        delta = a + lam_new * b
        kap_prev, kap = kap, law.update_kappa(delta, kap)
        P_ix = k * (delta - o)
        F_new = load(P_ix)
        W += 0.5 * (F_n + F_new) * (lam_new - lam)
        P_true = law.force(delta, kap)
        E = float(law.stored_energy(delta, kap, P_true).sum())
        D_n = float(law.dissipated_energy(kap).sum())
        st.E_err.append((W - E - D_n) / W if W > 0 else 0.0)
        if W > 0:
            st.max_energy_error = max(st.max_energy_error, abs(W - E - D_n) / W)
        res = np.abs(solver.BfT @ P_true).max() / max(float(law.P_t.max()), abs(F_new), 1e-300)
        st.max_residual = max(st.max_residual, float(res))
        lam, F_n = lam_new, F_new
        st.steps += 1
        st.u.append(lam), st.P.append(F_new), st.D.append(D_n)
        st.control_s += time.perf_counter() - t
        if F_new > peak:
            peak = F_new
        elif F_new < 0.999 * peak:
            past_peak = True
        if past_peak and F_new <= stop_fraction * peak:
            st.status = "completed"
            break
    else:
        st.status = "step limit"
    st.factorizations = solver.n_factor
    st.solves = solver.n_solve
    st.pcg_iterations = solver.n_its
    st.wall_s = time.perf_counter() - t0
    return st


def compare(st: Stats, exact) -> dict[str, float]:  # noqa: ANN001
    ue = np.asarray(exact.history.rows["u"])
    Pe = np.asarray(exact.history.rows["P"])
    De = np.asarray(exact.history.rows["dissipated_energy"])
    u, P, D = np.asarray(st.u), np.asarray(st.P), np.asarray(st.D)
    ie, i = int(np.argmax(Pe)), int(np.argmax(P))
    pre = ue[: ie + 1]
    # pre-peak: both curves rise monotonically in u there (the IMPL-EX one up to its peak)
    Pi = np.interp(pre, u[: i + 1], P[: i + 1])
    return {
        "peak %": 100 * (P[i] - Pe[ie]) / Pe[ie],
        "u at peak %": 100 * (u[i] - ue[ie]) / ue[ie],
        "D at stop %": 100 * (D[-1] - De[-1]) / De[-1],
        "pre-peak max |dP|/peak %": 100 * float(np.max(np.abs(Pi - Pe[: ie + 1]))) / Pe[ie],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dim", type=int, default=3)
    ap.add_argument("--sizes", nargs="+", default=["1A"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps-per-crack", type=float, nargs="+", default=[50.0])
    ap.add_argument("--refactor", choices=("always", "pcg"), default="always")
    ap.add_argument("--refactor-its", type=int, default=20)
    ap.add_argument("--exact", action="store_true", help="also run the event driver, compare")
    ap.add_argument("--corrections", type=int, default=0)
    ap.add_argument("--du-fraction", type=float, nargs="+", default=[0.1])
    ap.add_argument("--max-wall", type=float, default=1800.0)
    args = ap.parse_args()
    for size in args.sizes:
        spec = partfrac.direct_tension(size, dim=args.dim, seed=args.seed)
        prob = spec.problem
        print(
            f"{args.dim}D {size} seed {args.seed}: {prob.network.n_nodes} particles, "
            f"{prob.network.n_struts} struts"
        )
        exact = None
        if args.exact:
            t = time.perf_counter()
            exact = partfrac.run(spec, driver="events")
            print(
                f"  event driver: {exact.status}, {len(exact.history.rows['u'])} steps, "
                f"{time.perf_counter() - t:.1f} s, peak {max(exact.history.rows['P']):.4g} N"
            )
        runs = [(spc, f) for spc in args.steps_per_crack for f in args.du_fraction]
        for spc, frac in runs:
            st = implex(
                prob,
                spc,
                mode=args.refactor,
                refactor_its=args.refactor_its,
                max_wall=args.max_wall,
                corrections=args.corrections,
                du_fraction=frac,
            )
            print(
                f"  IMPL-EX steps/crack {spc:g}, max_du {frac:g} u_1: {st.status}, "
                f"{st.steps} steps ({st.backward} backward, {st.sweeps} corrector sweeps, "
                f"{st.capped} at max_du), {st.factorizations} factorizations, {st.solves} solves, "
                f"{st.pcg_iterations} PCG its, "
                f"wall {st.wall_s:.2f} s (linear {st.linear_s:.2f}, control "
                f"{st.control_s:.2f}), peak {max(st.P):.4g} N, max energy error "
                f"{st.max_energy_error:.2e} (at the stop {st.E_err[-1]:+.2e}), "
                f"max residual {st.max_residual:.2e}, "
                f"RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6:.2f} GB"
            )
            if exact is not None:
                c = compare(st, exact)
                print("    vs exact: " + ", ".join(f"{k} {v:+.3f}" for k, v in c.items()))


if __name__ == "__main__":
    main()

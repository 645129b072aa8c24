"""Prototype: finite steps that minimise the incremental potential (3D tension), what they cost.

The method. Under load-point displacement control a backward-Euler step of the strut law
(``κ = max(κ_n, Δ)``) has a potential: within the step each strut's force is a continuous
piecewise-linear function of its own elongation only (knots ``0 ≤ Δ_pl ≤ κ_n ≤ Δ_f``, slopes
``S, 0, S, k_s, 0``: closed, open, unloading or elastic, softening, broken), so the step's
equilibrium is a stationary point of ``Π(q) = Σ ψ_e(Δ_e)``, ``Δ = Bf q + bc λ_{n+1}``, with
``ψ_e`` the integral of that function: C¹, piecewise quadratic, not convex where struts soften.
Each step *minimises* ``Π``:

* **No active set to cycle.** Nonlinear conjugate gradients (Polak–Ribière+, restarted where a
  direction does not descend), preconditioned by a CHOLMOD factor, with an *exact* line
  search: along a line ``Π'`` is piecewise linear in the step length, its knots the struts'
  knots, so its first zero is found by one bracket (``t = 1``, then ×4: one force evaluation
  each) and a walk over the knots inside it (only the struts with a knot in the swept
  interval are sorted). ``Π`` falls at every iteration; each strut's branch is whatever the
  line search leaves it on (hundreds change per step), with no complementarity machinery, no
  bursts of exact events, no LDLᵀ.
* **Preconditioner.** The tangent of the piece the predictor (the last step's increment,
  scaled) lands on; where that is not positive definite, the same with the softening struts
  at zero stiffness (also for the next 3 refactorizations). Kept across steps by a renewal
  rule: refactor when the last step's iterations exceed the mean cost per step since the last
  factorization, one factorization counted as ``--refactor-ratio`` iterations (what a
  factorization costs over an iteration: ≈ 25 on 3D 2A, ≈ 45 on 3D 3A, measured); and once
  within a step after ``--refactor-mid`` iterations (the tangent of the piece reached: Newton).
* **Control.** One elastic step to the first strength; then each step's ``Δλ`` is chosen so
  that it dissipates about ``ΔD`` = the fracture energy of the struts crossing the middle
  cross-section over ``--steps-per-crack`` (the step driver's ``_default_step_energy``),
  from the last step's ``dD/dλ`` (at most ×2, at least ×¼ a step), and at most
  ``max_du = --du-fraction`` (default ``2/steps-per-crack``) times the first strength's
  displacement. A step not converged in ``--max-its`` iterations, or dissipating more than
  ``2 ΔD``, is cut. A step ends at ``‖Bfᵀ P‖ ≤ --tol · max(|load|, max P_t)`` (default 1e-4:
  1e-3 costs accuracy on 3D 1A, 1e-6 costs 1.2–2× the solves for nothing measurable).
* **What it does not do.** It does not follow a snapback: at fixed λ a state on a snapping
  branch is a saddle of ``Π``, not a minimum, so the minimisation jumps to the lower branch
  at fixed displacement (as a displacement-controlled test does) where the exact driver
  follows the branch back; dissipation steers only the step size. 3D 1A has no snapback (the
  exact driver's load-point displacement never decreases), so the comparison below is of the
  same path; a full driver needs the jump's energy accounted (the exact driver's
  ``jump_energy``) and, where the branch itself is wanted, a different control there.

Why this one of the candidates: (a) a monotone active set within a step ends where it forbade
a strut to go on softening, on a force above the law; (b) a semismooth Newton on the
complementarity form needs a merit (Fischer–Burmeister) whose descent is not the mechanics'
and a path search on top; (d) condensing onto the process zone gives a dense Schur complement
of thousands of nodes by the peak of 3D 2A. The step's own potential (the variational form of
an incremental constitutive update, after Ortiz & Stainier 1999) is an exact merit that the
law's piecewise linearity makes cheap to search along a line exactly, and a minimisation needs
only positive definite matrices, so a stale Cholesky factor stays a valid preconditioner; it is
(c) with the proximal term dropped, the line search doing what its damping would.

Energy: ``W`` by the trapezoidal rule over the step ends, ``E`` and ``D`` the law's at each
step end, the error ``(W − E − D)/W`` at every step.

Run (``--exact`` runs the event driver once and ``--exact-cache`` keeps its curve, ``{size}``
replaced by the size; an integer size is the 1A box scaled to hold that many spheres, as in
``benchmarks/tension_3d.py --yade N``)::

    OPENBLAS_NUM_THREADS=1 python benchmarks/potential_prototype_3d.py --sizes 1A --exact \\
        --exact-cache /tmp/exact_{size}.npz --steps-per-crack 5 10 20
    OPENBLAS_NUM_THREADS=1 python benchmarks/potential_prototype_3d.py --sizes 1A 8000 14000 \\
        --steps-per-crack 20 --du-fraction 0.1 --refactor-ratio 25 --refactor-mid 30 \\
        --max-its 100                                    # the 2A policy; add --du-post 0.5
    OPENBLAS_NUM_THREADS=1 python benchmarks/potential_prototype_3d.py --sizes 1A 8000 \\
        --steps-per-crack 20                             # the 3A policy (the defaults)
    OPENBLAS_NUM_THREADS=1 python benchmarks/potential_prototype_3d.py --sizes 2A \\
        --steps-per-crack 20 --refactor-ratio 25 --refactor-mid 30 --max-its 100 \\
        --only-steps 30 --print-steps

Measured 2026-12-24, 2 cores AMD EPYC shared with other jobs (load 1.3–3.4 beside each run).
3D 1A (seed 0, 2 609 particles, 12 660 struts) against the exact event driver (3 527 steps,
23.0 s on the same day), the default (3D 3A) policy, ``--tol 1e-4`` unless given:

==============  =========  ======  =======  ======  =====  ======  ======  ========  =======
max_du/u_1      steps      solves  factors  wall s  peak   u@peak  D@stop  pre-peak  energy
(steps/crack)   (to peak)  /step   /step            %      %       %       %         err max
==============  =========  ======  =======  ======  =====  ======  ======  ========  =======
0.4 (5)         108 (18)   35.1    0.40      8.5    -0.00  -0.62   -0.14   0.17      8.4e-4
0.2 (10)        216 (36)   15.4    0.27      6.5    -0.00  -0.62   -0.02   0.06      2.2e-4
0.1 (20)        432 (72)    9.2    0.16     10.2    +0.00  -0.62   +0.02   0.02      6.7e-5
0.05 (40), 1e-6 864 (145)  10.6    0.13     19.2    -0.00  -0.01   -0.00   0.01      6.7e-5
==============  =========  ======  =======  ======  =====  ======  ======  ========  =======

(no step was cut or failed; "pre-peak": the largest load difference at equal displacement over
the peak; the −0.62 % of u at the peak is the exact curve's flat top: it is within 4·10⁻⁶ of
its peak from 0.9936 of its peak displacement on. The energy error falls 3.8× per halving of
the steps to a floor of 6·10⁻⁵: the exact driver's own jump energy on this curve, 6.39·10⁻⁵
of the work, three unstable events the minimisation takes as jumps too.)

On 3D 1A the step count is set by ``max_du``, not by the dissipation: 433 of the 435 steps
of the 0.1 row (2A policy) are sized by ``max_du`` (the curve's tail runs to 5.3 times the
peak's displacement and dissipates little per step); with ``--du-post 0.5`` after the peak,
156 steps, 2 918 solves, the same accuracy (D at stop −0.05 %, energy error 9.7e-5).

The counts against the size (the 1A box scaled to hold N spheres; no exact run there), 2A
policy (``--refactor-ratio 25 --refactor-mid 30 --max-its 100``), ``--steps-per-crack 20``,
``max_du`` 0.1 u_1 before the peak and 0.1 or 0.5 after it (``--du-post``); solves include
those of the cut tries:

============  =========  ====  =========  ====  =========  ======  ===============  =======  ======
specimen      particles  post  steps      cuts  its/step   solves  factorizations   energy   wall s
                         du    (to peak)        (accepted)         (not SPD)        err max
============  =========  ====  =========  ====  =========  ======  ===============  =======  ======
1A            2 609      0.1   435 (73)   2     7.3        3 380   88 (9)           6.6e-5   4.8
1A            2 609      0.5   156 (73)   4     16.1       2 918   86 (15)          9.7e-5   4.6
8 000 prism   7 275      0.1   152 (42)   3     21.3       3 536   101 (24)         1.4e-4   19.7
8 000 prism   7 275      0.5   92 (42)    18    28.7       4 437   128 (45)         1.5e-4   29.1
14 000 prism  12 897     0.1   277 (49)   26    28.3       10 442  332 (103)        1.7e-4   207
14 000 prism  12 897     0.5   235 (49)   90    33.6       16 889  462 (165)        1.7e-4   265
============  =========  ====  =========  ====  =========  ======  ===============  =======  ======

(The 3A policy, ``0.1`` throughout: 1A 432 steps, 3 980 solves, 68 factorizations; the 8 000
prism 148 steps, 4 226 solves, 62 factorizations. Closer to Newton, ``--refactor-ratio 10
--refactor-mid 8``: 1A 433 steps, 5.0 iterations and 0.43 factorizations a step; the 8 000
prism 155, 11.8, 1.44; the 14 000 prism 251, 16.2, 1.60, 101 s: fewer iterations, the same
growth, about N^0.74; projected 4.5 min on 3D 2A, 4.9 h on 3D 3A.)

The step count does not grow with the size as such: it follows the length of the tail in units
of ``u_1`` (end over peak displacement 5.3, 3.1, 4.2; dissipated energy over the middle
cross-section's fracture energy 0.98, 1.11, 1.55). The iterations per step do: 7.3, 21.3, 28.3,
about N^0.87, because the struts that change branch in a step grow with the specimen at a fixed
step count, and each is a change of the tangent the factor in hand does not have; the steps that
reach the iteration cap and are cut grow with them (2, 3, 26). At 5 steps per crack the 8 000
prism's energy error is 2.3e-3 (``--tol 1e-6``): at least 10 there.

3D 2A (21 549 particles, 113 512 struts), the first 30 steps (all before the peak), 2A policy,
three runs (load 2.1–3.0): 146 solves, 5 factorizations, 9.3 s. Split (``--print-steps``):
setup 1.3–1.4 s (the operators and the first factorization, 0.51–0.58 s with its symbolic
analysis); one numeric factorization 0.21–0.34 s; one solve 11.0–13.5 ms; the rest of an
iteration (the step law, the line search, the products with ``Bf``, in numpy) 9.4 ms; the
rest of a step (its history, energies, the preconditioner's assembly) 7 ms.

Projection (the 14 000 prism's counts times (N/12 897)^0.71 for the solves and ^0.83 for the
factorizations, the fit from 1A; the 8 000 → 14 000 pair alone gives 1.9 and 2.1; costs as
above, on 3D 3A solve 0.23 s, factorization 13 s, the rest of an iteration 0.08 s):

* 3D 2A: 15 000 solves × 20.4 ms + 510 factorizations × 0.34 s = 8 min. Target 2 min (4×).
* 3D 3A: 69 000 solves × 0.31 s + 3 000 × 13 s = 17 h. Target 30 min (34×).
* time exponent: ≈ 2.1 (counts N^0.7–0.8 times the linear algebra's N^1.5). Target 1.4.

Verdict: the step no longer cycles (the potential falls at every iteration; no bursts, no
indefinite factor; a step that fails only reaches the iteration cap and is cut) and the step
count follows the curve, not the size, with the accuracy far inside every target on 3D 1A;
but the preconditioned iterations per step grow about as N^0.9, so the projections miss 3D 2A
by 4× and 3D 3A by more than 30×: out of reach with a stale factor as the preconditioner.
"""

from __future__ import annotations

import argparse
import os
import resource
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from sksparse.cholmod import CholmodNotPositiveDefiniteError, cholesky

import partfrac
from partfrac.solvers.assembly import Assembler
from partfrac.solvers.step_law import StepLaw

TRACE: list | None = None  # (iteration, relative residual) of every iteration, where a list
GHOST = 1e-12  # the drivers' ghost stiffness, times the elastic diagonal (preconditioner only)


# ---------------------------------------------------------------------- the step law
# partfrac.solvers.step_law.StepLaw: each strut's force within one step as a function of its
# elongation (knots 0 ≤ Δ_pl ≤ κ_n ≤ Δ_f, slopes S, 0, S, k_s, 0), and its exact line search


# ---------------------------------------------------------------------- linear algebra
class Precond:
    """CHOLMOD factor of an SPD stiffness ``Bfᵀ diag(k) Bf + ghost``, symbolic analysis once."""

    def __init__(self, Bf: sp.csr_matrix, S: np.ndarray) -> None:
        self.Bf, self.BfT = Bf, Bf.T.tocsr()
        self.ghost = GHOST * np.asarray(self.BfT.multiply(self.BfT) @ S).ravel()
        self.asm = Assembler(Bf)
        t = time.perf_counter()
        self.F = cholesky(self.asm.assemble(S, self.ghost))
        self.fac_s = time.perf_counter() - t
        self.n_factor, self.n_solve, self.n_failed = 1, 0, 0
        self.solve_s = 0.0

    def factor(self, k: np.ndarray) -> bool:
        t = time.perf_counter()
        try:
            self.F.cholesky_inplace(self.asm.assemble(k, self.ghost))
            ok = True
        except CholmodNotPositiveDefiniteError:
            ok = False
            self.n_failed += 1
        self.n_factor += 1
        self.fac_s += time.perf_counter() - t
        return ok

    def __call__(self, b: np.ndarray) -> np.ndarray:
        t = time.perf_counter()
        x = np.asarray(self.F(b)).ravel()
        self.solve_s += time.perf_counter() - t
        self.n_solve += 1
        return x


# ---------------------------------------------------------------------- the driver
@dataclass
class Stats:
    steps: int = 0
    iterations: int = 0
    cut: int = 0
    cut_unconverged: int = 0
    capped: int = 0  # steps whose successor is set by max_du, not by the dissipation
    wasted_its: int = 0
    unconverged: int = 0
    jumps: int = 0
    status: str = ""
    wall_s: float = 0.0
    fac_s: float = 0.0
    fac_setup_s: float = 0.0  # the first factorization (symbolic analysis included)
    setup_s: float = 0.0  # before the first step: operators, the first factorization, ...
    minimise_s: float = 0.0  # in the step minimisations, their solves in, factorizations out
    solve_s: float = 0.0
    factorizations: int = 0
    failed_factorizations: int = 0
    solves: int = 0
    max_energy_error: float = 0.0
    max_residual: float = 0.0
    knots_crossed: int = 0
    its_per_step: list[int] = field(default_factory=list)
    u: list[float] = field(default_factory=list)
    P: list[float] = field(default_factory=list)
    D: list[float] = field(default_factory=list)
    E_err: list[float] = field(default_factory=list)
    step_s: list[float] = field(default_factory=list)


def specimen(name: str, seed: int = 0):  # noqa: ANN201 - partfrac Specimen
    """``1A``/``2A``/``3A``: the paper's 3D prisms; an integer N: the 1A box scaled to hold N
    spheres (as ``benchmarks/tension_3d.py --yade N`` and ``steps_prototype_3d.py`` build it)."""
    if not name.isdigit():
        return partfrac.direct_tension(name, dim=3, seed=seed)
    from partfrac.geometry import Box, Gradation, pack_random
    from partfrac.geometry.gradation import PAPER_3D_FRACTION_SCALE, paper_area_fractions

    fractions = PAPER_3D_FRACTION_SCALE * paper_area_fractions("1A")
    diameters = np.array([12.0, 8.0, 5.0, 3.0, 1.0])
    box1 = Box(np.array([96.0, 36.0, 36.0]))
    n1 = Gradation.from_fractions(diameters, fractions, box1).n_particles
    box = Box(box1.lengths * (int(name) / n1) ** (1.0 / 3.0))
    particles = pack_random(box, Gradation.from_fractions(diameters, fractions, box), seed)
    return partfrac.direct_tension(particles=particles, dim=3)


def operators(problem):  # noqa: ANN001, ANN201
    B = problem.network.B.tocsr()
    Bf = B[:, problem.free].tocsr()
    bc = np.asarray(B[:, problem.prescribed] @ problem.pattern).ravel()
    return B, Bf, bc


def crack_energy(problem) -> float:  # noqa: ANN001
    """Fracture energy of the struts crossing the middle cross-section (the step driver's)."""
    net = problem.network
    x = net.particles.centres[:, 0]
    i, j = net.pairs[:, 0], net.pairs[:, 1]
    mid = 0.5 * (float(x.min()) + float(x.max()))
    return float(problem.law.fracture_energy[(x[i] - mid) * (x[j] - mid) < 0].sum())


def run_potential(
    problem,  # noqa: ANN001
    steps_per_crack: float = 20.0,
    *,
    du_fraction: float = 0.1,
    tol: float = 1e-8,
    max_its: int = 200,
    refactor_its: int = 0,
    precond: str = "predicted",
    stop_fraction: float = 0.1,
    max_steps: int = 5000,
    max_wall: float = 1800.0,
    only_steps: int | None = None,
    predictor: bool = True,
    refactor_mid: int = 0,
    refactor_ratio: float = 0.0,
    overshoot: float = 2.0,
    du_post: float | None = None,
) -> Stats:
    t0 = time.perf_counter()
    law = problem.law
    S, d_p = law.S, law.d_p
    _, Bf, bc = operators(problem)
    BfT = Bf.T.tocsr()
    st = Stats()
    M = Precond(Bf, S)
    P_scale = float(law.P_t.max())
    dD_target = crack_energy(problem) / steps_per_crack

    def load(P: np.ndarray) -> float:  # the reaction on the prescribed pattern: bc · P
        return float(bc @ P)

    kap = law.initial_kappa()
    # elastic step to the first strength (one solve)
    x = -M(BfT @ (S * bc))
    d1 = Bf @ x + bc
    lam = float(np.min(d_p[d1 > 0] / d1[d1 > 0]))
    q = x * lam
    delta = Bf @ q + bc * lam
    P_n = load(S * delta)
    W = 0.5 * P_n * lam
    max_du = du_fraction * lam
    max_du_post = None if du_post is None else du_post * lam
    st.u += [0.0, lam]
    st.P += [0.0, P_n]
    st.D += [0.0, 0.0]
    st.E_err += [0.0, 0.0]
    dlam = max_du
    D_n = 0.0
    peak = P_n
    past_peak = False
    loading_prev = np.zeros(S.shape, dtype=bool)
    its_last = 10**9
    since: list[int] = []  # iterations of the steps since the last factorization
    safe_left = 0  # steps left that factor the safe (softening struts open) matrix directly
    dq_prev = x * lam  # the last step's increment of the free displacements
    dlam_prev = lam
    st.setup_s = time.perf_counter() - t0
    fac_setup = M.fac_s
    while st.steps < max_steps:
        if time.perf_counter() - t0 > max_wall:
            st.status = "wall limit"
            break
        if only_steps is not None and st.steps >= only_steps:
            st.status = f"{only_steps} steps timed"
            break
        ts = time.perf_counter()
        step = StepLaw(law, kap)
        # the preconditioner: the tangent at the step start, the struts that loaded in the
        # last step on their softening slope; where that is not positive definite, those
        # struts carry nothing (an open crack); refactored every step or when the last step
        # took more than refactor_its iterations
        if refactor_ratio > 0:
            # renewal rule: refactor once the last step cost more iterations than the mean
            # cost per step since the last factorization, the factorization counted as
            # refactor_ratio iterations (what one costs, measured, on the specimen)
            k_since = max(len(since), 1)
            want = not since or since[-1] > (refactor_ratio + sum(since)) / k_since
        else:
            want = refactor_its <= 0 or its_last > refactor_its
        fresh = want
        if want:
            if precond == "predicted" and predictor:
                # the tangent of the piece the predictor lands on (every strut it puts beyond
                # its history on its softening slope)
                q_p = q + (dlam / dlam_prev) * dq_prev
                k_pre = step.slope(Bf @ q_p + bc * (lam + dlam))
            else:
                k_pre = step.slope(delta)
                k_pre = np.where(
                    loading_prev & (kap < law.d_f), law.k_s, np.where(k_pre < 0, 0.0, k_pre)
                )
            # a factorization that failed (not positive definite) is not tried again at the
            # next few steps: the softening struts carry nothing there instead
            if precond == "open" or safe_left > 0 or not M.factor(k_pre):
                M.factor(np.where(k_pre < 0, 0.0, k_pre))
                safe_left = safe_left - 1 if safe_left > 0 else 3
        while True:
            lam_new = lam + dlam
            q0 = q + (dlam / dlam_prev) * dq_prev if predictor else q
            t_min, f_min = time.perf_counter(), M.fac_s
            q_new, its, conv, crossed = _minimise(
                step, Bf, BfT, bc, q0, lam_new, M, tol, max_its, P_scale, load, refactor_mid
            )
            st.minimise_s += time.perf_counter() - t_min - (M.fac_s - f_min)
            st.iterations += its
            st.knots_crossed += crossed
            d_new = Bf @ q_new + bc * lam_new
            kap_new = law.update_kappa(d_new, kap)
            dD = float(law.dissipated_energy(kap_new).sum()) - D_n
            if conv and dD <= overshoot * dD_target or dlam <= 1e-3 * max_du:
                break
            st.cut += 1
            st.cut_unconverged += int(not conv)
            st.wasted_its += its
            dlam *= 0.5 if conv else 0.25
        if not conv:
            st.unconverged += 1
        P_ix = step.force(d_new)
        P_new = load(P_ix)
        W += 0.5 * (P_n + P_new) * dlam
        E = float(law.stored_energy(d_new, kap_new).sum())
        D_new = dD + D_n
        err = (W - E - D_new) / W
        st.E_err.append(err)
        st.max_energy_error = max(st.max_energy_error, abs(err))
        res = float(np.linalg.norm(BfT @ P_ix)) / max(abs(P_new), P_scale)
        st.max_residual = max(st.max_residual, res)
        loading_prev = kap_new > kap
        # next step: its dissipation near the target, at most max_du, at most doubled
        if dD > 0:
            grow = dD_target / dD
            dlam = dlam * min(2.0, max(0.25, grow))
        else:
            dlam = 2.0 * dlam
        cap = max_du_post if past_peak and max_du_post is not None else max_du
        st.capped += int(dlam >= cap)
        dlam = min(dlam, cap)
        dq_prev, dlam_prev = q_new - q, lam_new - lam
        q, lam, kap, delta, P_n, D_n = q_new, lam_new, kap_new, d_new, P_new, D_new
        st.steps += 1
        its_last = its
        if fresh:
            since = []
        since.append(its)
        st.its_per_step.append(its)
        st.u.append(lam), st.P.append(P_new), st.D.append(D_n)
        st.step_s.append(time.perf_counter() - ts)
        if P_new > peak:
            peak = P_new
        elif P_new < 0.999 * peak:
            past_peak = True
        if past_peak and P_new <= stop_fraction * peak:
            st.status = "completed"
            break
    else:
        st.status = "step limit"
    st.factorizations, st.failed_factorizations = M.n_factor, M.n_failed
    st.solves, st.fac_s, st.solve_s = M.n_solve, M.fac_s, M.solve_s
    st.fac_setup_s = fac_setup
    st.wall_s = time.perf_counter() - t0
    return st


def _minimise(step, Bf, BfT, bc, q0, lam, M, tol, max_its, P_scale, load, refactor_mid=0):  # noqa: ANN001, ANN202, E501
    """Minimise the step's potential over the free displacements at the load factor ``lam``:
    nonlinear conjugate gradients (Polak–Ribière+), preconditioned by the factor ``M``, with the
    exact line search of :meth:`StepLaw.line_search`. Returns ``(q, iterations, converged,
    knots crossed)``."""
    q = q0.copy()
    d = Bf @ q + bc * lam
    P = step.force(d)
    g = BfT @ P
    crossed = 0
    p = None
    gz_old = 0.0
    z_old = None
    for it in range(max_its + 1):
        scale = max(abs(load(P)), P_scale)
        if TRACE is not None:
            TRACE.append((it, float(np.linalg.norm(g)) / scale))
        if float(np.linalg.norm(g)) <= tol * scale:
            return q, it, True, crossed
        if it == max_its:
            break
        if refactor_mid and it == refactor_mid:
            # Newton: the tangent of the piece the iterate is on, where positive definite
            k = step.slope(d)
            if M.factor(k):
                p = None
            else:
                M.factor(np.where(k < 0, 0.0, k))
                p = None
        z = M(g)
        gz = float(g @ z)
        if p is None or gz_old <= 0:
            p = -z
        else:
            beta = max(0.0, float(g @ (z - z_old)) / gz_old)
            p = -z + beta * p
        g0 = float(g @ p)
        if g0 >= 0:  # not a descent direction: restart
            p = -z
            g0 = -gz
        dd = Bf @ p
        line = step.line_search(d, dd, P, g0)
        t, k = line.t, line.crossed
        if not np.isfinite(t):
            break
        crossed += k
        q = q + t * p
        d = d + t * dd
        P = step.force(d)
        g = BfT @ P
        z_old, gz_old = z, gz
    return q, max_its, False, crossed


def compare(st: Stats, ue, Pe, De) -> dict[str, float]:  # noqa: ANN001
    u, P, D = np.asarray(st.u), np.asarray(st.P), np.asarray(st.D)
    ie, i = int(np.argmax(Pe)), int(np.argmax(P))
    pre = ue[: ie + 1]
    Pi = np.interp(pre, u[: i + 1], P[: i + 1])
    return {
        "peak %": 100 * (P[i] - Pe[ie]) / Pe[ie],
        "u at peak %": 100 * (u[i] - ue[ie]) / ue[ie],
        "D at stop %": 100 * (D[-1] - De[-1]) / De[-1],
        "pre-peak max |dP|/peak %": 100 * float(np.max(np.abs(Pi - Pe[: ie + 1]))) / Pe[ie],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", nargs="+", default=["1A"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps-per-crack", type=float, nargs="+", default=[20.0])
    ap.add_argument("--print-steps", action="store_true", help="one line per step")
    ap.add_argument(
        "--du-fraction",
        type=float,
        default=None,
        help="max_du over the first strength's displacement (2/steps-per-crack)",
    )
    ap.add_argument(
        "--du-post",
        type=float,
        default=None,
        help="max_du after the peak, over the first strength's displacement (--du-fraction)",
    )
    ap.add_argument("--tol", type=float, default=1e-4)
    ap.add_argument("--max-its", type=int, default=150)
    ap.add_argument(
        "--refactor-its",
        type=int,
        default=0,
        help="refactor when the last step took more iterations (0: every step)",
    )
    ap.add_argument("--precond", choices=("predicted", "tangent", "open"), default="predicted")
    ap.add_argument("--no-predictor", action="store_true")
    ap.add_argument(
        "--refactor-ratio",
        type=float,
        default=45.0,
        help="refactor when the last step took more than half this many iterations "
        "over the first step after the last factorization (the cost of a "
        "factorization in iterations; 0: --refactor-its decides)",
    )
    ap.add_argument(
        "--refactor-mid",
        type=int,
        default=60,
        help="refactor with the iterate's tangent after this many iterations (0: no)",
    )
    ap.add_argument("--exact", action="store_true", help="also run the event driver, compare")
    ap.add_argument(
        "--exact-cache",
        default=None,
        help="npz file of the exact curve (u, P, D), {size} replaced by the size",
    )
    ap.add_argument("--only-steps", type=int, default=None, help="time this many steps only")
    ap.add_argument("--max-wall", type=float, default=1800.0)
    args = ap.parse_args()
    for size in args.sizes:
        spec = specimen(size, args.seed)
        prob = spec.problem
        print(
            f"3D {size} seed {args.seed}: {prob.network.n_nodes} particles, "
            f"{prob.network.n_struts} struts, load {os.getloadavg()[0]:.1f}"
        )
        ref = None
        cache = args.exact_cache.format(size=size) if args.exact_cache else None
        if cache and os.path.exists(cache):
            z = np.load(cache)
            ref = (z["u"], z["P"], z["D"])
            print(f"  exact curve from {cache}: {len(ref[0])} rows")
        elif args.exact:
            t = time.perf_counter()
            ex = partfrac.run(spec, driver="events")
            r = ex.history.rows
            ref = (np.asarray(r["u"]), np.asarray(r["P"]), np.asarray(r["dissipated_energy"]))
            print(
                f"  event driver: {ex.status}, {len(ref[0])} steps, "
                f"{time.perf_counter() - t:.1f} s, peak {ref[1].max():.4g} N"
            )
            if cache:
                np.savez(cache, u=ref[0], P=ref[1], D=ref[2])
        for spc in args.steps_per_crack:
            du = args.du_fraction if args.du_fraction is not None else 2.0 / spc
            st = run_potential(
                prob,
                spc,
                du_fraction=du,
                tol=args.tol,
                max_its=args.max_its,
                refactor_its=args.refactor_its,
                precond=args.precond,
                max_wall=args.max_wall,
                only_steps=args.only_steps,
                predictor=not args.no_predictor,
                refactor_mid=args.refactor_mid,
                refactor_ratio=args.refactor_ratio,
                du_post=args.du_post,
            )
            its = np.asarray(st.its_per_step)
            ipk = int(np.argmax(st.P)) - 1
            print(
                f"  steps/crack {spc:g}, max_du {du:g} u_1: {st.status}, {st.steps} steps "
                f"({int(np.argmax(st.P)) - 1} to the peak, {st.cut} cut, "
                f"{st.unconverged} unconverged), iterations per step mean {its.mean():.1f} "
                f"(pre-peak {its[: max(ipk, 1)].mean():.1f}, post {its[max(ipk, 0) :].mean():.1f}, "
                f"max {its.max()}), knots crossed per step {st.knots_crossed / st.steps:.0f}, "
                f"{st.factorizations} factorizations ({st.failed_factorizations} not SPD), "
                f"{st.wasted_its} iterations in cut tries, "
                f"{st.solves} solves, wall {st.wall_s:.2f} s (factor {st.fac_s:.2f}, solves "
                f"{st.solve_s:.2f}), step mean {np.mean(st.step_s):.3f} s, peak "
                f"{max(st.P):.4g} N, max |energy error| {st.max_energy_error:.2e} (at stop "
                f"{st.E_err[-1]:+.2e}), max residual {st.max_residual:.1e}, RSS "
                f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6:.2f} GB, "
                f"load {os.getloadavg()[0]:.1f}"
            )
            Ec = crack_energy(prob)
            Pa, ua = np.asarray(st.P), np.asarray(st.u)
            drops = np.diff(Pa[1:]) < -0.02 * Pa.max()
            print(
                f"    D at the end / the middle cross-section's fracture energy "
                f"{st.D[-1] / Ec:.2f}, u at the end / u at the peak "
                f"{ua[-1] / ua[int(np.argmax(Pa))]:.2f}, steps whose load fell by more than 2 % "
                f"of the peak {int(np.count_nonzero(drops))}, steps sized by max_du (not by "
                f"the dissipation) {st.capped}"
            )
            if args.print_steps:
                for j, (n_it, t_s) in enumerate(zip(st.its_per_step, st.step_s, strict=False)):
                    print(
                        f"    step {j + 1}: {n_it} iterations, {t_s:.3f} s, P {st.P[j + 2]:.5g} N"
                    )
                n_fac = max(st.factorizations - 1, 1)
                fac_in = st.fac_s - st.fac_setup_s
                print(
                    f"    setup {st.setup_s:.2f} s (first factorization {st.fac_setup_s:.2f}); "
                    f"per numeric factorization {fac_in / n_fac:.3f} s; per solve "
                    f"{1e3 * st.solve_s / st.solves:.2f} ms; the rest of an iteration "
                    f"{1e3 * (st.minimise_s - st.solve_s) / max(st.iterations, 1):.2f} ms; "
                    f"the rest of a step "
                    f"{1e3 * (st.wall_s - st.setup_s - st.minimise_s - fac_in) / st.steps:.1f} ms"
                )
                print(
                    f"    per factorization {st.fac_s / st.factorizations:.3f} s, per solve "
                    f"{1e3 * st.solve_s / st.solves:.2f} ms, the rest per iteration "
                    f"{1e3 * (st.wall_s - st.fac_s - st.solve_s) / max(st.iterations, 1):.2f} ms"
                )
            if ref is not None and st.status == "completed":
                c = compare(st, *ref)
                print("    vs exact: " + ", ".join(f"{k} {v:+.3f}" for k, v in c.items()))


if __name__ == "__main__":
    main()

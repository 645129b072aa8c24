"""The strut law within one finite step, as a function of the elongation alone, and its exact
line search.

Within a step from the history ``κ_n``, backward Euler (``κ = max(κ_n, Δ)``) makes each strut's
force a continuous piecewise-linear function of its own elongation ``Δ`` only, with four knots
``0 ≤ a₁ ≤ a₂ ≤ a₃`` and five slopes:

=============  ===================  ======================================================
interval       slope                the strut
=============  ===================  ======================================================
Δ < 0          ``S``                closed (compression, linear elastic)
[0, a₁]        0                    open (parallel unloading: ``a₁ = Δ_pl(κ_n)``; secant: 0)
[a₁, a₂]       ``S`` or ``P/κ``     unloading or elastic (``a₂ = max(κ_n, a₁)``)
[a₂, a₃]       ``k_s`` (< 0)        softening on the envelope (``a₃ = max(Δ_f, a₂)``)
Δ > a₃         0                    broken
=============  ===================  ======================================================

so the step's equilibrium is a stationary point of the step's potential
``Π(q) = Σ ψ_e(Δ_e)``, ``Δ = Bf q + bc λ``, with ``ψ_e`` the integral of that function: C¹ and
piecewise quadratic (not convex where struts soften). Along a line ``Δ + t δ`` the derivative
``Σ P(Δ + t δ) δ`` is piecewise linear in ``t`` with the struts' knots as its knots, so its
first zero, the minimiser along the line, is found exactly (:meth:`StepLaw.line_search`).

Struts whose own law snaps back (made brittle, ``Δ_f = Δ_p``) have no such function (their
force drops at fixed elongation); the finite-step driver refuses laws with them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from partfrac.material.law import StrutLaw

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LineMinimum:
    """The first minimiser ``t`` (dimensionless, ``inf`` where the potential falls without
    bound along the line) and the number of struts' knots crossed to reach it."""

    t: float
    crossed: int


class StepLaw:
    """Every strut's force in one step as a function of its elongation (see the module doc).

    Parameters
    ----------
    law
        The struts' law.
    kappa_n
        The history at the step's start, mm.
    """

    def __init__(self, law: StrutLaw, kappa_n: FloatArray) -> None:
        S = np.asarray(law.S, dtype=np.float64)
        a1 = np.array(law.delta_pl(kappa_n), dtype=np.float64)
        a2 = np.maximum(kappa_n, a1)
        a3 = np.maximum(law.d_f, a2)
        if law.secant:
            with np.errstate(invalid="ignore", divide="ignore"):
                reload = np.where(a2 > 0.0, law.envelope(a2) / a2, S)
        else:
            reload = S
        self.S = S
        self.reload = np.asarray(reload, dtype=np.float64)
        self.k_s = np.asarray(law.k_s, dtype=np.float64)
        #: the knots ``(0, a₁, a₂, a₃)``, mm
        self.knots = (np.zeros_like(a1), a1, a2, a3)
        zero = np.zeros_like(S)
        #: the slope of each interval, N/mm, one row per strut
        self.slopes = np.column_stack([S, zero, self.reload, self.k_s, zero])

    def force(self, delta: FloatArray) -> FloatArray:
        """The struts' forces at elongations ``delta`` (mm), N."""
        _, a1, a2, a3 = self.knots
        return (
            self.S * np.minimum(delta, 0.0)
            + self.reload * (np.clip(delta, a1, a2) - a1)
            + self.k_s * (np.clip(delta, a2, a3) - a2)
        )

    def potential(self, delta: FloatArray) -> FloatArray:
        """Each strut's step potential ``ψ(Δ) = ∫₀^Δ P``, N·mm: the integral of
        :meth:`force`, term by term."""
        _, a1, a2, a3 = self.knots
        closed = 0.5 * self.S * np.minimum(delta, 0.0) ** 2
        c = np.clip(delta, a1, a2) - a1
        reload = self.reload * (0.5 * c * c + (a2 - a1) * np.maximum(delta - a2, 0.0))
        s = np.clip(delta, a2, a3) - a2
        soft = self.k_s * (0.5 * s * s + (a3 - a2) * np.maximum(delta - a3, 0.0))
        return closed + reload + soft

    def _piece(
        self, delta: FloatArray, right: bool, sel: NDArray[np.intp] | None = None
    ) -> NDArray[np.intp]:
        """Index of the interval ``delta`` is in (right: knots ≤ Δ counted; left: knots < Δ)."""
        idx = np.zeros(delta.shape, dtype=np.intp)
        for a in self.knots:
            a = a if sel is None else a[sel]
            idx += (a <= delta) if right else (a < delta)
        return idx

    def slope(
        self,
        delta: FloatArray,
        direction: FloatArray | None = None,
        sel: NDArray[np.intp] | None = None,
    ) -> FloatArray:
        """The slope (N/mm) of each strut's function at ``delta`` (mm) on the side
        ``direction`` points to (the right where it is None); ``sel``: the struts ``delta`` is
        of (all where None)."""
        idx = self._piece(delta, True, sel)
        if direction is not None:
            idx = np.where(direction < 0, self._piece(delta, False, sel), idx)
        slopes = self.slopes if sel is None else self.slopes[sel]
        return np.take_along_axis(slopes, idx[:, None], 1)[:, 0]

    def line_search(
        self, delta: FloatArray, step: FloatArray, P0: FloatArray, g0: float
    ) -> LineMinimum:
        """The first minimiser ``t > 0`` of ``Π(Δ + t δ)``, exactly.

        A bracket first (the derivative ≥ 0 at ``t_hi``: ``t = 1``, the step of a good
        preconditioner, then ×4), then a walk over the knots inside it only: the struts with
        no knot in the swept interval keep one slope, whose sum is found from the two force
        evaluations.

        Parameters
        ----------
        delta
            The elongations at ``t = 0``, mm.
        step
            Their change along the line, ``δ``, mm per unit ``t``.
        P0
            The forces at ``delta``, N.
        g0
            The derivative ``P0 · δ`` at ``t = 0``, N·mm (negative: a descent direction).
        """
        t_hi = 1.0
        for _ in range(60):
            P_hi = self.force(delta + t_hi * step)
            if float(P_hi @ step) >= 0.0:
                break
            t_hi *= 4.0
        else:
            return LineMinimum(np.inf, 0)
        d_hi = delta + t_hi * step
        lo, hi = np.minimum(delta, d_hi), np.maximum(delta, d_hi)
        inside = (self._piece(hi, True) - self._piece(lo, False)) > 0
        out = ~inside
        c_out = float((P_hi[out] - P0[out]) @ step[out]) / t_hi
        sel = np.flatnonzero(inside & (step != 0.0))
        dn, ddn = delta[sel], step[sel]
        c0 = c_out + float(self.slope(dn, ddn, sel) @ (ddn * ddn))
        K = np.column_stack([a[sel] for a in self.knots])
        T = (K - dn[:, None]) / ddn[:, None]
        sl = self.slopes[sel]
        jump_right = (sl[:, 1:] - sl[:, :-1]) * (ddn * ddn)[:, None]
        jump = np.where(ddn[:, None] > 0, jump_right, -jump_right)  # knot j: interval j ↔ j+1
        ok = (T > 0.0) & (T <= t_hi)
        t, jmp = T[ok], jump[ok]
        order = np.argsort(t, kind="stable")
        t, jmp = t[order], jmp[order]
        c_after = c0 + np.cumsum(jmp)
        c_before = np.concatenate([[c0], c_after[:-1]])
        gk = g0 + np.cumsum(c_before * np.diff(np.concatenate([[0.0], t])))
        hit = np.flatnonzero(gk >= 0.0)
        if hit.size:
            k = int(hit[0])
            t_prev = float(t[k - 1]) if k > 0 else 0.0
            g_prev = float(gk[k - 1]) if k > 0 else g0
            c = float(c_before[k])
            return LineMinimum(t_prev - g_prev / c if c > 0 else float(t[k]), k)
        c = float(c_after[-1]) if t.size else c0
        if c <= 0:  # round-off only: the derivative is ≥ 0 at t_hi
            return LineMinimum(t_hi, int(t.size))
        t_last = float(t[-1]) if t.size else 0.0
        g_last = float(gk[-1]) if t.size else g0
        return LineMinimum(min(t_last - g_last / c, t_hi), int(t.size))

"""The strut law on arrays: triangular softening of the matrix layer, elastic particles in series.

Every function here works on whole arrays of struts at once; nothing imports the network.

A strut of initial stiffness ``S`` (Eqs. 1–3), strength ``P_t = A f_t`` and elongation ``Δ``
follows the piecewise-linear force–elongation law (SPEC §3)::

    P = S Δ                             Δ ≤ Δ_p = P_t / S           (virgin, also compression)
    P = P_t + k_s (Δ − Δ_p)             Δ_p ≤ Δ ≤ Δ_f = 2 G_f / f_t  (softening envelope)
    P = 0                               Δ ≥ Δ_f                      (a fully formed crack)

``k_s = −P_t / (Δ_f − Δ_p)`` is the matrix softening modulus ``E_s A / L_m`` in series with the
elastic particle segments. The history variable ``κ`` is the largest elongation reached
(``κ = Δ_p`` for a virgin strut). Below the envelope a damaged strut (``κ > Δ_p``) unloads

* ``parallel`` (the paper's rule): on ``P = S (Δ − Δ_pl)`` with ``Δ_pl = κ − P_env(κ)/S``; for
  ``0 ≤ Δ ≤ Δ_pl`` the crack is open and carries nothing; for ``Δ ≤ 0`` the crack is closed
  and the strut is linear elastic with ``S`` (no compressive failure);
* ``secant`` (option): on ``P = (P_env(κ)/κ) Δ`` back to the origin; ``P = S Δ`` for ``Δ ≤ 0``.

A fully broken strut has dissipated ``½ P_t Δ_f = G_f A`` exactly.

Snapback struts (``Δ_f ≤ Δ_p``: small ``G_f`` or long, compliant struts; this includes the
matrix-level condition ``ε_f ≤ ε_p`` of the paper) cannot soften stably under any control of
their own elongation. They are made brittle: their envelope drops from ``P_t`` to 0 at
``Δ_p`` (``Δ_f`` is set to ``Δ_p``), and the solver releases their force at fixed load
(see :mod:`partfrac.solvers.events`) and mark them broken with ``κ = +∞``.
Such a strut dissipates ``½ P_t Δ_p`` plus the work done
on it while its force is released, which is more than ``G_f A``; the run counts them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from partfrac.paper import AGGREGATE_TO_MATRIX, E_M, F_T, G_F
from partfrac.validation import MAGNITUDE_TEXT, carried

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class Branch(IntEnum):
    """Linear pieces of the strut law. A strut's branch follows from ``(Δ, κ)`` and a side."""

    ELASTIC = 0  #: virgin, Δ ≤ Δ_p: P = S Δ
    SOFTENING = 1  #: on the envelope, κ = Δ: P = P_t + k_s (Δ − Δ_p)
    UNLOADING = 2  #: damaged, below the envelope, carrying tension
    OPEN = 3  #: damaged, open crack, no force
    CLOSED = 4  #: damaged, in compression: P = S Δ


UNLOADING_RULES = ("parallel", "secant")


@dataclass(frozen=True)
class Matrix:
    """Material of the matrix layer and the particles.

    Parameters
    ----------
    G_f
        Fracture energy of the interparticle layer, N/mm (paper: 0.024 N/mm = 24 N/m).
    f_t
        Tensile strength of the matrix, MPa (paper: 3 MPa).
    E_m
        Young's modulus of the matrix, MPa (paper: 30 000 MPa).
    E_a
        Young's modulus of the aggregate particles, MPa (paper: 6 E_m = 180 000 MPa).
    unloading
        ``"parallel"`` (the paper: unloading parallel to the initial tangent) or ``"secant"``.

    Every modulus, strength and energy is of magnitude in [1e-30, 1e30]
    (:mod:`partfrac.validation`), so that the derived quantities (the softening length
    ``2 G_f / f_t``, the strut stiffnesses, strengths and energies) are finite normal numbers.
    """

    G_f: float = G_F
    f_t: float = F_T
    E_m: float = E_M
    E_a: float = AGGREGATE_TO_MATRIX * E_M
    unloading: str = "parallel"

    def __post_init__(self) -> None:
        for name in ("G_f", "f_t", "E_m", "E_a"):
            value = getattr(self, name)
            unit = "N/mm" if name == "G_f" else "MPa"
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise ValueError(
                    f"{name}: expected a positive finite number in {unit}, got {value!r}"
                )
            if not carried(float(value)):
                raise ValueError(
                    f"{name}: expected a positive number in {unit} of {MAGNITUDE_TEXT}, "
                    f"got {value!r}"
                )
        if self.unloading not in UNLOADING_RULES:
            raise ValueError(
                f"unloading: expected one of {', '.join(UNLOADING_RULES)}, got {self.unloading!r}"
            )

    @property
    def eps_p(self) -> float:
        """Matrix strain at peak stress, f_t / E_m (dimensionless)."""
        return self.f_t / self.E_m


def series_stiffness(
    L_i: FloatArray, L_j: FloatArray, L_m: FloatArray, A: FloatArray, E_a: float, E_m: float
) -> tuple[FloatArray, FloatArray]:
    """Eqs. 1–3: ``(S, S_a)``, the strut stiffness and its particles' series stiffness, N/mm.

    ``L_i, L_j, L_m`` are segment lengths in mm, ``A`` the cross-section in mm², moduli in MPa.
    """
    S_a = 1.0 / (L_i / (E_a * A) + L_j / (E_a * A))
    S_m = E_m * A / L_m
    S = 1.0 / (1.0 / S_a + 1.0 / S_m)
    return S, S_a


@dataclass(frozen=True)
class StrutLaw:
    """The force–elongation law of ``m`` struts (arrays of length m).

    Build it with :meth:`from_segments`. Forces in N, elongations in mm, stiffnesses in N/mm,
    energies in N·mm.
    """

    S: FloatArray
    S_a: FloatArray
    L_m: FloatArray
    A: FloatArray
    P_t: FloatArray
    d_p: FloatArray
    d_f: FloatArray
    k_s: FloatArray
    snapback: NDArray[np.bool_]
    G_f: float
    secant: bool
    #: Struts that never soften (e.g. the elastic truss of a hybrid beam): their strength is
    #: set beyond reach and they are left out of the force scale of the solvers' tolerances.
    elastic: NDArray[np.bool_] | None = None

    def subset(self, idx: NDArray[np.int64]) -> StrutLaw:
        """The law of the struts ``idx`` only (their arrays, in that order).

        Built field by field as the dataclass's own ``__init__`` would (``dataclasses.replace``
        looked the fields up and checked them again on every call: a driver takes several
        subsets per event)."""
        new = object.__new__(type(self))
        for name in _LAW_FIELDS:
            value = getattr(self, name)
            object.__setattr__(new, name, value[idx] if isinstance(value, np.ndarray) else value)
        return new

    @property
    def strength_scale(self) -> float:
        """The largest strength of a strut that can soften, N (1 if there is none)."""
        P = self.P_t if self.elastic is None else self.P_t[~self.elastic]
        return float(P.max()) if P.size else 1.0

    @classmethod
    def from_segments(
        cls,
        L_i: FloatArray,
        L_j: FloatArray,
        L_m: FloatArray,
        A: FloatArray,
        material: Matrix,
    ) -> StrutLaw:
        """The law of struts with particle segments ``L_i, L_j`` and matrix ``L_m`` (mm),
        cross-section ``A`` (mm², thickness included in 2D)."""
        L_i, L_j, L_m, A = (np.asarray(a, dtype=np.float64) for a in (L_i, L_j, L_m, A))
        if np.any(L_m <= 0):
            bad = np.flatnonzero(L_m <= 0)[:10]
            raise ValueError(
                f"L_m: expected positive matrix segment lengths in mm, struts {bad.tolist()}"
            )
        S, S_a = series_stiffness(L_i, L_j, L_m, A, material.E_a, material.E_m)
        P_t = A * material.f_t
        d_p = P_t / S
        d_f_full = np.full_like(S, 2.0 * material.G_f / material.f_t)
        finite = np.isfinite(S) & (S > 0) & np.isfinite(P_t) & (P_t > 0) & np.isfinite(d_p)
        if not finite.all():
            bad = np.flatnonzero(~finite)[:10]
            raise ValueError(
                "material: the stiffness or strength of struts "
                f"{bad.tolist()} is not a finite positive number (S = "
                f"{S[bad[:3]].tolist()} N/mm, P_t = {P_t[bad[:3]].tolist()} N): the moduli, "
                "strength, thickness and particle sizes together leave the range of the "
                "arithmetic"
            )
        snapback = d_f_full <= d_p
        d_f = np.where(snapback, d_p, d_f_full)
        with np.errstate(divide="ignore"):
            k_s = np.where(snapback, 0.0, -P_t / (d_f - d_p))
        return cls(
            S=S,
            S_a=S_a,
            L_m=L_m,
            A=A,
            P_t=P_t,
            d_p=d_p,
            d_f=d_f,
            k_s=k_s,
            snapback=snapback,
            G_f=material.G_f,
            secant=material.unloading == "secant",
        )

    @property
    def n_struts(self) -> int:
        return int(self.S.shape[0])

    @property
    def n_snapback(self) -> int:
        """Number of struts whose own law would snap back (made brittle, see module doc)."""
        return int(np.count_nonzero(self.snapback))

    @cached_property
    def fracture_energy(self) -> FloatArray:
        """Energy dissipated when broken along the envelope, ``½ P_t Δ_f`` (= G_f A), N·mm."""
        return 0.5 * self.P_t * self.d_f

    # ------------------------------------------------------------------ envelope and history
    def initial_kappa(self) -> FloatArray:
        """History variable of virgin struts: ``κ = Δ_p``."""
        return self.d_p.copy()

    def _envelope(self, kappa: FloatArray) -> FloatArray:
        with np.errstate(invalid="ignore"):
            soft = self.P_t + self.k_s * (kappa - self.d_p)
        return np.where(kappa >= self.d_f, 0.0, np.maximum(soft, 0.0))

    def _memo(
        self, name: str, kappa: FloatArray, make: Callable[[FloatArray], FloatArray]
    ) -> FloatArray:
        """``make(kappa)``, remembered for the last history seen: a driver asks for the same
        envelope quantities of one κ many times per step. The check is by value (κ may be
        changed in place), the result read-only."""
        memo: dict[str, tuple[FloatArray, FloatArray]] = self.__dict__.setdefault("_memo_store", {})
        hit = memo.get(name)
        if hit is not None and hit[0].shape == kappa.shape and np.array_equal(hit[0], kappa):
            return hit[1]
        out = make(kappa)
        out.setflags(write=False)
        memo[name] = (np.array(kappa, dtype=np.float64, copy=True), out)
        return out

    def envelope(self, kappa: FloatArray) -> FloatArray:
        """Force on the envelope at ``κ ≥ Δ_p``, N (read-only array)."""
        if kappa.shape != self.S.shape:
            return self._envelope(kappa)
        return self._memo("envelope", kappa, self._envelope)

    def damaged(self, kappa: FloatArray) -> NDArray[np.bool_]:
        return kappa > self.d_p

    def delta_pl(self, kappa: FloatArray) -> FloatArray:
        """Elongation at which the unloading line reaches zero force (parallel rule), mm."""
        if self.secant:
            return np.zeros_like(kappa)
        return self._memo(
            "delta_pl",
            kappa,
            lambda k: np.where(self.damaged(k), k - self.envelope(k) / self.S, 0.0),
        )

    def update_kappa(self, delta: FloatArray, kappa: FloatArray) -> FloatArray:
        """History after reaching ``Δ``: ``κ ← max(κ, Δ)`` (capped at Δ_f)."""
        return np.minimum(np.maximum(kappa, delta), np.maximum(self.d_f, kappa))

    # ------------------------------------------------------------------ the law itself
    def force(self, delta: FloatArray, kappa: FloatArray) -> FloatArray:
        """Strut force ``P(Δ; κ)`` in N for elongations ``Δ`` (mm) and history ``κ`` (mm).

        ``κ`` must already include ``Δ`` (see :meth:`update_kappa`).
        """
        delta = np.asarray(delta, dtype=np.float64)
        P_env = self.envelope(kappa)
        elastic = self.S * delta
        if self.secant:
            with np.errstate(invalid="ignore", divide="ignore"):
                below = np.where(kappa > 0, P_env / kappa, 0.0) * delta
        else:
            below = np.maximum(self.S * (delta - self.delta_pl(kappa)), 0.0)
        on_env = np.where(delta >= kappa, P_env, below)
        damaged = self.damaged(kappa)
        return np.where(delta <= 0.0, elastic, np.where(damaged, on_env, elastic))

    def branch(
        self, delta: FloatArray, kappa: FloatArray, side: NDArray[np.int8] | int = 1
    ) -> NDArray[np.int8]:
        """The branch a strut is on just to the ``side`` (+1 right, −1 left) of ``Δ``.

        ``side`` decides only at the kinks: ``Δ_p``/``κ`` (elastic or unloading vs softening),
        ``Δ_pl`` (open vs unloading), 0 (closed vs open/unloading).
        """
        side = np.broadcast_to(np.asarray(side), delta.shape)
        right = side > 0
        damaged = self.damaged(kappa)
        broken = kappa >= self.d_f
        d_pl = self.delta_pl(kappa)
        # virgin: elastic left of Δ_p (and at it going left), softening right of it
        at_or_past_peak = np.where(right, delta >= kappa, delta > kappa)
        out = np.where(
            at_or_past_peak & ~self.snapback, np.int8(Branch.SOFTENING), np.int8(Branch.ELASTIC)
        )
        # damaged
        neg = np.where(right, delta < 0.0, delta <= 0.0)
        on_env = at_or_past_peak & ~broken
        if self.secant:
            open_ = np.zeros_like(neg)
        else:
            open_ = np.where(right, delta < d_pl, delta <= d_pl)
        # damaged: the later rules win (np.where, not boolean-mask assignment: 3× faster)
        d_out = np.where(
            neg,
            np.int8(Branch.CLOSED),
            np.where(
                on_env & ~self.snapback,
                np.int8(Branch.SOFTENING),
                np.where(open_ | broken, np.int8(Branch.OPEN), np.int8(Branch.UNLOADING)),
            ),
        )
        return np.where(damaged, d_out, out).astype(np.int8, copy=False)

    def tangent(self, branch: NDArray[np.int8], kappa: FloatArray) -> FloatArray:
        """Tangent stiffness of each strut on ``branch``, N/mm (negative when softening)."""
        # selections by np.where, not boolean-mask assignment (4× faster on 10⁴–10⁵ struts)
        k = np.where(
            branch == Branch.SOFTENING, self.k_s, np.where(branch == Branch.OPEN, 0.0, self.S)
        )
        if self.secant:
            unl = branch == Branch.UNLOADING
            with np.errstate(invalid="ignore", divide="ignore"):
                k = np.where(unl, self.envelope(kappa) / kappa, k)
        return k

    def bounds(self, branch: NDArray[np.int8], kappa: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(lo, hi)``: the elongations (mm) between which a strut stays on ``branch``."""
        d_pl = self.delta_pl(kappa)
        broken = kappa >= self.d_f
        # nested selections, not a boolean-mask assignment per branch (on 36 000 struts the masks
        # take 3 ms per call, these ≈ 1 on a loaded machine; np.choose is no faster than masks)
        b = branch
        lo = np.where(
            b == Branch.SOFTENING,
            kappa,
            np.where(
                b == Branch.UNLOADING,
                0.0 if self.secant else d_pl,
                np.where(b == Branch.OPEN, 0.0, -np.inf),
            ),
        )
        hi = np.where(
            (b == Branch.ELASTIC) | (b == Branch.UNLOADING),
            kappa,
            np.where(
                b == Branch.SOFTENING,
                self.d_f,
                np.where(
                    b == Branch.OPEN,
                    np.where(broken, np.inf, d_pl),
                    np.where(b == Branch.CLOSED, 0.0, np.inf),
                ),
            ),
        )
        return lo, hi

    # ------------------------------------------------------------------ energies
    def envelope_work(self, kappa: FloatArray) -> FloatArray:
        """Work done on a strut pulled along its envelope from 0 to ``κ ≥ Δ_p``, N·mm."""
        k = np.minimum(kappa, self.d_f)
        P = self._envelope(k)
        return 0.5 * self.P_t * self.d_p + 0.5 * (self.P_t + P) * (k - self.d_p)

    def stored_energy(
        self, delta: FloatArray, kappa: FloatArray, force: FloatArray | None = None
    ) -> FloatArray:
        """Recoverable (elastic) energy in each strut at ``(Δ, κ)``, N·mm. ``force``: the
        struts' forces there, N, where the caller has them (``force(Δ, κ)`` otherwise)."""
        P = self.force(delta, kappa) if force is None else force
        if self.secant:
            return 0.5 * P * delta
        return 0.5 * P * P / self.S

    def dissipated_energy(self, kappa: FloatArray) -> FloatArray:
        """Energy dissipated by each strut with history ``κ``, N·mm (0 for virgin struts).

        Struts made brittle (snapback) dissipate ``½ P_t Δ_p`` here; the work done on them while
        their force is released is added by the solver.
        """
        P = self.envelope(kappa)
        if self.secant:
            rec = 0.5 * P * np.minimum(kappa, self.d_f)
        else:
            rec = 0.5 * P * P / self.S
        return np.where(self.damaged(kappa), self.envelope_work(kappa) - rec, 0.0)

    def matrix_strain(self, delta: FloatArray, kappa: FloatArray) -> FloatArray:
        """Mean matrix-layer strain (Eq. 9 with the sign of Eq. 8): ``(Δ − P/S_a) / L_m``."""
        return (delta - self.force(delta, kappa) / self.S_a) / self.L_m


#: The fields of :class:`StrutLaw`, in order (for :meth:`StrutLaw.subset`).
_LAW_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(StrutLaw))


class SplitLaw:
    """A :class:`StrutLaw` evaluated on virgin struts by their closed forms and on the rest by
    the law itself, on their subset: the same values, bit for bit, at a fraction of the cost
    where most struts are virgin (a driver's struts away from the crack band).

    A virgin strut (``κ = Δ_p``) that is not brittle has ``P = S Δ``, is on the elastic branch
    left of ``Δ_p`` and on the softening one at or right of it, and stays on it between
    ``(−∞, κ)`` (elastic) or ``(κ, Δ_f)`` (softening): each one or two array passes, where the
    law's general selections take ten to twenty. The rest, damaged or brittle struts (a brittle
    strut's ``Δ_f = Δ_p`` makes it broken at once), go through the law's own methods on
    ``law.subset``, kept while the set is the same (damage only grows).
    """

    def __init__(self, law: StrutLaw) -> None:
        self.law = law
        #: the brittle (snapback) struts, None where the law has none
        self.brittle = law.snapback if law.n_snapback else None
        self._idx: IntArray | None = None
        self._sub: StrutLaw | None = None

    def indices(self, kappa: FloatArray) -> IntArray:
        """The struts that are damaged or brittle at ``κ`` (sorted; the array kept while the
        set is the same)."""
        mask = kappa > self.law.d_p
        if self.brittle is not None:
            mask |= self.brittle
        old = self._idx
        # the same set as before if it holds every strut it held and no more (a count and a
        # gather, where listing the set again took a pass of flatnonzero each call)
        if old is not None and int(np.count_nonzero(mask)) == old.size and mask[old].all():
            return old
        self._idx, self._sub = np.flatnonzero(mask), None
        return self._idx

    def rest(self, kappa: FloatArray) -> tuple[IntArray, StrutLaw]:
        """``(idx, law.subset(idx))`` for the struts that are damaged or brittle at ``κ``
        (:meth:`indices`; the subset built once per set, where it is asked for)."""
        idx = self.indices(kappa)
        if self._sub is None:
            self._sub = self.law.subset(idx)
        return idx, self._sub

    def tangent(self, branch: NDArray[np.int8], kappa: FloatArray) -> FloatArray:
        """:meth:`StrutLaw.tangent`, N/mm: a virgin strut's ``k_s`` on the softening branch,
        ``S`` on the elastic one (the only branches it can have)."""
        idx, sub = self.rest(kappa)
        out = np.where(branch == Branch.SOFTENING, self.law.k_s, self.law.S)
        out[idx] = sub.tangent(branch[idx], kappa[idx])
        return out

    def force(self, delta: FloatArray, kappa: FloatArray) -> FloatArray:
        """:meth:`StrutLaw.force`, N."""
        idx, sub = self.rest(kappa)
        out = self.law.S * delta
        out[idx] = sub.force(delta[idx], kappa[idx])
        return out

    def branch(self, delta: FloatArray, kappa: FloatArray) -> NDArray[np.int8]:
        """:meth:`StrutLaw.branch` to the right (``side = +1``)."""
        idx, sub = self.rest(kappa)
        out = np.where(delta >= kappa, np.int8(Branch.SOFTENING), np.int8(Branch.ELASTIC))
        out[idx] = sub.branch(delta[idx], kappa[idx])
        return out

    def bounds(self, branch: NDArray[np.int8], kappa: FloatArray) -> tuple[FloatArray, FloatArray]:
        """:meth:`StrutLaw.bounds`, mm, for branches a strut can have: a virgin one is elastic
        or softening (those are the only branches :meth:`StrutLaw.branch` gives it)."""
        idx, sub = self.rest(kappa)
        soft = branch == Branch.SOFTENING
        lo = np.where(soft, kappa, -np.inf)
        hi = np.where(soft, self.law.d_f, kappa)
        lo[idx], hi[idx] = sub.bounds(branch[idx], kappa[idx])
        return lo, hi

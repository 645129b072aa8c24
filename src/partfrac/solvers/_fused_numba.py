"""The event driver's fused per-strut passes, compiled by numba (see :mod:`.fused`).

Each kernel is one loop over the struts doing, strut by strut, the arithmetic of the numpy
forms it replaces (``StrutLaw.branch``/``tangent``/``bounds``/``force``/``dissipated_energy``,
``StrutLaw.update_kappa``, ``_nearest_kinks``, ``_event_times``, ``_states``), in the same
order, so each strut's value is the same double. ``_max``/``_min`` are numpy's
``maximum``/``minimum`` on two scalars (a NaN in either gives NaN; of two equal zeros the
second). ``error_model="numpy"``: a division by zero gives ±inf or NaN as in numpy. No
``fastmath``: no contraction into fused multiply-adds, no reassociation.

Two styles, each where it measured faster (the 8 000 spheres' 36 631 struts): branches where the
common case (a virgin or elastic strut) skips work, such as the envelope's division
(``branch_tangent``, ``event_times``, ``kinks``); every candidate computed and then selected
(plain ``x if c else y`` between locals, conditions combined by ``&``/``|``, which do not
short-circuit) where unpredictable branches cost more (``history_force``, ``states_signs``:
2–5× faster so).

Only :mod:`.fused` imports this module (numba is an optional dependency: ``partfrac[fast]``).
The branch and state codes are those of ``material.law.Branch`` and ``records.StrutState``
(a test checks them).
"""

from __future__ import annotations

import numba as nb
import numpy as np

_ELASTIC, _SOFTENING, _UNLOADING, _OPEN, _CLOSED = 0, 1, 2, 3, 4  # Branch
_S_ELASTIC, _S_SOFTENING, _S_UNLOADING, _S_OPEN = 0, 1, 2, 3  # StrutState

_jit = nb.njit(cache=True, error_model="numpy", nogil=True)
_inline = nb.njit(cache=True, error_model="numpy", nogil=True, inline="always")


@_inline
def _max(a: float, b: float) -> float:
    pick_a = (a > b) | (a != a)
    return a if pick_a else b


@_inline
def _min(a: float, b: float) -> float:
    pick_a = (a < b) | (a != a)
    return a if pick_a else b


@_inline
def _envelope(kappa: float, P_t: float, k_s: float, d_p: float, d_f: float) -> float:
    soft = _max(P_t + k_s * (kappa - d_p), 0.0)
    broken = kappa >= d_f
    return 0.0 if broken else soft


@_inline
def _d_pl(kappa: float, env: float, S: float, d_p: float, secant: bool) -> float:
    """``Δ_pl`` of the parallel rule from the envelope force ``env`` (0 where virgin or
    secant)."""
    d_pl = kappa - env / S
    zero = secant | (not (kappa > d_p))
    return 0.0 if zero else d_pl


@_inline
def _d_pl_of(
    kappa: float, S: float, P_t: float, k_s: float, d_p: float, d_f: float, secant: bool
) -> float:
    """:func:`_d_pl` with its envelope, computed only where it is asked for (in a branch)."""
    if secant or not (kappa > d_p):
        return 0.0
    return kappa - _envelope(kappa, P_t, k_s, d_p, d_f) / S


@_inline
def _branch_tangent_of(d, ka, S, P_t, k_s, d_p, d_f, snap, secant):  # type: ignore[no-untyped-def]
    """A strut's branch to the right of ``d`` at history ``ka`` and its tangent (its law's
    values ``S`` … ``snap``)."""
    past = d >= ka
    if not (ka > d_p):
        b = _SOFTENING if (past and not snap) else _ELASTIC
    else:
        broken = ka >= d_f
        if d < 0.0:
            b = _CLOSED
        elif past and not broken and not snap:
            b = _SOFTENING
        elif broken or (not secant and d < _d_pl_of(ka, S, P_t, k_s, d_p, d_f, secant)):
            b = _OPEN
        else:
            b = _UNLOADING
    if b == _SOFTENING:
        k = k_s
    elif b == _OPEN:
        k = 0.0
    elif secant and b == _UNLOADING:
        k = _envelope(ka, P_t, k_s, d_p, d_f) / ka
    else:
        k = S
    return b, k


@_jit
def branch_tangent(delta, kappa, S, P_t, k_s, d_p, d_f, snapback, secant, br, k):  # type: ignore[no-untyped-def]
    """Branch to the right of ``delta`` and its tangent, into ``br`` (int8) and ``k``.
    Branches, not selects: the virgin struts (most of them) skip the envelope's division."""
    for i in range(delta.shape[0]):
        b, t = _branch_tangent_of(
            delta[i], kappa[i], S[i], P_t[i], k_s[i], d_p[i], d_f[i], snapback[i], secant
        )
        br[i] = b
        k[i] = t


@_jit
def branch_tangent_at(at, d_at, kappa, S, P_t, k_s, d_p, d_f, snapback, secant, br, k):  # type: ignore[no-untyped-def]
    """:func:`branch_tangent` of the struts ``at`` only, at elongations ``d_at`` (one per
    strut of ``at``), into ``br[j]``, ``k[j]``: the law's subset without gathering it."""
    for j in range(at.shape[0]):
        i = at[j]
        b, t = _branch_tangent_of(
            d_at[j], kappa[i], S[i], P_t[i], k_s[i], d_p[i], d_f[i], snapback[i], secant
        )
        br[j] = b
        k[j] = t


@_jit
def dissipation_at(at, kappa, S, P_t, k_s, d_p, d_f, secant, D):  # type: ignore[no-untyped-def]
    """``StrutLaw.dissipated_energy`` of the struts ``at`` into ``D[at]`` (N·mm): the work
    along the envelope to ``κ`` less what the strut would give back."""
    for j in range(at.shape[0]):
        i = at[j]
        ka, Pti, ksi, dpi, dfi = kappa[i], P_t[i], k_s[i], d_p[i], d_f[i]
        P = _envelope(ka, Pti, ksi, dpi, dfi)
        kc = _min(ka, dfi)
        if secant:
            rec = 0.5 * P * kc
        else:
            rec = 0.5 * P * P / S[i]
        Pk = _envelope(kc, Pti, ksi, dpi, dfi)
        work = 0.5 * Pti * dpi + 0.5 * (Pti + Pk) * (kc - dpi)
        D[i] = work - rec if ka > dpi else 0.0


@_jit
def event_times(r, branch, kappa, flag, kv, delta, S, P_t, k_s, d_p, d_f, secant, ztol, tau):  # type: ignore[no-untyped-def]
    """Each strut's parameter to its next event into ``tau``: the bounds of
    ``StrutLaw.bounds`` on ``branch``, the reference elongation (the kink's ``kv`` where
    ``flag``, else ``delta``) and ``_event_times`` with the rest tolerance ``ztol``.
    Branches on the branch code: most struts are elastic, and only the unloading and open
    ones need ``Δ_pl``."""
    for i in range(r.shape[0]):
        b, ka, ri = branch[i], kappa[i], r[i]
        if b == _SOFTENING:
            lo, hi = ka, d_f[i]
        elif b == _UNLOADING:
            lo = 0.0 if secant else _d_pl_of(ka, S[i], P_t[i], k_s[i], d_p[i], d_f[i], secant)
            hi = ka
        elif b == _OPEN:
            lo = 0.0
            if ka >= d_f[i]:
                hi = np.inf
            else:
                hi = _d_pl_of(ka, S[i], P_t[i], k_s[i], d_p[i], d_f[i], secant)
        elif b == _CLOSED:
            lo, hi = -np.inf, 0.0
        elif b == _ELASTIC:
            lo, hi = -np.inf, ka
        else:
            lo, hi = -np.inf, np.inf
        ref = kv[i] if flag[i] else delta[i]
        t = ((hi if ri > 0.0 else lo) - ref) / ri
        moving = abs(ri) > ztol
        t = t if moving else np.inf
        tau[i] = _max(t, 0.0)


@_jit
def history_force(delta, kappa, S, P_t, k_s, d_p, d_f, d_f_band, d_p_band, secant, kap, P):  # type: ignore[no-untyped-def]
    """The driver's history update (``_update_kappa``: κ ← max(κ, Δ) capped at Δ_f, snapped
    to Δ_f or Δ_p within their bands) into ``kap`` and the force ``P(Δ; κ)`` into ``P``."""
    for i in range(delta.shape[0]):
        d, ka, df, dp, Si = delta[i], kappa[i], d_f[i], d_p[i], S[i]
        new = _min(_max(ka, d), _max(df, ka))
        to_f = (new < df) & (new >= d_f_band[i])
        new = df if to_f else new
        to_p = (new > dp) & (new <= d_p_band[i])
        new = dp if to_p else new
        kap[i] = new
        env = _envelope(new, P_t[i], k_s[i], dp, df)
        elastic = Si * d
        d_pl = _d_pl(new, env, Si, dp, secant)
        pos = new > 0
        secant_k = env / new
        secant_k = secant_k if pos else 0.0
        below_secant = secant_k * d
        below_parallel = _max(Si * (d - d_pl), 0.0)
        below = below_secant if secant else below_parallel
        on = d >= new
        on_env = env if on else below
        damaged = new > dp
        P_d = on_env if damaged else elastic
        neg = d <= 0.0
        P[i] = elastic if neg else P_d


@_jit
def kinks(delta, kappa, S, P_t, k_s, d_p, d_f, two_eta, secant, flag, kv):  # type: ignore[no-untyped-def]
    """``_nearest_kinks`` on every strut: the nearest kink (``κ``, ``Δ_pl``, 0; the first of
    equals) into ``kv`` and whether it lies within ``2 η`` into ``flag``."""
    for i in range(delta.shape[0]):
        d, ka = delta[i], kappa[i]
        broken = ka >= d_f[i]
        damaged = ka > d_p[i]
        c = np.inf if broken else ka
        dd = abs(c - d)
        if not secant:
            c1 = (
                _d_pl_of(ka, S[i], P_t[i], k_s[i], d_p[i], d_f[i], secant)
                if (damaged and not broken)
                else np.inf
            )
            dc = abs(c1 - d)
            if dc < dd:
                c, dd = c1, dc
        c2 = 0.0 if damaged else np.inf
        dc = abs(c2 - d)
        if dc < dd:
            c, dd = c2, dc
        kv[i] = c
        flag[i] = dd <= two_eta[i]


@_jit
def states_signs(r, ztol, kappa, branch, d_p, d_f, rate_sign, states):  # type: ignore[no-untyped-def]
    """SPEC §6 states (``_states``) into ``states`` and, in place, each moving strut's rate
    sign into ``rate_sign`` (``|r| > ztol``; the others keep theirs)."""
    for i in range(r.shape[0]):
        ri, ka, old, b = r[i], kappa[i], rate_sign[i], branch[i]
        sign = np.int8(ri > 0) - np.int8(ri < 0)
        moving = abs(ri) > ztol
        rate_sign[i] = sign if moving else old
        soft = b == _SOFTENING
        st = np.int8(_S_SOFTENING) if soft else np.int8(_S_UNLOADING)
        broken = ka >= d_f[i]
        st = np.int8(_S_OPEN) if broken else st
        damaged = ka > d_p[i]
        states[i] = st if damaged else np.int8(_S_ELASTIC)


@_jit
def strut_dot(cols, n, sign, x, y):  # type: ignore[no-untyped-def]
    """``y = A x`` for a 3D compatibility matrix ``A`` whose row e is ``sign_e nᵀ`` at the
    columns ``cols[e, :3]`` and ``−sign_e nᵀ`` at ``cols[e, 3:]`` (−1: no column), summed
    from 0.0 in that order, as scipy's CSR product sums a row's sorted entries. (The three
    axes are a literal: a loop bound read from ``n.shape`` made it twice as slow.)"""
    for e in range(n.shape[0]):
        s0 = sign[e]
        s = 0.0
        for k in range(3):
            c = cols[e, k]
            if c >= 0:
                s += (s0 * n[e, k]) * x[c]
        for k in range(3):
            c = cols[e, 3 + k]
            if c >= 0:
                s += (-s0 * n[e, k]) * x[c]
        y[e] = s


@_jit
def strut_tdot(cols, n, sign, p, f):  # type: ignore[no-untyped-def]
    """``f = Aᵀ p`` (``A`` as in :func:`strut_dot`; ``f`` zeroed here): each column's terms
    added strut by strut in increasing order, as scipy's CSR product with ``Aᵀ`` (sorted
    indices) sums a row."""
    f[:] = 0.0
    for e in range(n.shape[0]):
        s0 = sign[e]
        pe = p[e]
        for k in range(3):
            c = cols[e, k]
            if c >= 0:
                f[c] += (s0 * n[e, k]) * pe
        for k in range(3):
            c = cols[e, 3 + k]
            if c >= 0:
                f[c] += (-s0 * n[e, k]) * pe


@_jit
def packed_drop(ap, n, k, out):  # type: ignore[no-untyped-def]
    """``complementarity.packed_drop`` into ``out`` ((n − 1) n / 2 values): the packed rows
    of ``L`` without row and column ``k``, the trailing block updated by the rotations of
    columns k+1 … row by row. Row ``i`` applies the rotations of the columns before its
    diagonal in order (``l ← (l + s x)/c``, ``x ← c x − s l``), then makes its own; each
    entry sees the operations of the numpy form (which goes column by column) in the same
    order, hence the same bits. Two rows at a time (the second finishes with the first's
    rotation): the chain through ``x`` of one row is latency-bound, two interleave (2×)."""
    h = k * (k + 1) // 2
    out[:h] = ap[:h]
    m = n - k - 1
    c = np.empty(m)
    s = np.empty(m)
    r = 0
    while r < m:
        i = k + 1 + r
        src = i * (i + 1) // 2  # row i of L in ap
        dst = (i - 1) * i // 2  # row i − 1 of the result in out
        out[dst : dst + k] = ap[src : src + k]
        x1 = ap[src + k]
        if r + 1 < m:
            src2, dst2 = src + i + 1, dst + i  # the next row
            out[dst2 : dst2 + k] = ap[src2 : src2 + k]
            x2 = ap[src2 + k]
            for p in range(r):
                cp, sp = c[p], s[p]
                l1 = (ap[src + k + 1 + p] + sp * x1) / cp
                l2 = (ap[src2 + k + 1 + p] + sp * x2) / cp
                x1 = cp * x1 - sp * l1
                x2 = cp * x2 - sp * l2
                out[dst + k + p] = l1
                out[dst2 + k + p] = l2
            d = ap[src + i]
            rr = np.sqrt(d * d + x1 * x1)
            c[r], s[r] = rr / d, x1 / d
            out[dst + k + r] = rr
            l2 = (ap[src2 + k + 1 + r] + s[r] * x2) / c[r]
            x2 = c[r] * x2 - s[r] * l2
            out[dst2 + k + r] = l2
            d = ap[src2 + i + 1]
            rr = np.sqrt(d * d + x2 * x2)
            c[r + 1], s[r + 1] = rr / d, x2 / d
            out[dst2 + k + r + 1] = rr
            r += 2
        else:
            for p in range(r):
                l1 = (ap[src + k + 1 + p] + s[p] * x1) / c[p]
                x1 = c[p] * x1 - s[p] * l1
                out[dst + k + p] = l1
            d = ap[src + i]
            rr = np.sqrt(d * d + x1 * x1)
            c[r], s[r] = rr / d, x1 / d
            out[dst + k + r] = rr
            r += 1

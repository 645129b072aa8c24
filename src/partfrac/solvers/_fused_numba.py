"""The event driver's fused per-strut passes, compiled by numba (see :mod:`.fused`).

Each kernel is one loop over the struts doing, strut by strut, the arithmetic of the numpy
forms it replaces (``StrutLaw.branch``/``tangent``/``bounds``/``force``,
``StrutLaw.update_kappa``, ``_nearest_kinks``, ``_event_times``, ``_states``), in the same
order, so each strut's value is the same double. ``_max``/``_min`` are numpy's
``maximum``/``minimum`` on two scalars (a NaN in either gives NaN; of two equal zeros the
second). ``error_model="numpy"``: a division by zero gives ±inf or NaN as in numpy, and no
``fastmath``: no contraction into fused multiply-adds, no reassociation.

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


@_jit
def _max(a: float, b: float) -> float:
    return a if (a > b or a != a) else b


@_jit
def _min(a: float, b: float) -> float:
    return a if (a < b or a != a) else b


@_jit
def _envelope(kappa: float, P_t: float, k_s: float, d_p: float, d_f: float) -> float:
    soft = P_t + k_s * (kappa - d_p)
    return 0.0 if kappa >= d_f else _max(soft, 0.0)


@_jit
def _d_pl(
    kappa: float, S: float, P_t: float, k_s: float, d_p: float, d_f: float, secant: bool
) -> float:
    if secant or not (kappa > d_p):
        return 0.0
    return kappa - _envelope(kappa, P_t, k_s, d_p, d_f) / S


@_jit
def branch_tangent(delta, kappa, S, P_t, k_s, d_p, d_f, snapback, secant, br, k):  # type: ignore[no-untyped-def]
    """Branch to the right of ``delta`` and its tangent, into ``br`` (int8) and ``k``."""
    for i in range(delta.shape[0]):
        d, ka = delta[i], kappa[i]
        past = d >= ka
        if not (ka > d_p[i]):
            b = _SOFTENING if (past and not snapback[i]) else _ELASTIC
        else:
            broken = ka >= d_f[i]
            if d < 0.0:
                b = _CLOSED
            elif past and not broken and not snapback[i]:
                b = _SOFTENING
            elif broken or (
                not secant and d < _d_pl(ka, S[i], P_t[i], k_s[i], d_p[i], d_f[i], secant)
            ):
                b = _OPEN
            else:
                b = _UNLOADING
        br[i] = b
        if b == _SOFTENING:
            k[i] = k_s[i]
        elif b == _OPEN:
            k[i] = 0.0
        elif secant and b == _UNLOADING:
            k[i] = _envelope(ka, P_t[i], k_s[i], d_p[i], d_f[i]) / ka
        else:
            k[i] = S[i]


@_jit
def event_times(r, branch, kappa, flag, kv, delta, S, P_t, k_s, d_p, d_f, secant, tau):  # type: ignore[no-untyped-def]
    """Each strut's parameter to its next event into ``tau``; returns ``(min τ, ztol)``.

    The bounds of ``StrutLaw.bounds`` on ``branch``, the reference elongation (the kink's
    ``kv`` where ``flag``, else ``delta``), the rest tolerance ``1e-10 max|r|`` and
    ``_event_times``; ``min τ`` is ``inf`` for no struts."""
    m = r.shape[0]
    rmax = 0.0
    for i in range(m):
        a = abs(r[i])
        if a != a:
            rmax = a
            break
        if a > rmax:
            rmax = a
    ztol = 1e-10 * rmax
    tmin = np.inf
    for i in range(m):
        b, ka, ri = branch[i], kappa[i], r[i]
        if b == _SOFTENING:
            lo, hi = ka, d_f[i]
        elif b == _UNLOADING:
            lo = 0.0 if secant else _d_pl(ka, S[i], P_t[i], k_s[i], d_p[i], d_f[i], secant)
            hi = ka
        elif b == _OPEN:
            lo = 0.0
            if ka >= d_f[i]:
                hi = np.inf
            else:
                hi = _d_pl(ka, S[i], P_t[i], k_s[i], d_p[i], d_f[i], secant)
        elif b == _CLOSED:
            lo, hi = -np.inf, 0.0
        elif b == _ELASTIC:
            lo, hi = -np.inf, ka
        else:
            lo, hi = -np.inf, np.inf
        ref = kv[i] if flag[i] else delta[i]
        t = ((hi if ri > 0.0 else lo) - ref) / ri
        if not (abs(ri) > ztol):
            t = np.inf
        t = _max(t, 0.0)
        tau[i] = t
        if t != t or tmin != tmin:
            tmin = np.nan
        elif t < tmin:
            tmin = t
    return tmin, ztol


@_jit
def history_force(delta, kappa, S, P_t, k_s, d_p, d_f, d_f_band, d_p_band, secant, kap, P):  # type: ignore[no-untyped-def]
    """The driver's history update (``_update_kappa``: κ ← max(κ, Δ) capped at Δ_f, snapped
    to Δ_f or Δ_p within their bands) into ``kap`` and the force ``P(Δ; κ)`` into ``P``."""
    for i in range(delta.shape[0]):
        d = delta[i]
        df, dp, Si = d_f[i], d_p[i], S[i]
        new = _min(_max(kappa[i], d), _max(df, kappa[i]))
        if new < df and new >= d_f_band[i]:
            new = df
        if new > dp and new <= d_p_band[i]:
            new = dp
        kap[i] = new
        env = _envelope(new, P_t[i], k_s[i], dp, df)
        elastic = Si * d
        if secant:
            below = (env / new if new > 0 else 0.0) * d
        else:
            below = _max(Si * (d - _d_pl(new, Si, P_t[i], k_s[i], dp, df, secant)), 0.0)
        on_env = env if d >= new else below
        P[i] = elastic if d <= 0.0 else (on_env if new > dp else elastic)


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
                _d_pl(ka, S[i], P_t[i], k_s[i], d_p[i], d_f[i], secant)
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
        ri, ka = r[i], kappa[i]
        if abs(ri) > ztol:
            rate_sign[i] = 1 if ri > 0 else (-1 if ri < 0 else 0)
        if not (ka > d_p[i]):
            states[i] = _S_ELASTIC
        elif ka >= d_f[i]:
            states[i] = _S_OPEN
        elif branch[i] == _SOFTENING:
            states[i] = _S_SOFTENING
        else:
            states[i] = _S_UNLOADING

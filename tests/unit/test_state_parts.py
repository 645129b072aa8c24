"""The driver's state in frozen parts (:mod:`partfrac.solvers.state`) and the drivers' flat
working record (:mod:`partfrac.solvers.working_state`).

* Flat → parts → flat gives every field back bit for bit (dtype, shape and bytes of every
  array, the value and type of every scalar), with and without a low-rank tangent saved.
* Every part, and the state, is frozen: assigning a field raises ``FrozenInstanceError``,
  the names of the flat state included.
* Every field name of the flat state is a read-only property of ``DriverState`` returning
  its part's value; the parts are small.
* A state handed out by a running driver keeps its step's arrays while the run goes on (the
  drivers assign new arrays instead of changing them in place), brittle releases included.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

import numpy as np
import pytest
from helpers import chain_law, chain_network, chain_problem, make_brittle, weaken

from partfrac.solvers import state as state_module
from partfrac.solvers.events import DriverState, EventDriver
from partfrac.solvers.records import History
from partfrac.solvers.snapshots import SnapshotKeeper
from partfrac.solvers.state import (
    Counts,
    Energy,
    FaceFactorsState,
    FaceTangentState,
    FastPathCounts,
    LowRankState,
    Mechanics,
    PeakAndStop,
    Records,
    StepControl,
    StepFactors,
)
from partfrac.solvers.working_state import WorkingState

PARTS = (Mechanics, PeakAndStop, Energy, Counts, StepControl, StepFactors, Records)
FLAT = [f.name for f in dataclasses.fields(WorkingState)]


def _filled(with_lowrank: bool = True) -> WorkingState:
    """A working record with a distinct, non-default value in every field."""
    rng = np.random.default_rng(7)
    hints = typing.get_type_hints(WorkingState)
    values: dict[str, Any] = {}
    for i, f in enumerate(dataclasses.fields(WorkingState)):
        hint = hints[f.name]
        if f.name == "history":
            values[f.name] = History(n_struts=5, gauges=())
        elif f.name == "snapshots":
            values[f.name] = SnapshotKeeper(4)
        elif typing.get_origin(hint) is np.ndarray or f.name == "s_ref":
            arr_hint = typing.get_args(hint)[0] if f.name == "s_ref" else hint
            dtype = np.dtype(typing.get_args(typing.get_args(arr_hint)[1])[0])
            ndim = 1 if f.default_factory is dataclasses.MISSING else f.default_factory().ndim
            shape = (5,) if ndim == 1 else (5, 3)
            values[f.name] = rng.integers(0, 120, size=shape).astype(dtype)
        elif hint is bool:
            values[f.name] = True
        elif hint is int:
            values[f.name] = 100 + i
        elif hint is float:
            values[f.name] = float(rng.standard_normal())
        else:
            values[f.name] = f"text {i}"
    if not with_lowrank:
        values["s_ref"] = None
        for name in FLAT:
            if name.startswith("tangent_"):
                default = next(f for f in dataclasses.fields(WorkingState) if f.name == name)
                values[name] = default.default_factory()  # type: ignore[misc]
    return WorkingState(**values)


def _same_flat(a: WorkingState, b: WorkingState) -> None:
    for name in FLAT:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, np.ndarray):
            assert isinstance(y, np.ndarray), name
            assert (x.dtype.str, x.shape, x.tobytes()) == (y.dtype.str, y.shape, y.tobytes()), name
        else:
            assert (
                type(x) is type(y) and x == y if name not in ("history", "snapshots") else (x is y)
            ), name


@pytest.mark.parametrize("with_lowrank", [True, False])
def test_flat_to_parts_to_flat_gives_every_field_back(with_lowrank: bool) -> None:
    flat = _filled(with_lowrank)
    frozen = flat.freeze()
    assert (frozen.lowrank is None) is not with_lowrank
    _same_flat(flat, WorkingState.of(frozen))
    _same_flat(flat, WorkingState.of(WorkingState.of(frozen).freeze()))


def test_the_low_rank_fields_without_their_reference_are_refused() -> None:
    flat = _filled(with_lowrank=False)
    flat.tangent_members = np.arange(3, dtype=np.int64)
    with pytest.raises(ValueError, match="s_ref"):
        flat.freeze()


def test_every_part_and_the_state_are_frozen() -> None:
    frozen = _filled().freeze()
    parts = [getattr(frozen, f.name) for f in dataclasses.fields(DriverState)]
    assert {type(p) for p in parts} == {
        *PARTS, LowRankState, FaceTangentState, FaceFactorsState, FastPathCounts,
    }  # fmt: skip
    for part in [frozen, *parts]:
        name = dataclasses.fields(part)[0].name
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(part, name, getattr(part, name))
    for name in ("u", "lam", "P_peak", "status", "tangent_members", "face_skip", "step_k"):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(frozen, name, getattr(frozen, name))


def test_every_flat_name_is_a_read_only_property_of_its_part() -> None:
    frozen = _filled().freeze()
    for name in FLAT:
        prop = getattr(DriverState, name)
        assert isinstance(prop, property) and prop.fset is None, name
        assert prop.__doc__, name
    assert frozen.u is frozen.mechanics.u and frozen.lam == frozen.mechanics.lam
    assert frozen.P_peak == frozen.peak.P_peak and frozen.status == frozen.peak.status
    assert frozen.W_jump == frozen.energy.W_jump and frozen.n_solves == frozen.counts.n_solves
    assert frozen.last_dq is frozen.steps.last_dq and frozen.history is frozen.records.history
    assert frozen.lowrank is not None and frozen.tangent_H is frozen.lowrank.H
    assert frozen.tangent_digest.tobytes() == frozen.lowrank.digest
    assert frozen.face_Y is frozen.face_tangent.Y and frozen.face_ap is frozen.face_factors.ap
    assert frozen.face_backoff == frozen.fast_path.face_backoff
    assert frozen.lowrank_state() is frozen.lowrank
    assert frozen.fast_path_counts() is frozen.fast_path
    # with no low-rank tangent saved, its flat fields read as the empty defaults
    bare = _filled(with_lowrank=False).freeze()
    assert bare.s_ref is None and bare.tangent_H.shape == (0, 0)
    assert bare.tangent_digest.dtype == np.uint8 and bare.tangent_digest.size == 0


def test_the_parts_are_small() -> None:
    for part in PARTS:
        assert len(dataclasses.fields(part)) <= 12, part.__name__
    assert len(dataclasses.fields(DriverState)) <= 12
    assert set(state_module.__all__) >= {"DriverState", *(p.__name__ for p in PARTS)}


def test_a_handed_out_state_keeps_its_arrays_while_the_run_goes_on() -> None:
    # 5 brittle struts in series: the weak one is released (κ = ∞, F_ext set) at fixed u
    net = chain_network(6)
    law = weaken(chain_law(net), 2, 0.9)
    for e in range(law.n_struts):
        law = make_brittle(law, e)
    taken: list[tuple[DriverState, dict[str, np.ndarray]]] = []

    def keep(st: DriverState) -> None:
        names = ("u", "kappa", "extra", "F_ext", "rate_sign", "states", "last_soft")
        taken.append((st, {n: getattr(st, n).copy() for n in names}))

    out = EventDriver(chain_problem(net, law)).run(on_step=keep)
    assert out.n_releases == 1 and len(taken) >= 2
    assert any(np.isinf(st.kappa).any() for st, _ in taken)
    assert any(np.any(st.extra > 0) for st, _ in taken)
    for st, arrays in taken:
        for name, a in arrays.items():
            assert getattr(st, name).tobytes() == a.tobytes(), name

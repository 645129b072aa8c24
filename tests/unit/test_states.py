"""Strut states (SPEC §6): the pure classification rule and the run's recorded states."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import partfrac
from partfrac.analysis.states import classify, snapshot_at, state_counts, states_at
from partfrac.results.history import StrutState

E, S, U, O = (int(s) for s in StrutState)


def _law(m: int, d_p: float = 1.0, d_f: float = 3.0) -> SimpleNamespace:
    return SimpleNamespace(d_p=np.full(m, d_p), d_f=np.full(m, d_f))


def test_single_cases() -> None:
    #             delta  kappa  rate  expected
    cases = [
        (0.5, 1.0, 1, E),  # virgin, below the peak
        (1.0, 1.0, 1, E),  # virgin, exactly at the peak: κ ≤ Δ_p
        (-0.5, 1.0, -1, E),  # virgin in compression
        (2.0, 2.0, 1, S),  # on the envelope, loading
        (2.0, 2.0, 0, S),  # on the envelope, at rest
        (2.0, 2.0, -1, U),  # at the envelope but moving off it
        (1.5, 2.0, -1, U),  # below the envelope
        (1.5, 2.0, 1, U),  # reloading below the envelope
        (-0.5, 2.0, -1, U),  # damaged, crack closed
        (3.0, 3.0, 1, O),  # fully open
        (0.2, 3.5, -1, O),  # fully open, unloaded
        (0.0, np.inf, 0, O),  # a released brittle strut
    ]
    d, k, r, want = (np.array(col) for col in zip(*cases, strict=True))
    got = classify(d, k, r, _law(d.size))
    assert got.tolist() == want.tolist()


def test_hand_built_history() -> None:
    """Two struts driven through elongation paths (mm); κ the running maximum from Δ_p."""
    paths = np.array(
        [
            [0.0, 0.5, 1.0, 1.5, 2.0, 1.8, 1.0, 2.0, 2.5, 3.0, 3.5, 2.0],
            [0.0, 0.4, 0.8, 0.6, 0.9, 1.2, 1.2, 0.0, -0.3, 1.2, 1.4, 1.4],
        ]
    ).T  # (steps, struts)
    law = _law(2)
    kappa = np.maximum.accumulate(np.maximum(paths, law.d_p), axis=0)
    rate = np.sign(np.diff(paths, axis=0, prepend=paths[:1]))
    got = np.stack([classify(paths[t], kappa[t], rate[t], law) for t in range(paths.shape[0])])
    want = np.array(
        [
            [E, E, E, S, S, U, U, S, S, O, O, O],
            [E, E, E, E, E, S, S, U, U, S, S, S],  # reloaded to κ: back on the envelope
        ]
    ).T
    assert got.tolist() == want.tolist()


def test_classify_errors() -> None:
    with pytest.raises(ValueError, match="kappa: expected shape"):
        classify(np.zeros(3), np.zeros(2), 1, _law(3))
    with pytest.raises(ValueError, match="atol"):
        classify(np.zeros(3), np.zeros(3), 1, _law(3), atol=-1.0)


@pytest.fixture(scope="module")
def run_1a():
    return partfrac.run(partfrac.direct_tension("1A", seed=0))


def test_counts_from_states_at_equal_history_columns(run_1a) -> None:
    h = run_1a.history
    counts = state_counts(h)
    table = counts.as_array()
    assert table.shape == (h.n_steps, 4)
    for step in range(h.n_steps):
        per_state = np.bincount(states_at(h, step), minlength=4)
        assert per_state.tolist() == table[step].tolist()
    assert (counts.softening + counts.unloading + counts.open).max() > 0
    assert table.sum(axis=1).tolist() == [run_1a.problem.network.n_struts] * h.n_steps
    assert states_at(h, -1).tolist() == states_at(h, h.n_steps - 1).tolist()


def test_classify_agrees_with_the_run(run_1a) -> None:
    """The run's recorded state equals the rule on the snapshot's (Δ, κ) and the sign of the
    step's elongation change, except possibly at a kink (Δ = κ to 1e-9 Δ_p), where the solver
    keeps the branch it arrived on."""
    snaps = run_1a.history.snapshots
    law = run_1a.problem.law
    assert [s.step for s in snaps] == list(range(len(snaps)))  # every step kept in 1A
    for a, b in zip(snaps[:-1], snaps[1:], strict=True):
        got = classify(b.delta, b.kappa, np.sign(b.delta - a.delta), law)
        differ = got != b.state
        at_kink = np.abs(b.delta - b.kappa) <= 1e-9 * law.d_p
        assert not np.any(differ & ~at_kink), b.step


def test_snapshot_at() -> None:
    r = partfrac.run(partfrac.direct_tension("2A", seed=0), snapshot_limit=4)
    h = r.history
    kept = [s.step for s in h.snapshots]
    assert snapshot_at(h, -1).step == h.n_steps - 1
    assert snapshot_at(h, r.peak_index).step == r.peak_index
    missing = next(s for s in range(h.n_steps) if s not in kept)
    with pytest.raises(ValueError, match="no field snapshot was kept"):
        snapshot_at(h, missing)
    with pytest.raises(ValueError, match="step: expected a step in"):
        states_at(h, h.n_steps)
    with pytest.raises(TypeError, match="step: expected an integer"):
        states_at(h, 1.5)  # type: ignore[arg-type]

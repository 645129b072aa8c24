"""Finite-step quasi-static driver: many strut changes per step (for large 3D networks).

The event driver (:mod:`partfrac.solvers.events`) is exact along the whole path but takes
one step per strut event, 10⁴–10⁵ of them for a 3D specimen, each with dense algebra over
every strut at a kink. This driver takes *finite* steps instead, as an implicit finite
element code does:

* **A step is a minimisation.** At a prescribed load-point displacement a backward-Euler
  step (``κ ← max(κ_n, Δ)``) has a potential, C¹ and piecewise quadratic in the free
  displacements; the step ends at its minimum (:mod:`partfrac.solvers.potential_step`):
  nonlinear conjugate gradients preconditioned by the open-crack stiffness of the iterate's
  pieces, kept live by CHOLMOD rank updates (:mod:`partfrac.solvers.live_factor`), every
  direction searched exactly over the struts' knots. The potential falls at every iteration,
  so however many struts change branch in a step nothing cycles. A step ends when the
  residual is below ``tuning.step_tol`` (relative), so each strut's force is the law's at its
  elongation and history to that tolerance.
* **What it does not see.** A strut that loads and unloads within one step, or a path that
  bends within it: the step ends are right, the path between them is a chord. External work
  is integrated by the trapezoidal rule over the chords, so the energy balance
  ``W − E − D`` is no longer round-off: it measures the discretisation error of the step
  size (it falls as the steps shrink; ``tests/verification/test_step_driver.py``).
* **Step size.** Up to the first strut's strength the response is linear: one step goes
  there. From then on each step's displacement is the last one's scaled so that the step
  dissipates about ``ΔD``: the fracture energy of the struts crossing the specimen's middle
  cross-section (``x = x_mid``) over ``steps_per_crack`` (or ``step_energy``), at most ×2 and
  at least ×¼ the last, at most ``max_step`` (default a tenth of the load-point displacement
  at the first strength; ``tuning.post_peak_step`` times it after the peak). A step that
  dissipates more than ``2 ΔD`` is halved; one of ``tuning.least_step · max_step`` that
  still does is a **jump**: where the path drops (or snaps back) the minimum at that
  displacement is taken, as in a displacement-controlled test, and the energy it releases
  is counted in ``jump_energy`` (``W = E + D + jump energy``). A snapback is therefore not
  followed: the exact driver follows it. A step whose minimisation does not converge in
  ``tuning.step_iterations`` iterations is halved, and after ``tuning.max_halvings`` the
  driver takes ``tuning.burst_events`` exact steps of the event driver from the same state
  (``DriverState.n_bursts`` counts them), then goes on.
* **Resuming.** The live factor's bits depend on its updates since its last fresh
  factorization; a checkpoint holds them, and a resumed run replays them: it goes on with
  the same bits.

Measured (BENCHMARKS.md, ``benchmarks/newton_updown_3d.py``): on 3D 1A and larger the steps
cost a fraction of the exact driver's events, within 1 % of its peak.

Struts whose own law snaps back (``ε_f ≤ ε_p``) have no finite-step treatment here: the
driver refuses laws with such struts (the event driver releases them exactly).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from partfrac.errors import PartfracError
from partfrac.loading.problem import Problem
from partfrac.material.law import Branch
from partfrac.solvers.driver_check import check_control, check_law
from partfrac.solvers.events import EventDriver
from partfrac.solvers.fused import wanted as fused_wanted
from partfrac.solvers.live_factor import LiveFactor, LiveFactorState
from partfrac.solvers.low_rank_tangent import LowRankTangent
from partfrac.solvers.options import SolverOptions
from partfrac.solvers.potential_step import minimise_step
from partfrac.solvers.state import DriverState, RunOutcome, stop_requested
from partfrac.solvers.step_law import StepLaw
from partfrac.solvers.step_tangent import StepTangent
from partfrac.solvers.strut_passes import StrutPasses
from partfrac.solvers.system import DriveSystem
from partfrac.solvers.working_state import WorkingState

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StepEnd:
    """Where a step ended: whether it converged, the unknowns ``q`` (mm) and
    control ``lam`` (mm), the history ``kappa`` (mm) and forces ``P`` (N) there, the relative
    residual, and the struts loading."""

    converged: bool
    q: FloatArray
    lam: float
    kappa: FloatArray
    P: FloatArray
    res: float
    loading: NDArray[np.bool_]


class StepStateError(PartfracError, ValueError):
    """A driver state the finite-step driver cannot continue."""


#: The end of a step that did not converge.
NOT_CONVERGED = StepEnd(
    False, np.zeros(0), 0.0, np.zeros(0), np.zeros(0), np.inf, np.zeros(0, dtype=bool)
)


class StepDriver:
    """Finite steps of prescribed dissipation (see the module doc).
    ``StepDriver(problem, options).run()``; the same outcome, history and checkpoints as
    :class:`~partfrac.solvers.events.EventDriver`.

    It is composed of the parts of the event driver it shares: the B operators
    (:attr:`system`), the per-strut passes (:attr:`passes`), and an event driver
    (:attr:`events`) over the same parts, whose records, stop rules, checkpoint state and
    bursts of exact events it uses (its tangent of the bursts made at the first burst)."""

    def __init__(self, problem: Problem, options: SolverOptions | None = None) -> None:
        options = SolverOptions(driver="steps") if options is None else options
        check_control("steps", options.control)
        check_law("steps", problem.law)
        self.problem = problem
        self.options = options
        #: the solution path's thresholds and switches (``SolverOptions.tuning``)
        self.tuning = options.tuning
        law = problem.law
        self.law = law
        compiled = fused_wanted(options.compiled, law.n_struts, self.tuning.fused_min_struts)
        self.passes = StrutPasses(law, compiled)
        self.system = DriveSystem(problem, compiled)
        self.solver = StepTangent(
            self.system.Bf, law.S, options.factorization, options.max_rank, self.tuning
        )
        #: the event driver of the bursts, over the same parts; its records read the
        #: counters of :attr:`solver` (shared with the bursts' tangent)
        self.events = EventDriver(
            problem,
            options,
            tangent=self.solver,  # type: ignore[arg-type]
            system=self.system,
            passes=self.passes,
        )
        self.recorder = self.events.recorder
        self.P_scale = law.strength_scale
        self._events_tangent: LowRankTangent | None = None
        #: the factor of the minimisations (the open-crack stiffness, kept live)
        method = (
            options.factorization if options.factorization in ("cholmod", "superlu") else "auto"
        )
        self.live = LiveFactor(
            self.system.Bf,
            law.S,
            method=method,
            max_rank=self.tuning.live_max_rank,
        )
        self._live_counted = (self.live.n_factorizations, self.live.n_solves)

    def run(
        self,
        *,
        resume: DriverState | None = None,
        on_step: Callable[[DriverState], None] | None = None,
        checkpoint: Callable[[DriverState], None] | None = None,
        checkpoint_every: int = 50,
    ) -> RunOutcome:
        """Run to the stop rule (see :meth:`EventDriver.run`). A resumed run holds the factor
        and the bursts' tangent the saved one held, so it takes the same solves."""
        if resume is not None:
            if resume.u_first > 0.0 and not resume.live_base.size:
                raise StepStateError(
                    "resume: the checkpoint was written by an earlier finite-step driver "
                    "(Newton steps, no live factor); this one minimises each step's "
                    "potential and cannot continue it: run again from the start"
                )
            if resume.live_base.size:
                self.live.restore(
                    LiveFactorState(
                        resume.live_base,
                        resume.live_struts,
                        resume.live_slopes,
                        resume.live_offsets,
                    )
                )
                self._live_counted = (self.live.n_factorizations, self.live.n_solves)
            if resume.step_k.size:
                self.solver.restore(resume.step_k)
            if resume.s_ref is not None:
                resume.lowrank_state().restore(
                    self._burst_tangent(), resume.n_factorizations, resume.n_solves
                )
        st = self.events.start(resume, restore_tangent=False)
        try:
            self._loop(st, on_step, checkpoint, checkpoint_every)
        finally:
            self.sync(st)
        return self.events.finish(st, checkpoint)

    def sync(self, st: WorkingState) -> None:
        """Save the counters and caches in ``st`` (the bursts' tangent in the fields of the
        event driver's, the factor's stiffnesses in ``step_k``)."""
        self.events.sync(st)
        k = self.solver.k_fac
        st.step_k = np.zeros(0) if k is None else k.copy()
        live = self.live.state()
        st.live_base, st.live_struts = live.base, live.struts
        st.live_slopes, st.live_offsets = live.slopes, live.offsets

    # ------------------------------------------------------------------ the law at a trial
    def _trial(
        self, delta: FloatArray, kappa_n: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
        """``(κ, P, k, loading)`` at elongations ``delta`` from the history ``kappa_n``:
        backward Euler, the consistent tangent, and the struts loading beyond their history
        (the only ones that dissipate)."""
        law = self.law
        kappa = self.passes.update_kappa(delta, kappa_n)
        P = law.force(delta, kappa)
        br = law.branch(delta, kappa, side=1)
        k = law.tangent(br, kappa)
        loading = (delta > kappa_n) & (delta > law.d_p) & (kappa_n < law.d_f)
        return kappa, P, k, loading

    # ------------------------------------------------------------------ one step
    def _elastic_rate(self) -> FloatArray:
        """The free displacements per unit load-point displacement of the elastic network
        (mm/mm): a solve with the live factor, which holds the elastic stiffness until the
        first strength, refined twice."""
        S, Bf, BfT = self.law.S, self.system.Bf, self.system.BfT
        rhs = -np.asarray(BfT @ (S * self.system.bc)).ravel()
        x = self.live.solve(rhs)
        for _ in range(2):  # refined against the stiffness without the factor's ghost
            x = x + self.live.solve(rhs - BfT @ (S * (Bf @ x)))
        self.solver.counters.n_solves += 3
        self._live_counted = (self.live.n_factorizations, self.live.n_solves)
        return x

    def _minimise(self, q0: FloatArray, lam: float, kappa_n: FloatArray) -> StepEnd:
        """The step to the load-point displacement ``lam`` (mm) from the history ``kappa_n``
        that minimises the step's potential (:mod:`partfrac.solvers.potential_step`), from
        the unknowns ``q0`` (mm); not converged where the minimisation is not."""
        law, sysm = self.law, self.system
        out = minimise_step(
            StepLaw(law, kappa_n),
            sysm.Bf,
            sysm.BfT,
            sysm.bc,
            q0,
            lam,
            self.live,
            tol=self.tuning.step_tol,
            max_iterations=self.tuning.step_iterations,
            force_scale=self.P_scale,
        )
        counters = self.solver.counters
        n_fac, n_sol = self._live_counted
        counters.n_factorizations += self.live.n_factorizations - n_fac
        counters.n_solves += self.live.n_solves - n_sol
        self._live_counted = (self.live.n_factorizations, self.live.n_solves)
        if not out.converged:
            return NOT_CONVERGED
        delta = sysm.Bf @ out.q + sysm.bc * lam
        kappa, P, _, loading = self._trial(delta, kappa_n)
        return StepEnd(True, out.q, lam, kappa, P, out.residual, loading)

    def _displacement_step(self, st: WorkingState, cap_full: float, nominal_D: float) -> float:
        """The load-point displacement (mm) of the next minimisation: the last step's scaled
        to dissipate about ``nominal_D`` (N·mm; at most ×2, at least ×¼), at most
        ``cap_full`` (mm; ``tuning.post_peak_step`` times it after the peak), times the step
        scale, at least :meth:`_least_step`."""
        cap = cap_full
        if st.load < 0.999 * st.P_peak:
            cap *= self.tuning.post_peak_step
        if st.last_dlam > 0.0 and st.last_dD > 0.0:
            dlam = st.last_dlam * float(np.clip(nominal_D / st.last_dD, 0.25, 2.0))
        elif st.last_dlam > 0.0:
            dlam = 2.0 * st.last_dlam
        else:
            dlam = cap
        dlam = max(min(dlam, cap) * st.step_scale, self._least_step(cap_full))
        if self.options.max_displacement is not None:
            dlam = min(dlam, max(self.options.max_displacement - st.lam, 0.0))
        return dlam

    def _least_step(self, cap_full: float) -> float:
        """The least load-point displacement of a minimisation's step, mm: where the path
        drops, a step that small that still dissipates too much is taken as a jump (without
        it the steps would shrink towards the drop without reaching it)."""
        return self.tuning.least_step * cap_full

    # ------------------------------------------------------------------ the loop
    def _default_step_energy(self) -> float:
        net = self.problem.network
        x = net.particles.centres[:, 0]
        i, j = net.pairs[:, 0], net.pairs[:, 1]
        mid = 0.5 * (float(x.min()) + float(x.max()))
        crossing = (x[i] - mid) * (x[j] - mid) < 0
        E_crack = float(self.law.fracture_energy[crossing].sum())
        if E_crack <= 0:  # no strut crosses the middle (a tiny network): ten struts' worth
            E_crack = float(self.law.fracture_energy.mean()) * 10.0
        return E_crack / self.options.steps_per_crack

    def _loop(  # noqa: C901 - one loop, kept in one place on purpose
        self,
        st: WorkingState,
        on_step: Callable[[DriverState], None] | None,
        checkpoint: Callable[[DriverState], None] | None,
        checkpoint_every: int,
        max_new_steps: int | None = None,
    ) -> None:
        law, opt = self.law, self.options
        first_step = st.history.n_steps
        hist = st.history
        st.status, st.message = "running", ""
        nominal_D = opt.step_energy if opt.step_energy is not None else self._default_step_energy()
        self.nominal_step_energy = nominal_D
        q = self.system.q_of(st.u, st.lam)
        last: tuple[FloatArray, float, float] | None = (  # the last step's increment
            (st.last_dq, st.last_dlam, st.last_dD) if st.last_dq.size == q.size else None
        )
        while True:
            if max_new_steps is not None and hist.n_steps - first_step >= max_new_steps:
                break
            if hist.n_steps > opt.max_steps:
                st.status, st.message = "max_steps", f"stopped after {opt.max_steps} steps"
                break
            kappa_n = st.kappa
            delta_n = self.system.B @ st.u
            D_n = float(law.dissipated_energy(kappa_n).sum())
            cap_full = opt.max_step if opt.max_step is not None else 0.1 * st.u_first
            if st.u_first == 0.0:
                # linear up to the first strength: one step there
                x_rate = self._elastic_rate()
                rate = self.system.bc + self.system.Bf @ x_rate
                with np.errstate(divide="ignore", invalid="ignore"):
                    lim = np.where(rate > 0, (law.d_p - delta_n) / rate, np.inf)
                lam_first = st.lam + float(lim.min())
                if not np.isfinite(lam_first):
                    st.status, st.message = "linear", "no strut is stretched: linear response"
                    break
                if opt.max_displacement is not None:
                    lam_first = min(lam_first, opt.max_displacement)
                mode, target = "u", lam_first
            else:
                mode = "p"
                target = st.lam + self._displacement_step(st, cap_full, nominal_D)
            out: StepEnd | None = None
            jumped = too_much = False
            if mode == "p":
                # the minimum of the step's potential at the next displacement, from the last
                # increment scaled to it (the predictor)
                q0 = q
                if last is not None and last[1] > 0.0:
                    q0 = q + ((target - st.lam) / last[1]) * last[0]
                end = self._minimise(q0, target, kappa_n)
                out = end if end.converged else None
                if out is not None:
                    dD = float(law.dissipated_energy(out.kappa).sum()) - D_n
                    if dD > 2.0 * nominal_D:
                        if target - st.lam > self._least_step(cap_full) * (1 + 1e-9):
                            out = None  # too much for one step: a smaller one
                            too_much = True
                        else:
                            # as much however small the step: the path drops (or snaps
                            # back) here; the minimum at this displacement is taken, a jump,
                            # its released energy counted
                            jumped = True
            else:  # the linear step to the first strength, exact
                q_lin = q + x_rate * (target - st.lam)
                delta_lin = self.system.Bf @ q_lin + self.system.bc * target
                kappa_lin, P_lin, _, loading_lin = self._trial(delta_lin, kappa_n)
                res_lin = float(np.linalg.norm(self.system.BfT @ P_lin)) / max(
                    abs(float(self.problem.load(self.system.B.T @ P_lin))), self.P_scale
                )
                out = StepEnd(True, q_lin, target, kappa_lin, P_lin, res_lin, loading_lin)
            if too_much:
                st.step_scale *= 0.5
                st.n_halvings += 1
                continue
            if out is None:
                st.step_scale *= 0.5
                st.n_halvings += 1
                if st.n_halvings > self.tuning.max_halvings:
                    # no finite step converges here (a kink with no consistent side, a
                    # snap): take the next few steps exactly, event by event
                    self._event_burst(st, on_step, checkpoint_every)
                    st.n_bursts += 1
                    if st.status != "running":
                        break
                    st.step_scale = min(1.0, st.step_scale * 2.0**self.tuning.max_halvings)
                    st.n_halvings = 0
                    q = self.system.q_of(st.u, st.lam)
                    last = None
                    st.last_dq = np.zeros(0)
                continue
            q_new, lam, kappa, P, res = out.q, out.lam, out.kappa, out.P, out.res
            loading = out.loading
            last = (q_new - q, lam - st.lam, float(law.dissipated_energy(kappa).sum()) - D_n)
            st.last_dq, st.last_dlam, st.last_dD = last
            u_new = self.system.full(q_new, lam)
            delta = self.system.B @ u_new
            stable = True  # a minimum of the potential is stable at fixed displacement
            if st.u_first == 0.0:
                st.u_first = lam
                # the struts that reached their strength start the next step loading
                loading = delta >= law.d_p * (1.0 - 1e-9)
            st.n_halvings = 0
            q = q_new
            load = float(self.problem.load(self.system.B.T @ P))
            dlam = lam - st.lam
            if dlam < 0 and not st.snapping:
                st.snapping, st.lam_max = True, st.lam
            if jumped:
                E_n = float(law.stored_energy(delta_n, kappa_n).sum())
                before = st.W - E_n - D_n
            st.W += 0.5 * (st.load + load) * dlam
            if jumped:
                # the energy released in the jump: what the step's balance lost
                E_new = float(law.stored_energy(delta, kappa, P).sum())
                D_new = float(law.dissipated_energy(kappa).sum())
                st.W_jump += (st.W - E_new - D_new) - before
                st.n_jumps += 1
            if not st.snapping:
                st.W_dc += 0.5 * (st.load + load) * dlam
            if st.snapping and lam >= st.lam_max:
                st.snapping = False
            branch = np.where(loading, Branch.SOFTENING, Branch.UNLOADING).astype(np.int8)
            new_states = self.passes.classify(kappa, branch)
            changed = np.flatnonzero(new_states != st.states)
            n_ev = int(np.count_nonzero(law.branch(delta, kappa) != law.branch(delta_n, kappa_n)))
            st.u, st.lam, st.kappa, st.load, st.states = u_new, lam, kappa, load, new_states
            st.prev_active = loading
            step = self.recorder.record(st, delta, load, res, n_ev, stable)
            hist.add_state_changes(step, changed, new_states[changed])
            if load > st.P_peak:
                st.P_peak, st.u_peak, st.step_peak = load, st.lam, step
                st.snapshots.set_peak(self.recorder.snapshot(st, step, delta, P))
            st.snapshots.offer(
                step, lambda s=step, d=delta, f=P: self.recorder.snapshot(st, s, d, f)
            )
            if st.step_scale < 1.0:
                st.step_scale = min(1.0, 1.5 * st.step_scale)
            if on_step is not None:
                on_step(st.freeze())
            if self.events.stopped(st, step, load, kappa, True):
                break
            if checkpoint is not None and (
                step % max(int(checkpoint_every), 1) == 0 or stop_requested(checkpoint)
            ):
                self.sync(st)
                checkpoint(st.freeze())

    def _event_burst(
        self, st: WorkingState, on_step: Callable[[DriverState], None] | None, every: int
    ) -> None:
        """``tuning.burst_events`` steps of the exact event driver from the current state."""
        self._burst_tangent()
        self.events.loop(st, on_step, None, every, max_new_steps=self.tuning.burst_events)

    def _burst_tangent(self) -> LowRankTangent:
        """The event driver's tangent of the bursts (made at the first one)."""
        if self._events_tangent is None:
            lr = LowRankTangent(
                self.system.Bf,
                self.law.S,
                max_rank=self.options.max_rank,
                method=self.options.factorization,
                tuning=self.tuning,
            )
            self.solver.counters.n_factorizations += lr.counters.n_factorizations
            lr.counters = self.solver.counters  # one count for the whole run
            self._events_tangent = lr
            self.events.use_tangent(lr)
        return self._events_tangent

"""3D direct tension at scale, and a count-matched run against Yade's CPM.

For each 3D paper specimen (``partfrac.specimens.tension.direct_tension(name, dim=3)``: prisms
d × d × L, the 2D area fractions times 0.85 as volume fractions) it prints one row: particles
placed and active, struts, free DOF, steps, status, peak load, the last load over the peak,
the time to pack and build, the solver's wall and CPU time, and the peak memory (the maximum
resident set of a fresh subprocess that runs only that specimen, ``resource.getrusage``).

With ``--yade N`` it packs N spheres of the same gradation (a box with the 1A proportions
scaled to hold N), runs partfrac on them to 20 % of the peak after the peak, writes the same
spheres to a CSV file and a Yade script, runs ``yade -j1 -n -x script.py`` (CPM, struts where
d < 1.65 (r_i + r_j) as in partfrac, rigid grips of width β r_max at both ends, strain rate
0.05 /s, stop at 20 % of the peak after the peak), and prints both wall times and their ratio.
Where ``yade`` is not installed the comparison is skipped with a message.

``--side-by-side`` runs them at the same time instead, each on its own core: Yade once, and
partfrac again and again on the same spheres for as long as Yade runs. The speed of this
machine drifts by up to 2× within an hour (BENCHMARKS.md), so two runs one after
the other can see different machines; side by side both see the same one. It prints every
partfrac run that ended while Yade was still running, and the ratios of Yade's wall time to
the slowest of them (the claim) and to their median.

The model and the loading differ (CPM: explicit dynamics with damping, links with shear and
one softening strain; partfrac: quasi-static, exact, axial struts whose softening is
regularised by G_f); only the particle count, the packing and the stopping rule are matched.
Yade's time steps are printed beside our load steps.

``--drivers events steps`` runs each size with both drivers (the exact event driver first: the
column ``wall_over_first`` is each run's wall time over the event driver's in the same
invocation; compare it with the statuses and ``last / peak``: a run that stopped earlier
is not faster).

Run (small by default: 3D 1A only)::

    OPENBLAS_NUM_THREADS=1 python benchmarks/tension_3d.py
    OPENBLAS_NUM_THREADS=1 python benchmarks/tension_3d.py --sizes 1A 2A 3A --max-wall 1500
    OPENBLAS_NUM_THREADS=1 python benchmarks/tension_3d.py --sizes --yade 8000
    OPENBLAS_NUM_THREADS=1 python benchmarks/tension_3d.py --sizes --yade 8000 --side-by-side

Before any timed run a small prism fills numba's cache of the compiled passes (untimed).

``--max-wall S`` stops a run after S seconds of solver wall time (status ``wall_limit``; the
row then shows how far it got).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve()

YADE_SCRIPT = r"""
# Written by partfrac's benchmarks/tension_3d.py: CPM direct tension on given spheres.
import json, sys, time
from yade import plot
csv_path, out_path, grip, stop_fraction, rate, max_wall = (
    sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5]),
    float(sys.argv[6]))
rows = [l.split(",") for l in open(csv_path).read().split("\n")[1:] if l.strip()]
mat = O.materials.append(CpmMat(young=24e9, poisson=.2, sigmaT=3.5e6,
                                frictionAngle=atan(.8), epsCrackOnset=1e-4,
                                relDuctility=30, density=4800))
for x, y, z, r in rows:  # mm -> m
    O.bodies.append(sphere((1e-3 * float(x), 1e-3 * float(y), 1e-3 * float(z)),
                           1e-3 * float(r), material=mat))
xs = [b.state.pos[0] for b in O.bodies]
L = float(sys.argv[7]) * 1e-3
d = float(sys.argv[8]) * 1e-3
negIds = [b.id for b in O.bodies if b.state.pos[0] <= grip * 1e-3]
posIds = [b.id for b in O.bodies if b.state.pos[0] >= L - grip * 1e-3]
O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(aabbEnlargeFactor=1.65, label="is2aabb")]),
    InteractionLoop([Ig2_Sphere_Sphere_ScGeom(interactionDetectionFactor=1.65, label="ss2sc")],
                    [Ip2_CpmMat_CpmMat_CpmPhys()], [Law2_ScGeom_CpmPhys_Cpm()]),
    NewtonIntegrator(damping=.4),
    CpmStateUpdater(realPeriod=1),
    UniaxialStrainer(strainRate=rate, axis=0, asymmetry=0, posIds=posIds, negIds=negIds,
                     crossSectionArea=d * d, blockDisplacements=False, blockRotations=False,
                     setSpeeds=True, label="strainer"),
    PyRunner(iterPeriod=50, command="check()"),
]
O.dt = .8 * PWaveTimeStep()
state = {"peak": 0.0, "status": "running", "t0": time.time(), "links": 0}

def check():
    s = strainer.avgStress
    if s > state["peak"]:
        state["peak"] = s
    elif state["peak"] > 0 and s < stop_fraction * state["peak"] and strainer.strain > 0:
        state["status"] = "completed"
        O.pause()
    if time.time() - state["t0"] > max_wall:
        state["status"] = "wall_limit"
        O.pause()
    state["last"] = s

O.step()  # the enlarged factors create the cohesive links
state["links"] = sum(1 for i in O.interactions if i.isReal)
ss2sc.interactionDetectionFactor = 1.0
is2aabb.aabbEnlargeFactor = 1.0
t0 = time.time()
state["t0"] = t0
O.run()
O.wait()
wall = time.time() - t0
json.dump({"n_spheres": len(O.bodies), "n_links": state["links"], "steps": O.iter,
           "dt": O.dt, "wall_s": wall, "peak_stress_Pa": state["peak"],
           "last_over_peak": state.get("last", 0.0) / state["peak"] if state["peak"] else None,
           "status": state["status"], "strain": strainer.strain}, open(out_path, "w"))
print("yade done", wall, O.iter, state["status"])
"""


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class _WallLimit(Exception):
    pass


def run_one(
    name: str | None,
    seed: int,
    max_wall: float | None,
    csv: str | None,
    stop: float,
    box: list[float] | None = None,
    driver: str = "events",
) -> dict:
    """Pack/build one 3D specimen and run it; returns the row (in this process)."""
    import numpy as np

    import partfrac
    from partfrac.geometry import Box
    from partfrac.io.particles_csv import read_particles_csv
    from partfrac.specimens.tension import direct_tension

    t = time.perf_counter()
    if csv is None:
        spec = direct_tension(name, dim=3, seed=seed)
    else:
        spec = direct_tension(
            particles=read_particles_csv(csv, Box(np.array(box)))
            if box
            else read_particles_csv(csv),
            dim=3,
        )
    t_build = time.perf_counter() - t
    prob = spec.problem
    row: dict = {
        "specimen": name or Path(csv or "").name,
        "driver": driver,
        "particles": spec.particles.n_particles,
        "active": prob.network.n_nodes,
        "struts": prob.network.n_struts,
        "dof": int(prob.free.size),
        "build_s": t_build,
    }
    t0 = time.perf_counter()
    c0 = time.process_time()
    last: dict = {}

    def on_step(st) -> None:  # noqa: ANN001 - the driver's state
        last["steps"], last["P"], last["peak"] = st.history.n_steps, st.load, st.P_peak
        if max_wall is not None and time.perf_counter() - t0 > max_wall:
            raise _WallLimit

    try:
        res = partfrac.run(spec, stop_fraction=stop, on_step=on_step, driver=driver)
        row.update(
            steps=res.history.n_steps,
            status=res.status,
            peak_N=res.peak_load,
            last_over_peak=float(res.history.column("P")[-1] / res.peak_load),
            n_factorizations=int(res.history.column("n_factorizations")[-1]),
            n_solves=int(res.history.column("n_solves")[-1]),
        )
    except _WallLimit:
        row.update(
            steps=last["steps"],
            status="wall_limit",
            peak_N=last["peak"],
            last_over_peak=float(last["P"] / last["peak"]) if last["peak"] else float("nan"),
        )
    row["wall_s"] = time.perf_counter() - t0
    row["cpu_s"] = time.process_time() - c0
    row["peak_rss_mb"] = _rss_mb()
    from partfrac.solvers.linear import cholmod_blas

    row["blas"] = cholmod_blas().kind  # CHOLMOD's (1.4× slower on the reference one)
    return row


def _subprocess_row(args: list[str]) -> dict:
    out = subprocess.run(
        [sys.executable, str(HERE), "--one", *args], capture_output=True, text=True, check=False
    )
    for line in out.stdout.splitlines()[::-1]:
        if line.startswith("{"):
            return json.loads(line)
    raise RuntimeError(f"benchmark subprocess failed:\n{out.stdout}\n{out.stderr}")


def _table(rows: list[dict]) -> None:
    cols = [
        ("specimen", "{}"),
        ("driver", "{}"),
        ("particles", "{}"),
        ("active", "{}"),
        ("struts", "{}"),
        ("dof", "{}"),
        ("steps", "{}"),
        ("status", "{}"),
        ("peak_N", "{:.4g}"),
        ("last_over_peak", "{:.3f}"),
        ("build_s", "{:.1f}"),
        ("wall_s", "{:.1f}"),
        ("cpu_s", "{:.1f}"),
        ("peak_rss_mb", "{:.0f}"),
        ("blas", "{}"),
        ("wall_over_first", "{:.2f}"),
    ]
    print("| " + " | ".join(c for c, _ in cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        print("| " + " | ".join(f.format(r[c]) if c in r else "" for c, f in cols) + " |")


def _yade_row(out: Path, proc_s: float) -> dict:
    y = json.loads(out.read_text())
    print(
        f"Yade CPM: {y['n_spheres']} spheres, {y['n_links']} links, {y['steps']} time steps "
        f"(dt {y['dt']:.3g} s), status {y['status']}, last/peak {y['last_over_peak']:.3f}, "
        f"wall {y['wall_s']:.1f} s (process {proc_s:.1f} s)"
    )
    return y


def _side_by_side(cmd: list[str], work: Path, out: Path, ours_args: list[str]) -> None:
    """Yade in the background; partfrac's run repeated in the foreground until Yade ends."""
    t = time.perf_counter()
    rows: list[dict] = []  # the runs that ended while Yade still ran
    with (work / "yade.log").open("w") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=work)
        while True:
            row = _subprocess_row(ours_args)
            late = proc.poll() is not None  # Yade ended during this run: not counted
            print(
                f"partfrac run {len(rows) + 1}: {row['steps']} steps, {row['status']}, "
                f"wall {row['wall_s']:.1f} s"
                + (" (Yade had ended: not counted)" if late else " (beside Yade)"),
                flush=True,
            )
            if late:
                break
            rows.append(row)
        proc.wait()
    total = time.perf_counter() - t
    if not out.exists():
        print(f"yade failed ({proc.returncode}): see {work / 'yade.log'}")
        return
    y = _yade_row(out, total)
    if not rows:
        print(
            "no partfrac run ended while Yade ran: Yade / partfrac wall time < 1 "
            f"(Yade {y['wall_s']:.1f} s, partfrac {row['wall_s']:.1f} s)"
        )
        return
    walls = sorted(r["wall_s"] for r in rows)
    done = all(r["status"] == "completed" for r in rows) and y["status"] == "completed"
    print(
        f"partfrac beside Yade: {len(rows)} runs of {rows[0]['steps']} load steps, wall "
        f"min {walls[0]:.1f} / median {float(statistics.median(walls)):.1f} / "
        f"max {walls[-1]:.1f} s"
    )
    print(
        f"Yade / partfrac wall time, side by side: {y['wall_s'] / walls[-1]:.2f} against the "
        f"slowest run, {y['wall_s'] / float(statistics.median(walls)):.2f} against the median"
        + ("" if done else " (not all completed)")
    )


def yade_comparison(
    n: int, seed: int, max_wall: float, work: Path, side_by_side: bool = False
) -> None:
    import numpy as np

    from partfrac.geometry import Box, Gradation, pack_random
    from partfrac.geometry.gradation import PAPER_3D_FRACTION_SCALE, paper_area_fractions
    from partfrac.io.particles_csv import write_particles_csv

    fractions = PAPER_3D_FRACTION_SCALE * paper_area_fractions("1A")
    diameters = np.array([12.0, 8.0, 5.0, 3.0, 1.0])
    box1 = Box(np.array([96.0, 36.0, 36.0]))
    n1 = Gradation.from_fractions(diameters, fractions, box1).n_particles
    scale = (n / n1) ** (1.0 / 3.0)
    box = Box(box1.lengths * scale)
    particles = pack_random(box, Gradation.from_fractions(diameters, fractions, box), seed)
    csv = work / f"spheres_{particles.n_particles}.csv"
    write_particles_csv(csv, particles)
    L, d = float(box.lengths[0]), float(box.lengths[1])
    print(
        f"count-matched packing: {particles.n_particles} spheres in "
        f"{L:.1f} × {d:.1f} × {d:.1f} mm ({csv})"
    )
    lengths = [str(v) for v in box.lengths]
    ours_args = ["--csv", str(csv), "--box", *lengths, "--stop", "0.2", "--max-wall", str(max_wall)]
    yade = shutil.which("yade")
    script = work / "cpm_tension.py"
    script.write_text(YADE_SCRIPT)
    out = work / "yade.json"
    out.unlink(missing_ok=True)
    grip = 1.65 * 6.0
    cmd = [str(yade), "-j1", "-n", "-x", str(script), str(csv), str(out), str(grip), "0.2"]
    cmd += ["0.05", str(max_wall), str(L), str(d)]
    if side_by_side and yade is not None:
        _side_by_side(cmd, work, out, ours_args)
        return
    ours = _subprocess_row(ours_args)
    print(json.dumps(ours), flush=True)  # the row as measured, whatever the table does
    _table([ours])
    if yade is None:
        print("yade is not installed (Debian: apt-get install yade): Yade comparison skipped")
        return
    t = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False, cwd=work)
    total = time.perf_counter() - t
    if not out.exists():
        print(f"yade failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
        return
    y = _yade_row(out, total)
    ratio = y["wall_s"] / ours["wall_s"]
    print(
        f"partfrac {ours['steps']} load steps, {ours['wall_s']:.1f} s ({ours['status']}); "
        f"Yade / partfrac wall time = {ratio:.2f}"
        + (
            ""
            if y["status"] == "completed" and ours["status"] == "completed"
            else " (not both completed)"
        )
    )


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sizes", nargs="*", default=["1A"], help="3D paper specimens (1A 2A 3A)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-wall", type=float, default=None, help="stop a run after S s")
    ap.add_argument("--yade", type=int, default=None, metavar="N", help="count-matched run")
    ap.add_argument("--work", default=None, help="folder for the Yade files (default: temp)")
    ap.add_argument(
        "--side-by-side",
        action="store_true",
        help="with --yade: run Yade and partfrac at the same time (partfrac repeated)",
    )
    ap.add_argument(
        "--drivers",
        nargs="+",
        default=["events"],
        choices=["events", "steps"],
        help="drivers to run on each size (the first is the baseline of the ratio column)",
    )
    ap.add_argument("--driver", default="events", help=argparse.SUPPRESS)
    ap.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--name", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--csv", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--stop", type=float, default=0.1, help=argparse.SUPPRESS)
    ap.add_argument("--box", type=float, nargs=3, default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(run_one(a.name, a.seed, a.max_wall, a.csv, a.stop, a.box, a.driver)))
        return
    print(f"# machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    # numba's cache of the compiled passes filled before any timed run (else the first run of
    # a fresh checkout compiles them inside its time: ≈ 4 s, the slowest of the side-by-side
    # runs against Yade)
    from side_by_side import warm  # a sibling script

    warm()
    rows = []
    for name in a.sizes:
        extra = [] if a.max_wall is None else ["--max-wall", str(a.max_wall)]
        base = None
        for drv in a.drivers:
            row = _subprocess_row(["--name", name, "--seed", str(a.seed), "--driver", drv, *extra])
            base = row if base is None else base
            row["wall_over_first"] = row["wall_s"] / base["wall_s"]
            rows.append(row)
    if rows:
        _table(rows)
    if a.yade is not None:
        work = Path(a.work) if a.work else Path(tempfile.mkdtemp(prefix="partfrac_yade_"))
        work.mkdir(parents=True, exist_ok=True)
        yade_comparison(a.yade, a.seed, a.max_wall or 1.0e9, work, a.side_by_side)


if __name__ == "__main__":
    main()

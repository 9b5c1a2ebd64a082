"""Command-line throughput, memory, start-up and single-call benchmark: prints one JSON object.

    python benchmarks/cli.py [--lines 1000000] [--ik-lines 100000] [--repeat 3]

Keys: ``fk_jsonl_lines_per_s`` (``bioloidctl fk --input - --frames r_foot --format jsonl`` on
``--lines`` random in-limit poses, stdin from a file, stdout to /dev/null, the whole process
timed), ``fk_jsonl_peak_rss_mb`` (its peak resident memory), ``ik_jsonl_lines_per_s``
(``bioloidctl ik --chain r_leg --input - --format jsonl`` on ``--ik-lines`` fk records),
``startup_s`` and ``numpy_import_s`` (best of ``--repeat``: ``bioloidctl fk --pose init`` and
``python -c "import numpy"``, measured in the same run) and ``startup_ratio_vs_numpy``,
``help_ratio_vs_numpy`` (``bioloidctl --help``), ``single_leg_fk_us`` (``leg_pose`` of one leg,
one pose), ``single_fk_frames_us`` (``kinematics.fk`` of two named frames, one pose),
``single_ik_us`` (``leg_ik`` of one target), and when ``pin`` is installed ``pinocchio_fk_us``
(``forwardKinematics`` + placement of the foot, one call) and ``single_speedup_vs_pinocchio``.
Targets (issue #16): ≥ 200 000 lines/s for fk, ≥ 100 000 for ik, ≤ 300 MB at 10⁶ lines,
start-up ≤ 1.5× numpy, ≤ 5 µs a leg pose, ≤ 30 µs an IK target.

The commands run as a user runs them: with their default worker processes for a long batch
(``jobs``: ``$BIOLOIDCTL_JOBS`` or the CPUs, at most 4) and with the package's bytecode compiled
(``compileall`` first, as ``pip install`` does; without it every start recompiles the sources).
``fk_jsonl_lines_per_s_one_process`` and ``ik_jsonl_lines_per_s_one_process`` are the same runs
with ``BIOLOIDCTL_JOBS=1``; ``ik_all_jsonl_lines_per_s`` is ``ik … --all``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import numpy as np  # noqa: E402

from bioloidctl import kinematics, model  # noqa: E402
from bioloidctl.kinematics.ik import leg_ik  # noqa: E402
from bioloidctl.kinematics.legs import LEG_IDS, leg_pose  # noqa: E402

EXE = [sys.executable, "-m", "bioloidctl"]


def _poses(robot, n: int, path: Path) -> None:
    lim = robot.limits_deg()
    rng = np.random.default_rng(1)
    ids = [str(i) for i in robot.motor_ids]
    with path.open("w") as fh:
        for a in range(0, n, 100_000):
            q = rng.uniform(lim[:, 0], lim[:, 1], size=(min(100_000, n - a), len(ids))).round(4)
            fh.write("".join(json.dumps({"angles_deg": dict(zip(ids, row))}) + "\n" for row in q.tolist()))


TIME = "/usr/bin/time" if os.path.exists("/usr/bin/time") else None


def _run(
    args: list[str], stdin: Path | None, stdout=subprocess.DEVNULL, jobs: int | None = None
) -> tuple[float, float]:
    """Wall seconds and the command's peak RSS (MB, its largest process). The RSS comes from GNU
    time when present: a child's own ``ru_maxrss`` would count the benchmark's memory it was
    forked with."""
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    env.pop("BIOLOIDCTL_JOBS", None)
    if jobs is not None:
        env["BIOLOIDCTL_JOBS"] = str(jobs)
    with tempfile.NamedTemporaryFile("r") as rep:
        cmd = [TIME, "-q", "-f", "%M", "-o", rep.name, *args] if TIME else args
        t = time.perf_counter()
        with stdin.open("rb") if stdin else open(os.devnull, "rb") as fin:
            p = subprocess.Popen(cmd, stdin=fin, stdout=stdout, stderr=subprocess.DEVNULL, env=env)
            _, status, ru = os.wait4(p.pid, 0)
        dt = time.perf_counter() - t
        if os.waitstatus_to_exitcode(status) not in (0, 1):
            raise SystemExit(f"{' '.join(args)} failed")
        text = rep.read().strip().splitlines()
    kb = float(text[-1]) if TIME and text and text[-1].strip().isdigit() else ru.ru_maxrss
    return dt, kb / 1024.0


def _best(fn, repeat: int) -> float:
    return min(fn() for _ in range(repeat))


def _per_call_us(fn, n: int = 20000) -> float:
    fn()
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lines", type=int, default=1_000_000)
    ap.add_argument("--ik-lines", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    robot = model.builtin()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(ROOT / "src" / "bioloidctl")], env=env, check=False)
    from bioloidctl.records.stream import jobs_default

    out: dict = {"benchmark": "cli", "lines": a.lines, "ik_lines": a.ik_lines, "jobs": jobs_default()}
    with tempfile.TemporaryDirectory() as d:
        poses = Path(d) / "poses.jsonl"
        _poses(robot, a.lines, poses)
        dt, rss = _run(EXE + ["fk", "--input", "-", "--frames", "r_foot", "--format", "jsonl"], poses)
        out["fk_jsonl_lines_per_s"] = a.lines / dt
        out["fk_jsonl_s"] = dt
        out["fk_jsonl_peak_rss_mb"] = rss
        dt1, _ = _run(EXE + ["fk", "--input", "-", "--frames", "r_foot", "--format", "jsonl"], poses, jobs=1)
        out["fk_jsonl_lines_per_s_one_process"] = a.lines / dt1
        small = Path(d) / "small.jsonl"
        with poses.open() as fin, small.open("w") as fo:
            for _ in range(a.ik_lines):
                fo.write(fin.readline())
        fkout = Path(d) / "fk.jsonl"
        with fkout.open("wb") as fo:
            _run(EXE + ["fk", "--input", "-", "--frames", "r_foot", "--format", "jsonl"], small, stdout=fo)
        dt, rss_ik = _run(EXE + ["ik", "--chain", "r_leg", "--input", "-", "--format", "jsonl"], fkout)
        out["ik_jsonl_lines_per_s"] = a.ik_lines / dt
        out["ik_jsonl_peak_rss_mb"] = rss_ik
        dt1, _ = _run(EXE + ["ik", "--chain", "r_leg", "--input", "-", "--format", "jsonl"], fkout, jobs=1)
        out["ik_jsonl_lines_per_s_one_process"] = a.ik_lines / dt1
        dta, _ = _run(EXE + ["ik", "--chain", "r_leg", "--input", "-", "--format", "jsonl", "--all"], fkout)
        out["ik_all_jsonl_lines_per_s"] = a.ik_lines / dta
    numpy_s = _best(lambda: _run([sys.executable, "-c", "import numpy"], None)[0], a.repeat)
    start = _best(lambda: _run(EXE + ["fk", "--pose", "init", "--format", "json"], None)[0], a.repeat)
    helps = _best(lambda: _run(EXE + ["--help"], None)[0], a.repeat)
    out.update(
        numpy_import_s=numpy_s,
        startup_s=start,
        startup_ratio_vs_numpy=start / numpy_s,
        help_s=helps,
        help_ratio_vs_numpy=helps / numpy_s,
    )
    q0 = np.radians(np.array([robot.motor_ids.index(i) for i in LEG_IDS["r"]], dtype=float) * 0 + 5.0)
    out["single_leg_fk_us"] = _per_call_us(lambda: leg_pose(q0, "r"))
    qd = np.full(len(robot.motor_ids), 5.0)
    out["single_fk_frames_us"] = _per_call_us(lambda: kinematics.fk(robot, qd, ["r_foot", "l_foot"]), 2000)
    T = leg_pose(q0, "r")
    out["single_ik_us"] = _per_call_us(lambda: leg_ik(T, "r"), 5000)
    try:
        import pinocchio as pin

        from bioloidctl.scene import urdf

        with tempfile.TemporaryDirectory() as d:
            p = Path(d) / "robot.urdf"
            urdf.write(robot, kinematics.tree_of(robot), p)
            pm = pin.buildModelFromUrdf(str(p))
        data = pm.createData()
        fid = pm.getFrameId("r_foot")
        x = pin.neutral(pm)

        def pin_fk() -> None:
            pin.forwardKinematics(pm, data, x)
            pin.updateFramePlacement(pm, data, fid)

        out["pinocchio_fk_us"] = _per_call_us(pin_fk)
        out["single_speedup_vs_pinocchio"] = out["pinocchio_fk_us"] / out["single_leg_fk_us"]
    except ImportError:
        out["pinocchio_fk_us"] = None
        out["single_speedup_vs_pinocchio"] = "not installed (pip install pin)"
    out.update(
        targets={
            "fk_jsonl_lines_per_s": ">= 200000",
            "ik_jsonl_lines_per_s": ">= 100000",
            "fk_jsonl_peak_rss_mb": "<= 300 at 1e6 lines",
            "startup_ratio_vs_numpy": "<= 1.5",
            "single_leg_fk_us": "<= 5",
            "single_ik_us": "<= 30",
        },
        python=platform.python_version(),
        machine=platform.machine(),
        peak_rss_self_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    )
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()

"""The start-up fast path and the whole-chunk decoders give exactly the bytes of the general
paths (``BIOLOIDCTL_NO_FAST=1`` turns them off)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from bioloidctl.records.plain import clean
from bioloidctl.records.stream import tidy


def run(args: list[str], stdin: bytes | None = None, fast: bool = True) -> subprocess.CompletedProcess:
    env = dict(os.environ, COLUMNS="120")
    env.pop("BIOLOIDCTL_NO_FAST", None)
    if not fast:
        env["BIOLOIDCTL_NO_FAST"] = "1"
    return subprocess.run([sys.executable, "-m", "bioloidctl", *args], input=stdin, capture_output=True, env=env)


@pytest.mark.parametrize(
    "args",
    [
        ["fk", "--pose", "init"],
        ["fk", "--pose", "init", "--format", "json"],
        ["fk", "--pose", "zero", "--format", "csv"],
        ["fk", "--angles", "13=-60,1=30", "--frames", "r_foot,l_hand", "--format", "jsonl"],
        ["fk", "--positions", "13=300", "--frames", "pelvis", "--relative-to", "r_foot", "--format", "csv"],
        ["fk", "--angles", "13=-170"],  # beyond the limit: a warning
        ["fk", "--angles", "13=-170", "--strict"],  # … or an error
        ["fk", "--pose", "init", "--frames", "nope"],
        ["fk", "--pose", "bogus"],
        ["fk", "--angles", "1=x"],
        ["fk", "--model", "examples/rbt/premium_humanoid_a.rbt", "--pose=init", "--format=json"],
        ["fk", "--model", "no/such.rbt", "--pose", "init"],
        ["--version"],
    ],
)
def test_the_fast_path_is_the_general_path(args):
    a, b = run(args), run(args, fast=False)
    assert (a.returncode, a.stdout, a.stderr) == (b.returncode, b.stdout, b.stderr)


def test_the_root_help_lists_exactly_the_app_commands():
    from bioloidctl.cli.app import app
    from bioloidctl.cli.fast import COMMANDS

    registered = [c.name for c in app.registered_commands] + [g.name for g in app.registered_groups]
    assert sorted(registered) == sorted(n for n, _ in COMMANDS)
    r = run(["--help"])
    assert r.returncode == 0
    for n, h in COMMANDS:
        assert f"  {n}" in r.stdout.decode() and h in r.stdout.decode()
    slow = run(["--help"], fast=False).stdout.decode()
    for n, _h in COMMANDS:
        assert n in slow


def _poses(robot, n: int, seed: int = 3) -> bytes:
    rng = np.random.default_rng(seed)
    lim = robot.limits_deg()
    q = rng.uniform(lim[:, 0], lim[:, 1], (n, len(robot.motor_ids)))
    q[::7] = np.round(q[::7], 3)
    q[5, 3] = -0.0
    ids = [str(m) for m in robot.motor_ids]
    return b"".join(json.dumps({"angles_deg": dict(zip(ids, row.tolist()))}).encode() + b"\n" for row in q)


def test_fk_and_ik_whole_chunks_are_line_by_line(robot):
    poses = _poses(robot, 9000)  # more than one chunk of 8192
    fa = run(["fk", "--input", "-", "--frames", "r_foot", "--format", "jsonl"], poses)
    fb = run(["fk", "--input", "-", "--frames", "r_foot", "--format", "jsonl"], poses, fast=False)
    assert fa.returncode == 0 and fa.stdout == fb.stdout
    f2 = run(["fk", "--input", "-", "--frames", "r_foot,l_hand,pelvis", "--format", "jsonl"], poses)
    f2b = run(["fk", "--input", "-", "--frames", "r_foot,l_hand,pelvis", "--format", "jsonl"], poses, fast=False)
    assert f2.stdout == f2b.stdout
    # targets some of which no branch reaches within the limits: those lines take the general path
    lines = fa.stdout.splitlines()
    far = json.loads(lines[1])
    far["frames"]["r_foot"]["matrix"][1][3] = -400.0
    far["frames"]["r_foot"]["position_mm"][1] = -400.0
    lines[1] = json.dumps(far).encode()
    src = b"\n".join(lines) + b"\n"
    ia = run(["ik", "--chain", "r_leg", "--input", "-", "--format", "jsonl"], src)
    ib = run(["ik", "--chain", "r_leg", "--input", "-", "--format", "jsonl"], src, fast=False)
    assert ia.returncode == ib.returncode == 1
    assert ia.stdout == ib.stdout and ia.stderr == ib.stderr
    out = [json.loads(x) for x in ia.stdout.splitlines()]
    assert len(out) == 9000 and "beyond the reach" in out[1]["error"]
    # every in-limit pose has its own branch among the solutions (the pipeline gives it back)
    first400 = b"\n".join(fa.stdout.splitlines()[:400]) + b"\n"
    allb = run(["ik", "--chain", "r_leg", "--input", "-", "--format", "jsonl", "--all"], first400)
    assert allb.returncode == 0, allb.stderr
    inp = [json.loads(x)["angles_deg"] for x in poses.splitlines()]
    for k, rec in enumerate(json.loads(x) for x in allb.stdout.splitlines()):
        best = min(max(abs(s["angles_deg"][m] - inp[k][m]) for m in s["angles_deg"]) for s in rec["solutions"])
        assert best < 1e-6


def test_tidy_is_clean(rng):
    x = np.concatenate([rng.normal(size=2000) * 10.0 ** rng.integers(-20, 4, 2000), [-0.0, 1.2e-17, -3e-16]])
    assert tidy(x).tolist() == [clean(float(v)) for v in x]
    assert clean(-0.0) == 0.0 and str(clean(-0.0)) == "0.0"


def test_com_streams_chunk_by_chunk(robot):
    poses = _poses(robot, 8300)
    r = run(["com", "--input", "-", "--format", "csv"], poses)
    assert r.returncode == 0
    rows = r.stdout.decode().splitlines()
    assert rows[0].startswith("pose,") and len(rows) == 8301 and rows[-1].startswith("8299,")
    three = b"\n".join(poses.splitlines()[:3]) + b"\n"
    j = run(["com", "--input", "-", "--format", "json"], three)
    assert j.returncode == 0 and len(json.loads(j.stdout)) == 3
    bad = run(["com", "--input", "-", "--format", "jsonl"], three + b"{oops\n")
    assert bad.returncode == 1 and len(bad.stdout.splitlines()) == 3 and b"stdin:4" in bad.stderr


_POSE = '{"angles_deg": {"13": -30, "15": 40, "17": 10}}\n'
_FAR = '{"angles_deg": {"13": -170}}\n'
_BAD = '{"angles_deg": {"13": "x"}}\n'
_TINY = '{"angles_deg": {"13": 1e-7, "15": 0.00003, "1": -2e-9}}\n'  # values repr writes with an exponent
_FK_LINE = None


def _fk_line() -> str:
    global _FK_LINE
    if _FK_LINE is None:
        args = ["fk", "--input", "-", "--frames", "r_foot", "--format", "jsonl"]
        _FK_LINE = run(args, _POSE.encode()).stdout.decode()
    return _FK_LINE


@pytest.mark.parametrize(
    "args,stdin",
    [
        (["fk", "--input", "-", "--frames", "r_foot", "--format", "jsonl"], _POSE * 3),
        (["fk", "-i", "-", "-f", "r_foot,l_hand", "--format=jsonl", "--jobs", "1"], _POSE + _FAR),
        (["fk", "--input", "-", "--frames", "r_foot", "--format", "jsonl"], _POSE + _BAD + _POSE),
        (["fk", "--input", "-", "--frames", "r_foot", "--format", "jsonl", "--keep-going"], _POSE + _BAD + _POSE),
        (["fk", "--input", "-", "--frames", "r_foot", "--format", "jsonl", "--strict"], _POSE + _FAR),
        (["fk", "--input", "-", "--frames", "r_fot", "--format", "jsonl"], _POSE),
        (["fk", "--input", "-", "--format", "jsonl", "--jobs", "0"], _POSE),
        (["fk", "--input", "no/such.jsonl", "--format", "jsonl"], ""),
        (["fk", "--input", "-", "--model", "no/such.rbt", "--format", "jsonl"], _POSE),
        (["ik", "--chain", "r_leg", "--input", "-", "--format", "jsonl"], "FK"),
        (["ik", "--chain", "r_leg", "--input", "-", "--format", "jsonl"], 'FK{"position_mm": [0, 0, 0]}\n'),
        (["ik", "--chain", "r_leg", "--input", "-", "--format", "jsonl", "--all", "--seed", "zero"], "FK"),
        (["ik", "--chain", "r_arm", "--input", "-", "--format", "jsonl"], '{"position_mm": [0, -120, -90]}\n'),
        (["ik", "--chain", "nope", "--input", "-", "--format", "jsonl"], "FK"),
        (["fk", "--input", "-", "--frames", "r_foot,l_hand,pelvis", "--format", "csv"], _POSE + _FAR + _TINY),
        (["ik", "--chain", "r_leg", "--input", "-", "--format", "csv"], 'FK{"position_mm": [0, 0, 0]}\nFK'),
        (["ik", "--chain", "r_leg", "--input", "-", "--format", "csv", "--all"], 'FK{"position_mm": [0, 0, 0]}\nFK'),
    ],
)
def test_the_batch_fast_path_is_the_general_path(args, stdin):
    """``fk``/``ik`` ``--input`` to JSON Lines skip typer (:func:`bioloidctl.cli.fast._batch`):
    the same bytes on stdout and stderr, the same exit code, as the typer command."""
    text = stdin.replace("FK", _fk_line()).encode()
    a, b = run(args, text), run(args, text, fast=False)
    assert (a.returncode, a.stdout, a.stderr) == (b.returncode, b.stdout, b.stderr)


def test_the_batch_fast_path_imports_neither_typer_nor_rich():
    code = (
        "import sys; sys.argv = ['bioloidctl', 'ik', '--chain', 'r_leg', '--input', '-', '--format', 'jsonl'];"
        "from bioloidctl.cli.fast import main\n"
        "try:\n main()\nexcept SystemExit:\n pass\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('typer', 'rich', 'click')))"
    )
    r = subprocess.run([sys.executable, "-c", code], input=b"", capture_output=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == b"[]"


def test_csv_numbers_are_reprs():
    """The block CSV writers format numbers with one encoder call and fix the few that ``repr``
    writes with an exponent: every value as ``repr`` writes it."""
    from bioloidctl.records.batch import repr_texts

    rng = np.random.default_rng(3)
    x = np.concatenate(
        [
            rng.uniform(-400, 400, 5000),
            10 ** rng.uniform(-15, 20, 5000) * rng.choice([-1, 1], 5000),
            [0.0, 1e-4, 9.999999999999999e-5, 1e16, 9.999999999999998e15, 5e-324, 1e-100, 1e100],
        ]
    )
    assert repr_texts(x.reshape(-1, 2)) == [repr(float(v)).encode() for v in x]

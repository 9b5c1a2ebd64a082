"""The examples of the docs run as written, and the generated tables match what the code does."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys

import pytest

from conftest import ROOT, data_file, run

#: docs whose indented ``bioloidctl …`` lines are all run (the others are to follow: #18)
RUN_ALL = ["mass.md", "simulation.md", "walk.md", "viewer.md"]


def examples(doc: str) -> list[str]:
    text = (ROOT / "docs" / doc).read_text(encoding="utf-8")
    return re.findall(r"^    (bioloidctl .+)$", text, flags=re.M)


@pytest.mark.parametrize("doc", RUN_ALL)
def test_the_examples_of_the_docs_run(doc):
    """Every example runs from the repository root and exits 0 with something on stdout."""
    data_file("motions/bio_prm_humanoidtypea_en.mtn")
    exs = examples(doc)
    assert len(exs) >= 5, doc
    exe = f"{shlex.quote(sys.executable)} -m bioloidctl"
    for ex in exs:
        cmd = re.sub(r"(^|\| )bioloidctl ", lambda m: f"{m.group(1)}{exe} ", ex)
        proc = subprocess.run(
            ["bash", "-o", "pipefail", "-c", cmd],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=300,
            env=dict(os.environ, COLUMNS="200"),
        )
        assert proc.returncode == 0, (ex, proc.stderr)
        assert proc.stdout.strip(), ex


def sim_table() -> dict[int, list[str]]:
    text = (ROOT / "docs" / "simulation.md").read_text(encoding="utf-8")
    body = text.split("<!-- sim-table: the output of the command above -->")[1].split("<!-- end of sim-table -->")[0]
    rows = [[c.strip() for c in ln.strip().strip("|").split("|")] for ln in body.strip().splitlines()[2:]]
    return {int(r[0]): r for r in rows}


def test_the_simulation_table_is_what_sim_finds():
    """The page table of docs/simulation.md is the command's output: one row per named page, and
    a sample of rows (standing, walking, falling, lying) as the simulation finds them now."""
    pytest.importorskip("mujoco", reason="the sim extra (mujoco) is not installed")
    from bioloidctl.motion import mtn

    f = data_file("motions/bio_prm_humanoidtypea_en.mtn")
    table = sim_table()
    m = mtn.load(f)
    assert sorted(table) == [p.number for p in m.pages if p.steps and p.name.strip()]
    sample = [1, 27, 31, 32, 44, 56, 19]
    args = [a for p in sample for a in ("--page", str(p))]
    r = run("sim", "motion", str(f), *args, "--loops", "3", "--force", "--format", "jsonl")
    assert r.code == 0, r.err
    for rep in map(json.loads, r.out.splitlines()):
        row = table[rep["page"]]
        assert row[1] == rep["name"].strip() and row[2] == rep["start"]
        assert row[3].startswith("fell") == rep["fell"], (row, rep["fell"])
        tx, ty = (float(v) for v in row[5].split(","))
        assert abs(tx - rep["travel_mm"][0]) < 25 and abs(ty - rep["travel_mm"][1]) < 25, (row, rep["travel_mm"])

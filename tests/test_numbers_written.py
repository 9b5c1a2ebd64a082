"""The one rule of numbers written as JSON (the hostile review of #37, F7): a float is written to
at most 12 significant digits, the shortest text that reads back to it so rounded; a magnitude
below 1e-9 is 0, never −0. walk's summary said ``"distance_mm": 457.47760000000005`` and a ZMP
margin ``-3.9e-14``; what a file stores exactly (a rate, a time, a unit in degrees) is unchanged."""

from __future__ import annotations

import json
import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from bioloidctl.motion import timing
from bioloidctl.records.plain import clean
from bioloidctl.records.stream import tidy
from test_wire import run


def _significant(v: float) -> int:
    digits = repr(v).lower().split("e")[0].replace("-", "").replace(".", "").strip("0")
    return len(digits)


def _floats(x):
    if isinstance(x, dict):
        for v in x.values():
            yield from _floats(v)
    elif isinstance(x, list):
        for v in x:
            yield from _floats(v)
    elif isinstance(x, float):
        yield x


def test_noise_goes_and_stored_values_stay():
    assert json.dumps(clean({"distance_mm": 457.47760000000005, "zmp_margin_mm": -3.9e-14, "z": -0.0})) == (
        '{"distance_mm": 457.4776, "zmp_margin_mm": 0.0, "z": 0.0}'
    )
    assert clean(0.7000000000000001) == 0.7 and clean(0.1 + 0.2) == 0.3
    stored = [timing.rate_of_speed(s) for s in range(1, 256)] + [timing.seconds_of_byte(b) for b in range(256)]
    stored += [(k - 512) * 300 / 1024 for k in range(1024)] + [0.072, 2.04, 149.70703125, 1e-9, 123456.789]
    assert [clean(v) for v in stored] == stored
    assert tidy(np.array(stored)).tolist() == stored


@given(st.floats(allow_nan=False, allow_infinity=False, min_value=-1e11, max_value=1e11))
def test_the_rule_for_any_value(v):
    c = clean(v)
    if abs(v) < 1e-9:
        assert c == 0.0 and math.copysign(1.0, c) == 1.0
        return
    assert abs(c - v) <= 5e-12 * abs(v) + 1e-300  # half a unit of the 12th digit at most
    assert _significant(c) <= 12 and clean(c) == c  # short, and the same when written again
    assert tidy(np.array([v])).tolist() == [c]


def test_walk_summary_has_no_float_noise(tmp_path):
    # 8 x 57.1847 is 457.47760000000005 in binary floating point: written as the 12-digit number
    r = run("walk", "--steps", "8", "--step-length", "57.1847", "-o", str(tmp_path / "w.mtn"), "--format", "summary")
    assert r.code == 0, r.err
    rec = json.loads(r.out)
    assert rec["distance_mm"] == 457.4776 and '"distance_mm": 457.4776,' in r.out

    assert all(_significant(v) <= 12 for v in _floats(rec))
    assert "-0.0" not in r.out and "e-1" not in r.out


def test_sim_report_folder_files_follow_the_rule(tmp_path):
    """``sim motion -o DIR``'s page1.json and page1.jsonl write their numbers by the same rule as the
    commands' stdout (they kept every float's 17 digits and could write -0.0)."""
    import pytest

    pytest.importorskip("mujoco")
    r = run("walk", "--steps", "2", "-o", str(tmp_path / "w.mtn"))
    assert r.code == 0, r.err
    r = run("sim", "motion", str(tmp_path / "w.mtn"), "--page", "1", "-o", str(tmp_path / "out"))
    assert r.code == 0, r.err
    report = (tmp_path / "out" / "page1.json").read_text()
    lines = (tmp_path / "out" / "page1.jsonl").read_text().splitlines()
    values = list(_floats(json.loads(report))) + [v for ln in lines for v in _floats(json.loads(ln))]
    assert len(values) > 1000 and all(_significant(v) <= 12 for v in values)
    assert all(math.copysign(1.0, v) == 1.0 or v != 0.0 for v in values)  # no -0.0
    assert "e-1" not in report and not any("e-1" in ln for ln in lines)

"""``--page`` takes a list, a range or all in motion fk, validate and export: one process."""

from __future__ import annotations

import json

from conftest import data_file, run

MTN = "motions/bio_prm_humanoidtypea_en.mtn"


def test_export_a_page_list_is_one_glb_with_an_animation_per_page(tmp_path):
    f = str(data_file(MTN))
    r = run("motion", "export", f, "--page", "1,31-32", "--no-follow", "-o", str(tmp_path / "a.glb"))
    assert r.code == 0, r.err
    assert json.loads(r.out)["animations"] == ["page 1 Bow", "page 31 Walk Ready", "page 32 F_S_L"]


def test_validate_a_page_list_reports_only_those_pages():
    f = str(data_file(MTN))
    every = json.loads(run("motion", "validate", f, "--format", "json").out)["violations"]
    some = json.loads(run("motion", "validate", f, "--page", "5,32", "--format", "json").out)["violations"]
    assert some == [v for v in every if v.get("page") in (5, 32)] and some


def test_fk_a_page_list_is_the_pages_one_by_one():
    f = str(data_file(MTN))
    both = run("motion", "fk", f, "--page", "31,32", "--no-follow").out.splitlines()
    one = run("motion", "fk", f, "--page", "31", "--no-follow").out.splitlines()
    two = run("motion", "fk", f, "--page", "32", "--no-follow").out.splitlines()
    strip = [json.loads(x) for x in both]
    assert [r.pop("start_page") for r in strip] == [31] * len(one) + [32] * len(two)
    assert strip == [json.loads(x) for x in one + two]


def test_bad_page_lists_are_one_line_errors():
    f = str(data_file(MTN))
    for bad, what in (("3-x", "range"), ("9999", "no page 9999"), ("5-2", "A ≤ B"), (",", "no page given")):
        r = run("motion", "validate", f, "--page", bad)
        assert r.code in (1, 2) and what in r.err and len(r.err.strip().splitlines()) == 1, (bad, r.err)

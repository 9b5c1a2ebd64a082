"""walk tune (#26): the search in simulation, its outputs, and what walk --params makes of them."""

from __future__ import annotations

import json

import pytest

from conftest import need_module

need_module("mujoco", "the sim extra: pip install 'bioloidctl[sim]'")
need_module("optuna", "the tune extra: pip install 'bioloidctl[tune]'")

from bioloidctl.errors import UsageError  # noqa: E402
from bioloidctl.gait import tune  # noqa: E402


def test_tune_six_trials_writes_params_that_walk_takes(cli, tmp_path):
    p = tmp_path / "params.json"
    r = cli("walk", "tune", "--trials", "6", "-o", str(p))
    assert r.code == 0, r.err
    s = json.loads(r.out)
    assert s["trials"] == 6 and 1 <= s["feasible"] <= 6 and s["files"] == [str(p)]
    assert s["stood_fraction"] == 1.0 and s["speed_mm_s"] > 0
    # #37 item 10: it says whether anything beat the start (trial 0, the defaults), here and on stderr
    assert s["improved"] is (s["trial"] != 0)
    if s["improved"]:
        assert f"trial {s['trial']} " in r.err and "the start (the built-in defaults)" in r.err, r.err
    else:
        assert "nothing beat the start: trial 0 (the built-in defaults" in r.err, r.err
    d = json.loads(p.read_text())
    assert set(d["params"]) >= {"period_s", "step_length_mm", "double_support", "pelvis_height_mm", "compliance"}
    w = cli("walk", "--params", str(p), "--steps", "4", "--format", "summary")
    assert w.code == 0, w.err
    assert json.loads(w.out)["distance_mm"] == pytest.approx(4 * d["params"]["step_length_mm"], rel=0.01)
    # a flag given explicitly still wins over the file
    w = cli("walk", "--params", str(p), "--steps", "4", "--period", "0.6", "--format", "summary")
    assert (
        json.loads(w.out)["duration_s"]
        > json.loads(cli("walk", "--params", str(p), "--steps", "4", "--format", "summary").out)["duration_s"]
    )


def test_the_same_seed_gives_the_same_search(cli):
    a = cli("walk", "tune", "--trials", "3", "--randomize", "1", "--seed", "5", "--format", "jsonl")
    b = cli("walk", "tune", "--trials", "3", "--randomize", "1", "--seed", "5", "--format", "jsonl")
    assert a.code == b.code == 0, a.err + b.err
    ra, rb = ([json.loads(x) for x in r.out.splitlines()] for r in (a, b))
    assert [x["params"] for x in ra] == [x["params"] for x in rb] and [x["score"] for x in ra] == [
        x["score"] for x in rb
    ]
    from bioloidctl.gait.walk import WalkParams

    assert ra[0]["trial"] == 0 and ra[0]["params"]["period_s"] == WalkParams().period_s  # the defaults first


def test_the_report_folder(cli, tmp_path):
    d = tmp_path / "rep"
    r = cli("walk", "tune", "--trials", "4", "--randomize", "1", "-o", str(d))
    assert r.code == 0, r.err
    assert sorted(x.name for x in d.iterdir()) == ["params.json", "report.md", "trials.jsonl", "trials.png"]
    recs = [json.loads(x) for x in (d / "trials.jsonl").read_text().splitlines()]
    assert len(recs) == 4 and all({"trial", "score", "params", "stood_fraction"} <= set(x) for x in recs)
    assert (d / "trials.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (d / "report.md").read_text()
    assert "walk tune --trials 4" in md and ("nothing beat the start" in md or "beats the start" in md)
    # #37 item 10: a rejected trial says so (ok false) and why; a kept one is ok and has no why
    for rec in recs:
        assert rec["ok"] is tune.feasible(rec, "forward") and isinstance(rec["simulated"], bool), rec
        assert ("why" in rec) is (not rec["ok"]) and (rec["ok"] or rec["why"].strip()), rec
    # walk --params DIR: a report folder gives its parameters file
    a = cli("walk", "--params", str(d), "--steps", "3", "--format", "summary")
    b = cli("walk", "--params", str(d / "params.json"), "--steps", "3", "--format", "summary")
    assert a.code == b.code == 0 and a.out == b.out, a.err + b.err
    empty = tmp_path / "empty"
    empty.mkdir()
    r = cli("walk", "--params", str(empty))
    assert r.code == 2 and "params.json" in r.err and str(empty) in r.err and r.out == "", r.err


def test_confirm_replays_the_fastest_under_unseen_runs(cli, tmp_path, robot, monkeypatch):
    d = tmp_path / "rep"
    r = cli("walk", "tune", "--trials", "4", "--randomize", "1", "--confirm", "2", "-o", str(d))
    assert r.code == 0, r.err
    s = json.loads(r.out)
    assert s["confirm"] == 2 and s["confirmed"]["runs"] == 2 and s["confirmed"]["seed"] == tune.CONFIRM_SEED
    assert json.loads((d / "params.json").read_text())["confirmed"] == s["confirmed"]
    assert "| confirmed |" in (d / "report.md").read_text()
    # the choice: the fastest of those that stood in the most confirmation runs
    import bioloidctl.sim.jobs as jobs

    recs = [{"trial": i, "speed_mm_s": v, "params": {}} for i, v in enumerate([140.0, 130.0, 135.0, 120.0])]
    stood = iter([0.5, 1.0, 1.0, 0.0])  # by speed, the order _confirm replays them: 140, 135, 130, 120
    seeds = []

    def randomized(robot, job, runs, seed, push, from_start, mapper, drive=None, balance=None):
        seeds.append(seed)
        return {"runs": runs, "stood_fraction": next(stood)}

    monkeypatch.setattr(jobs, "randomized", randomized)
    monkeypatch.setattr(jobs, "motion_job", lambda *a, **k: None)
    monkeypatch.setattr(tune, "walk_motion", lambda *a, **k: (None, None))
    best = tune._confirm(robot, recs, "forward", 4, 3, 7, 10, None)
    assert best["trial"] == 2 and seeds == [7, 7, 7, 7]
    # and of those, one reaching its plan within CONFIRM_REACH (5 %) before one at the 10 % edge
    for r, reach in zip(recs, [1.0, 0.99, 0.91, 1.0]):
        r["reach"] = reach
    stood = iter([0.5, 1.0, 1.0, 0.0])
    assert tune._confirm(robot, recs, "forward", 4, 3, 7, 10, None)["trial"] == 1
    recs[1]["reach"] = 1.08  # none close: the fastest of those that stood the most
    stood = iter([0.5, 1.0, 1.0, 0.0])
    assert tune._confirm(robot, recs, "forward", 4, 3, 7, 10, None)["trial"] == 2
    # --min-stood: the fastest standing in at least that share (140 mm/s stood in 0.5 of them)
    for r in recs:
        r["reach"] = 1.0
    stood = iter([0.5, 1.0, 1.0, 0.0])
    assert tune._confirm(robot, recs, "forward", 4, 3, 7, 10, None, 0.5)["trial"] == 0
    stood = iter([0.5, 1.0, 1.0, 0.0])
    assert tune._confirm(robot, recs, "forward", 4, 3, 7, 10, None, 0.9)["trial"] == 2
    stood = iter([0.5, 0.6, 0.7, 0.0])  # none at 0.9: the sturdiest
    assert tune._confirm(robot, recs, "forward", 4, 3, 7, 10, None, 0.9)["trial"] == 1
    monkeypatch.undo()
    for bad in ("0", "1.5", "nan"):
        r = cli("walk", "tune", "--confirm", "2", "--min-stood", bad)
        assert r.code == 2 and "--min-stood" in r.err and r.out == "", r.err
    r = cli("walk", "tune", "--min-stood", "0.9")
    assert r.code == 2 and "needs --confirm" in r.err
    r = cli("walk", "tune", "--confirm", "-1")
    assert r.code == 2 and "--confirm" in r.err
    r = cli("walk", "tune", "--max-joint-speed", "500")
    assert r.code == 2 and "--max-joint-speed" in r.err and "413" in r.err and r.out == ""
    # a sideways candidate is confirmed as it was searched: without the forward default's step
    p, _ = tune._candidate({"lateral_mm": 20.0}, "left", 4)
    assert p.step_length_mm == 0.0 and p.lateral_mm == 20.0
    assert tune._candidate({}, "forward", 4)[0].step_length_mm > 0


def test_start_makes_a_file_trial_zero(cli, tmp_path):
    f = TUNED / "right.json"
    args = ["--trials", "1", "--randomize", "0", "--direction", "right", "--start", str(f), "--format", "jsonl"]
    r = cli("walk", "tune", *args)
    assert r.code in (0, 1), r.err  # 1: it did not qualify; its record is still on stdout
    (rec,) = [json.loads(x) for x in r.out.splitlines()]
    want = json.loads(f.read_text())["params"]
    assert rec["trial"] == 0 and all(rec["params"][k] == want[k] for k in rec["params"]), (rec["params"], want)
    bad = tmp_path / "bad.json"
    bad.write_text('{"period_s": "fast"}')
    r = cli("walk", "tune", "--trials", "1", "--start", str(bad))
    assert r.code == 2 and str(bad) in r.err and r.out == ""


def test_cmaes_refines_from_the_first_candidate(cli):
    need_module("cmaes", "the tune extra's CMA-ES: pip install cmaes")
    r = cli("walk", "tune", "--sampler", "cmaes", "--trials", "4", "--randomize", "0", "--format", "jsonl")
    assert r.code == 0, r.err
    recs = [json.loads(x) for x in r.out.splitlines()]
    from bioloidctl.gait.walk import WalkParams

    assert recs[0]["params"]["period_s"] == WalkParams().period_s and len(recs) == 4
    # CMA-ES samples around the start (a tenth of each range its first step), not anywhere
    later = [x["params"]["period_s"] for x in recs[2:]]
    assert all(abs(v - WalkParams().period_s) < 0.15 for v in later), later
    r = cli("walk", "tune", "--sampler", "bayes")
    assert r.code == 2 and "--sampler" in r.err


def test_each_direction_searches_its_own_step(robot):
    for direction, key, sign in (
        ("backward", "step_length_mm", -1),
        ("left", "lateral_mm", 1),
        ("turn", "turn_deg", 1),
    ):
        out = tune.tune(robot, trials=2, direction=direction, steps=4, randomize=0)
        assert all(sign * r["params"][key] > 0 for r in out["trials"]), direction


def test_dask_engine_equals_local(cli):
    a = cli("walk", "tune", "--trials", "2", "--randomize", "0", "--format", "jsonl")
    b = cli(
        "walk", "tune", "--trials", "2", "--randomize", "0", "--engine", "dask", "--workers", "1", "--format", "jsonl"
    )
    assert a.code == b.code == 0, a.err + b.err
    assert [json.loads(x)["score"] for x in a.out.splitlines()] == [json.loads(x)["score"] for x in b.out.splitlines()]


def test_dask_engine_confirms_as_local(cli):
    """--confirm on the dask engine replays its candidates on the session's client (it stopped with
    an internal error, exit 70, after the whole search: the session had no plain mapper)."""
    args = ("walk", "tune", "--trials", "2", "--randomize", "0", "--confirm", "2", "--format", "json")
    a = cli(*args)
    b = cli(*args, "--engine", "dask", "--workers", "1")
    assert a.code == b.code == 0, a.err + b.err
    ca, cb = json.loads(a.out), json.loads(b.out)
    assert ca["confirmed"] == cb["confirmed"] and ca["confirmed"]["runs"] == 2, (ca, cb)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--direction", "up"], "--direction"),
        (["--trials", "0"], "--trials"),
        (["--scheduler", "tcp://127.0.0.1:1"], "--engine dask"),
        (["--steps", "2"], "--steps"),
        (["--format", "csv"], "--format"),
        (["-o", ""], "empty path"),
    ],
)
def test_bad_options_are_one_line_and_nothing_runs(cli, tmp_path, args, needle):
    r = cli("walk", "tune", *args)
    assert r.code == 2 and r.out == "" and needle in r.err and r.err.count("\n") == 1, r.err


def test_the_score_keeps_only_walks_that_stand_on_course():
    good = {
        "ok": True,
        "stood_fraction": 1.0,
        "speed_mm_s": 60.0,
        "reach": 1.0,
        "reached": 300.0,
        "drift": 5.0,
        "overload_ids": [],
    }
    assert tune.score(good, "forward") == 60.0 and tune.feasible(good, "forward")
    assert tune.rejections(good, "forward") == []
    for bad, why in (
        ({**good, "stood_fraction": 0.75, "randomized": {"runs": 3}}, "fell in 1 of its 4 runs"),
        ({**good, "overload_ids": [13], "rms_torque_nm": 0.42}, "id 13 beyond the servos' 0.401 N·m RMS bound"),
        ({**good, "reach": 0.5}, "reached 50.0% of its plan"),
        ({**good, "drift": 150.0}, "drifted 150 mm off its direction"),
        ({**good, "max_joint_speed_deg_s": 420.0, "max_joint_speed_id": 14}, "id 14 at 420°/s, beyond the 413°/s"),
        ({**good, "variant_error": "the plan check: off by 12.0% of its path"}, "the plan check: off by 12.0%"),
        ({**good, "zmp_max_error_mm": 10.9}, "tracks its ZMP reference within 10.9 mm, beyond the 10 mm asked"),
        ({**good, "speed_mm_s": -3.0}, "went the wrong way"),
        ({"ok": False, "stood_fraction": 0.0, "why": "not generated: step 1 …"}, "not generated"),
    ):
        assert tune.score(bad, "forward") < 0 and not tune.feasible(bad, "forward"), bad
        assert any(why in w for w in tune.rejections(bad, "forward")), (why, tune.rejections(bad, "forward"))
    assert tune.feasible({**good, "zmp_max_error_mm": 10.0}, "forward")  # at the bound: kept
    assert tune.score({**good, "stood_fraction": 0.5}, "forward") < tune.score(
        {**good, "stood_fraction": 0.75}, "forward"
    )
    # the joints: within the generator's 413°/s by default, or the record's own bound (--max-joint-speed)
    fast = {**good, "max_joint_speed_deg_s": 380.0}
    assert tune.feasible(fast, "forward") and not tune.feasible({**good, "max_joint_speed_deg_s": 420.0}, "forward")
    assert tune.feasible({**fast, "joint_speed_bound_deg_s": 413.0}, "forward")
    assert not tune.feasible({**fast, "joint_speed_bound_deg_s": 354.0}, "forward")
    assert tune.joint_bound() == 413.0 and tune.joint_bound(354) == 354.0
    for bad in (414.0, 99.0, float("nan")):
        with pytest.raises(UsageError, match="--max-joint-speed"):
            tune.joint_bound(bad)


def test_a_candidate_off_its_zmp_reference_is_rejected(robot):
    """Issue #36 item 7: the tuner holds every candidate to the 10 mm ZMP tracking every walk is
    held to (session 15's --min-stood 0.95 pick tracked within 10.9 mm): examples/walk/starts/
    forward-s15.json's knobs with the 0.3016 s period they were mixed at track within 10.01 mm and
    are rejected for it, with a why; its 0.3 s period, 6.95 mm, is not."""
    f = json.loads((EXAMPLES / "starts" / "forward-s15.json").read_text())["params"]
    from bioloidctl.gait.walk import WalkParams, generate
    from bioloidctl.model import builtin

    knobs = {k: v for k, v in f.items() if k != "compliance"}
    assert generate(builtin(), WalkParams(steps=20, **knobs)).summary["zmp_max_error_mm"] <= tune.ZMP_TRACKING_MM
    rec = tune.evaluate(robot, {**f, "period_s": 0.3016}, "forward", steps=20)
    assert rec["simulated"] and rec["zmp_max_error_mm"] == pytest.approx(10.01, abs=0.01), rec
    assert not rec["ok"] and not tune.feasible(rec, "forward") and tune.score(rec, "forward") < 0
    assert "tracks its ZMP reference within 10.01 mm, beyond the 10 mm asked" in rec["why"], rec["why"]


def test_the_sturdy_forward_file_is_slower_and_stands_randomised(robot):
    """examples/walk/forward-sturdy.json (session 13's defaults, tuned under --max-joint-speed 354):
    slower than the defaults, its fastest joint within the no-load 354°/s, standing in every one of
    20 randomised runs (the defaults: about 98 %, docs/walk.md)."""
    from bioloidctl.engines import LocalSession

    f = json.loads((EXAMPLES / "forward-sturdy.json").read_text())
    assert "--max-joint-speed 354" in f["command"]
    with LocalSession() as s:
        sturdy = tune.evaluate(robot, f["params"], "forward", steps=20, randomize=20, seed=7, mapper=s.mapper)
    base = tune.evaluate(robot, {}, "forward", steps=20)
    assert sturdy["stood_fraction"] == 1.0 and abs(sturdy["reach"] - 1.0) <= 0.10
    # slower: 144.3 against the defaults' 178.6 mm/s on the AX-12A's law (0.81; 0.79 on the old servo)
    assert sturdy["speed_mm_s"] < 0.9 * base["speed_mm_s"] and sturdy["max_joint_speed_deg_s"] <= 354.0
    assert tune.feasible({**sturdy, "joint_speed_bound_deg_s": 354.0}, "forward")
    assert base["max_joint_speed_deg_s"] <= 413.0 and tune.feasible(base, "forward")


def test_the_default_walk_is_one_and_a_half_times_page_32(robot):
    """Issue #26: the default 20-step walk travels at least 1.5× ROBOTIS' forward walk (page 32 of
    the official file, 10 loops and its exit) in the same simulator, each measured from its own
    start pose over the pages' time, both standing."""
    from bioloidctl.motion import mtn
    from conftest import data_file

    page = tune.page_speed(robot, mtn.load(data_file("motions/bio_prm_humanoidtypea_en.mtn")))
    rec = tune.evaluate(robot, {}, "forward", steps=20)
    assert not page["fell"] and rec["stood"] and page["speed_mm_s"] > 100.0
    assert rec["speed_mm_s"] >= 1.5 * page["speed_mm_s"], (rec["speed_mm_s"], page["speed_mm_s"])


def test_the_torque_bound_is_what_page_32_needs_on_the_same_servos(robot):
    """Issue #36 item 7: the tuner's RMS torque bound is re-derived, not set: the larger of the
    AX-12A's 0.3 N·m rating and what ROBOTIS' page 32 needs of its hottest servo on the built-in
    servo at 11.1 V, measured as a candidate is (page 32 is the truth: the bound admits it, and
    nothing hotter). It fails when the servo model changes page 32's need: re-derive the bound."""
    from bioloidctl.actuator import DEFAULT_DRIVE
    from bioloidctl.motion import mtn
    from conftest import data_file

    page = tune.page_speed(robot, mtn.load(data_file("motions/bio_prm_humanoidtypea_en.mtn")), drive=DEFAULT_DRIVE)
    assert page["supply_v"] == 11.1 and not page["fell"]
    assert page["rms_torque_nm"] == pytest.approx(tune.PAGE32_RMS_NM, abs=5e-4), page
    assert tune.CONTINUOUS_NM == tune.torque_bound(tune.PAGE32_RMS_NM) >= page["rms_torque_nm"]
    assert tune.CONTINUOUS_NM - page["rms_torque_nm"] < 1e-3  # the need rounded up to the mN·m, no more
    assert tune.torque_bound(0.2) == tune.RATED_NM == 0.3  # never below the rating
    assert tune.torque_bound(0.3621) == 0.363 and tune.torque_bound(0.4) == 0.4


def test_a_plan_file_walks_its_own_steps(cli, tmp_path):
    plan = tmp_path / "plan.jsonl"
    plan.write_text('{"dx_mm": 30}\n\n{"dx_mm": 30, "dtheta_deg": 10}\n{"dx_mm": 20, "dy_mm": 10, "period_s": 0.5}\n')
    r = cli("walk", "--plan", str(plan), "--period", "0.6", "--format", "summary")
    assert r.code == 0, r.err
    s = json.loads(r.out)
    assert s["steps"] == 3 and s["distance_mm"] == pytest.approx(60 + (20**2 + 10**2) ** 0.5)
    plan2 = tmp_path / "plan2.jsonl"
    plan2.write_text('{"dx_mm": 30}\n{"dx_mm": 30, "dtheta_deg": 10}\n{"dx_mm": 20, "dy_mm": 10}\n')
    slower = json.loads(cli("walk", "--plan", str(plan2), "--period", "0.6", "--format", "summary").out)
    # 0.6 s, not 0.5 s: the third step, and the closing step (its single support and the stop shift) after it
    from bioloidctl.gait import blend

    d = blend.blended(blend.weights(20.0, 10.0, 0.0))  # the last step's knobs: forward's and left's
    closing = (1.0 - d["double_support"]) + d["shift"]
    assert slower["duration_s"] == pytest.approx(s["duration_s"] + 0.1 + 0.1 * closing, abs=0.02)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ('{"dx_mm": 90}\n', "beyond the step limits"),  # outside the dx/dy/dθ ellipsoid
        ('{"dx_mm": 40, "dy_mm": 20, "dtheta_deg": 10}\n', "beyond the step limits"),
        ('{"dx_mm": 30}\n{"dx": 9}\n', ":2: expected"),
        ('{"dx_mm": 30, "speed": 1}\n', "unknown key 'speed'"),
        ('{"dx_mm": NaN}\n', "finite"),
        ('{"dx_mm": 30, "period_s": 0.05}\n', "period_s"),
        ("\n", "no steps"),
    ],
)
def test_a_bad_plan_names_its_line(cli, tmp_path, text, needle):
    f = tmp_path / "bad.jsonl"
    f.write_text(text)
    r = cli("walk", "--plan", str(f), "-o", str(tmp_path / "w.mtn"))
    assert r.code == 2 and r.out == "" and needle in r.err and r.err.count("\n") == 1, r.err
    assert not (tmp_path / "w.mtn").exists()


def test_a_plan_with_steps_is_a_usage_error(cli, tmp_path):
    f = tmp_path / "p.jsonl"
    f.write_text('{"dx_mm": 30}\n')
    r = cli("walk", "--plan", str(f), "--steps", "3")
    assert r.code == 2 and "drop --steps" in r.err


EXAMPLES = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples" / "walk"
#: the tuned direction files, package data (gait/data/<direction>.json: walk takes them)
TUNED = __import__("pathlib").Path(__file__).resolve().parents[1] / "src" / "bioloidctl" / "gait" / "data"


@pytest.mark.parametrize("direction", tune.DIRECTIONS)
def test_each_tuned_direction_reaches_its_plan_within_ten_percent(robot, direction):
    """gait/data/<direction>.json, a tuning run's best (its command inside), walks the way it
    says and reaches its planned travel within 10 % in simulation (#26)."""
    f = json.loads((TUNED / f"{direction}.json").read_text())
    assert f["direction"] == direction and f["command"].startswith("bioloidctl walk tune")
    rec = tune.evaluate(robot, f["params"], direction, steps=12, randomize=0)
    assert rec["ok"] and rec["stood"], rec.get("why")
    assert abs(rec["reach"] - 1.0) <= 0.10, rec
    assert (rec.get("speed_mm_s") or rec.get("turn_deg_s")) > 0


def test_the_default_walk_is_the_tuned_forward_walk_and_stands_randomised(robot):
    from bioloidctl.engines import LocalSession
    from bioloidctl.gait.walk import WalkParams

    best = json.loads((TUNED / "forward.json").read_text())["params"]
    d = WalkParams()
    assert all(getattr(d, k) == v for k, v in best.items() if k != "compliance")
    with LocalSession() as s:
        rec = tune.evaluate(robot, {}, "forward", steps=20, randomize=40, seed=100, mapper=s.mapper)
    assert rec["stood_fraction"] >= 0.9 and abs(rec["reach"] - 1.0) <= 0.10, rec


def test_a_plan_file_reaches_its_plan_in_simulation(robot):
    from bioloidctl.gait import footsteps

    moves = footsteps.read_plan((EXAMPLES / "plan.jsonl").read_text().splitlines())
    assert [footsteps.Move(*m) for m in tune.PLAN_CHECK] == moves  # what the defaults' search checks
    got = tune.follow_plan(robot, {}, moves)
    assert not got["fell"] and got["error_share"] <= 0.10, got


def test_the_forward_search_walks_its_other_walks_as_the_plain_command_would(robot, monkeypatch):
    """A forward candidate's sideways, turning and plan checks (tune.VARIANTS, PLAN_CHECK) walk as
    the plain `walk` would were it the forward file: blended from the directions' files with it as
    forward's (gait.blend's ``files``). starts/forward-s16-yaw.json's knobs alone drive id 8 beyond
    413°/s on a 10° turn; blended, the turn takes a longer period and generates."""
    import dataclasses

    from bioloidctl.gait import blend
    from bioloidctl.gait.walk import WalkError, generate

    vals = json.loads((EXAMPLES / "starts" / "forward-s16-yaw.json").read_text())["params"]
    p, _ = tune._params(vals, 4)
    with pytest.raises(WalkError, match=r"id 8 needs 4\d\d\.\d°/s"):
        generate(robot, dataclasses.replace(p, turn_deg=10.0))
    k = blend.resolve({"turn_deg": 10.0, "steps": 4}, files={"forward": vals})
    assert k.params.period_s > 1.05 * vals["period_s"] and set(k.weights) == {"forward", "turn"}
    # the stand-in is the forward file whole: its knobs and its step (a shorter candidate's turn is
    # checked at its own step, as the plain walk --turn 10 would walk it were it the defaults)
    short = {**vals, "step_length_mm": 40.0, "period_s": 0.5}
    k = blend.resolve({"turn_deg": 10.0, "steps": 4}, files={"forward": short})
    w = blend.weights(40.0, 0.0, 10.0, {"forward": short})
    assert k.params.step_length_mm == 40.0 and k.weights == {d: round(v, 4) for d, v in w.items()}
    assert blend.resolve({}, files={"forward": short}).params == dataclasses.replace(
        blend.resolve({}).params, step_length_mm=40.0, period_s=0.5
    )
    assert blend.resolve({"step_length_mm": 30.0}, files={"forward": short}).params.step_length_mm == 30.0
    rec: dict = {}
    tune._check_variants(robot, vals, rec)
    assert "variant_error" not in rec and rec["plan_error_share"] <= 0.10, rec
    monkeypatch.setattr(tune, "VARIANTS", ({"lateral_mm": 80.0, "step_length_mm": 0.0},))
    rec = {}
    tune._check_variants(robot, vals, rec)
    assert rec["variant_error"].startswith("not generated with lateral_mm 80, step_length_mm 0: "), rec


#: the plain commands of issue #36 item 7 (walk's flags as given → the direction walk tune measures
#: them by): before, with the forward knobs, they reached 82 % (left), 88 % (right), 92 % (backward)
#: and 96 % (turn) of their plans
PLAIN = [
    ("left", {"step_length_mm": 0.0, "lateral_mm": 15.0}),  # walk --steps 12 --step-length 0 --lateral 15
    ("right", {"step_length_mm": 0.0, "lateral_mm": -15.0}),
    ("backward", {"step_length_mm": -30.0}),
    ("turn", {"step_length_mm": 0.0, "turn_deg": 10.0}),
]


@pytest.mark.parametrize(("direction", "flags"), PLAIN)
def test_the_plain_commands_walk_where_they_say(robot, direction, flags):
    """Issue #36 item 7: walk takes the tuned knobs of its steps' direction (gait.blend): the plain
    backward, sideways and turning commands reach their planned travel within 10 % in simulation,
    measured as walk tune measures reach, standing."""
    rec = tune.evaluate(robot, flags, direction, steps=12, blend=True)
    assert rec["simulated"] and rec["stood"], rec.get("why")
    assert rec["blend"] == {direction: 1.0}
    assert abs(rec["reach"] - 1.0) <= 0.10, rec


def test_the_plain_plan_walks_where_it_says(robot):
    """walk --plan examples/walk/plan.jsonl, each step with the knobs of its direction blended
    (forward, the turn, the side-steps): within 10 % of its path at its end, standing."""
    from bioloidctl.gait import footsteps

    moves = footsteps.read_plan((EXAMPLES / "plan.jsonl").read_text().splitlines())
    got = tune.follow_plan(robot, {}, moves, blend=True)
    assert not got["fell"] and got["error_share"] <= 0.10, got


def test_a_candidate_is_kept_exactly_when_no_check_fails():
    """#37 item 10: walk tune's ``ok`` (feasible) and ``why`` (rejections) agree on every record:
    kept when and only when no check failed, every failed check named."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    @settings(max_examples=300, deadline=None)
    @given(
        st.sampled_from(tune.DIRECTIONS),
        st.floats(0.0, 1.0),
        st.lists(st.integers(1, 18), max_size=3),
        st.one_of(st.none(), st.floats(-0.5, 2.0)),
        st.floats(-400.0, 400.0),
        st.floats(-100.0, 200.0),
        st.floats(100.0, 500.0),
        st.one_of(st.none(), st.just("the plan check: fell by 3.0% of its path")),
    )
    def check(direction, stood, over, reach, reached, speed, fast, variant):
        rec = {
            "simulated": True,
            "stood_fraction": stood,
            "overload_ids": over,
            "reach": reach,
            "reached": reached,
            "drift": 30.0,
            tune._key(direction): speed,
            "max_joint_speed_deg_s": fast,
            "variant_error": variant,
        }
        why = tune.rejections(rec, direction)
        assert tune.feasible(rec, direction) is (not why), (rec, why)

    check()

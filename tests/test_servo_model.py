"""The simulated AX-12A (issue 36 items 1, 2, 8): the law the simulator steps is the actuator
module's, the supply changes the lag, the legacy servo is the one of before, and the options
refuse bad values in one line."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import data_file

mujoco = pytest.importorskip("mujoco", reason="the sim extra (mujoco) is not installed")

OFFICIAL = "motions/bio_prm_humanoidtypea_en.mtn"


def test_the_simulators_duty_is_the_laws(robot):
    """DutyLaw (the table the simulator looks up every step) gives actuator.duty of the quantised
    error, with the goal the controller wrote latency_s before."""
    from bioloidctl import actuator as A
    from bioloidctl.sim.servo import DutyLaw

    n = len(robot.motor_ids)
    rng = np.random.default_rng(3)
    K = 40
    target = rng.uniform(-60, 60, (K, n))
    slope = rng.choice([16.0, 32.0, 64.0, 128.0], (K, n))
    act = A.AX12A.with_values(latency_s=0.017)
    h, dt = 0.004, 0.008
    qadr = np.arange(7, 7 + n)
    law = DutyLaw(act, target, slope, dt, h, 2 * K, qadr, np.arange(n))
    qpos = np.zeros(7 + n)
    ctrl = np.zeros(n)
    apply = law.stepper(qpos, ctrl)
    u = math.radians(A.UNIT_DEG)
    for j in range(2 * K):
        q = rng.uniform(-1.5, 1.5, n)
        qpos[7:] = q
        apply(j)
        k = max(0, math.floor((j * h - 0.017) / dt + 1e-9))
        e = np.rint(np.radians(target[k]) / u) - np.rint(q / u)
        np.testing.assert_allclose(ctrl, A.duty(e, act.margin, act.punch, slope[k], act.torque_limit), atol=1e-12)


def _page(cli, page, *extra):
    f = str(data_file(OFFICIAL))
    r = cli("sim", "motion", f, "--page", str(page), "--format", "json", *extra)
    assert r.code == 0, r.err
    return json.loads(r.out)


def test_the_supply_changes_the_lag_of_the_walk(cli):
    """Page 32 on a recharge-ready battery lags more than on a full one (issue 36 item 2), and
    every report says the supply and the servo model."""
    low = _page(cli, 32, "--supply", "10")
    full = _page(cli, 32, "--supply", "12.6")
    assert low["supply_v"] == 10.0 and full["supply_v"] == 12.6 and low["actuator"] == "AX-12A (datasheet)"
    assert low["lag_deg"] > 1.04 * full["lag_deg"], (low["lag_deg"], full["lag_deg"])
    assert low["lag_max_deg"] > full["lag_max_deg"]
    assert not low["fell"] and not full["fell"]
    default = _page(cli, 31)
    assert default["supply_v"] == 11.1


def test_legacy_is_the_servo_of_before(cli):
    """--actuator legacy --supply 12: the position servo the table was measured with before issue
    36 (page 32 travelled 304, 17 mm then, tilting 18.1°)."""
    rep = _page(cli, 32, "--loops", "3", "--actuator", "legacy", "--supply", "12")
    assert rep["actuator"] == "legacy"
    assert rep["travel_mm"][0] == pytest.approx(304, abs=3) and rep["travel_mm"][1] == pytest.approx(17, abs=3)
    assert rep["max_tilt_deg"] == pytest.approx(18.1, abs=0.3)


def test_a_parameter_file_reaches_the_physics(cli, tmp_path):
    """--actuator FILE: a weaker servo (half the drive) lags more than the built-in one; the MJCF
    carries its numbers."""
    from bioloidctl import actuator as A

    weak = A.AX12A.with_values(resistance_ohm=2 * A.AX12A.resistance_ohm, name="weak")
    p = tmp_path / "weak.json"
    p.write_text(A.dumps(weak))
    rep = _page(cli, 32, "--actuator", str(p))
    base = _page(cli, 32)
    assert rep["actuator"] == "weak" and rep["lag_deg"] > 1.2 * base["lag_deg"]
    r = cli("convert", "-o", str(tmp_path / "robot.xml"), "--actuator", str(p), "--supply", "12")
    assert r.code == 0, r.err
    out = json.loads(r.out)
    assert out["supply_v"] == 12.0 and out["actuator"] == "weak"
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "robot.xml"))
    assert m.numeric("ax12_resistance_ohm").data[0] == pytest.approx(weak.resistance_ohm)
    assert m.numeric("supply_v").data[0] == 12.0
    a = m.actuator(0)
    assert a.forcerange[1] == pytest.approx(weak.drive_nm_per_v * 12.0)


@pytest.mark.parametrize(
    "cmd",
    [
        ("sim", "pose", "--seconds", "0.1"),
        ("sim", "motion", "@official", "--page", "31"),
        ("walk", "--steps", "2", "--format", "summary"),
        ("walk", "tune", "--trials", "1"),
        ("convert", "-o", "@tmp/robot.xml"),
    ],
)
@pytest.mark.parametrize(
    ("opt", "value", "says"),
    [
        ("--supply", "20", "--supply"),
        ("--supply", "nan", "--supply"),
        ("--supply", "volts", "--supply"),
        ("--actuator", "@missing", "--actuator"),
        ("--actuator", "@bad", "--actuator"),
    ],
)
def test_bad_supplies_and_actuators_are_refused_in_one_line(cli, tmp_path, cmd, opt, value, says):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"parameters": {"kt": -1}}))
    subst = {
        "@official": str(data_file(OFFICIAL)),
        "@tmp/robot.xml": str(tmp_path / "robot.xml"),
        "@missing": str(tmp_path / "missing.json"),
        "@bad": str(bad),
    }
    args = [subst.get(a, a) for a in (*cmd, opt, value)]
    r = cli(*args)
    assert r.code == 2, (args, r.err)
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and says in lines[0] and "Traceback" not in r.err, r.err
    assert not (tmp_path / "robot.xml").exists()


def test_randomised_runs_draw_the_servo_within_its_sources(robot):
    from bioloidctl import actuator as A
    from bioloidctl.sim.randomize import draw, effective

    rng = np.random.default_rng(0)
    ps = [draw(rng, 20) for _ in range(200)]
    sup = np.array([p.supply_v for p in ps])
    lat = np.array([p.latency_s for p in ps])
    cou = np.array([p.coulomb_nm for p in ps])
    assert 10.0 <= sup.min() and sup.max() <= 12.6 and sup.max() - sup.min() > 2.0
    assert 0.017 <= lat.min() and lat.max() <= 0.050
    lo, hi = A.SPECS["coulomb_nm"].range
    assert lo <= cou.min() and cou.max() <= hi
    fixed = A.drive_for(None, 12.0)
    assert {draw(rng, 20, drive=fixed).supply_v for _ in range(5)} == {12.0}
    act, v = effective(A.DEFAULT_DRIVE, ps[0])
    assert v == ps[0].supply_v and act.latency_s == ps[0].latency_s and act.coulomb_nm == ps[0].coulomb_nm
    # a parameter a file says was identified is drawn near its value
    ident = A.loads(json.dumps({"kind": "identified", "parameters": {"coulomb_nm": 0.04}}))
    near = [draw(rng, 20, drive=A.Drive(ident)).coulomb_nm for _ in range(50)]
    assert 0.03 <= min(near) and max(near) <= 0.05


def test_the_walk_says_the_servos_it_is_meant_for(cli):
    """walk --supply/--actuator: the summary says the servos and their no-load speed on that
    supply (what its fastest joint reads against)."""
    r = cli("walk", "--steps", "2", "--format", "summary", "--supply", "10")
    assert r.code == 0, r.err
    s = json.loads(r.out)
    assert s["supply_v"] == 10.0 and s["actuator"] == "AX-12A (datasheet)"
    assert s["no_load_speed_deg_s"] == pytest.approx(294, abs=1)
    legacy = json.loads(cli("walk", "--steps", "2", "--format", "summary", "--actuator", "legacy").out)
    assert legacy["actuator"] == "legacy" and legacy["no_load_speed_deg_s"] == pytest.approx(354 * 11.1 / 12, abs=0.1)


def test_the_walk_report_says_when_a_joint_is_commanded_past_the_no_load_speed():
    """report.md's fastest-joint row: against the no-load speed on the walk's supply, and, past
    it, that the servo lags and what the generator bounds (page 32's 413°/s)."""
    from bioloidctl.gait.report import _no_load

    s = {"no_load_speed_deg_s": 327.1, "supply_v": 11.1, "max_joint_speed_deg_s": 351.0}
    lags = "; faster, the servo lags its goal: the bound is page 32's 413 °/s"
    assert _no_load(s) == "AX-12A unloaded: 327 °/s at 11.1 V" + lags
    assert _no_load({**s, "max_joint_speed_deg_s": 300.0}) == "AX-12A unloaded: 327 °/s at 11.1 V"
    assert _no_load({"max_joint_speed_deg_s": 300.0}) == "AX-12A: 354 °/s at 12 V"

"""The GS-12 gyro and the kit's balance (issue 38): the sensor as the CM-510's ADC reads it, the
task's calibration and offsets, the gyro file, and the balance in the simulation and the tuner."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bioloidctl import gyro as G
from bioloidctl.errors import UsageError
from conftest import ROOT, data_file

EXAMPLES = ROOT / "examples" / "gyro"


# -- the sensor -----------------------------------------------------------------------------------
def test_the_reading_follows_the_gs12_table():
    """At rest about 250; ±300 °/s at 455/45 (the e-manual's output table): 300/205 °/s a count.
    Counts rise as the trunk pitches backward (X) and as its left side rises (Y)."""
    s = G.Sensor()
    assert s.deg_s_per_count == pytest.approx(1.463, abs=1e-3)
    np.testing.assert_array_equal(G.counts([0.0, 0.0]), [250, 250])
    np.testing.assert_array_equal(G.counts([-300.0, 300.0]), [455, 455])
    np.testing.assert_array_equal(G.counts([300.0, -300.0]), [45, 45])
    assert G.output_range() == pytest.approx((45.0, 455.0))
    # beyond the range the output is held at the table's ends, noise or not
    np.testing.assert_array_equal(G.counts([-1000.0, 1000.0], noise=np.array([3.0, 3.0])), [455, 455])
    np.testing.assert_array_equal(G.counts([1000.0, -1000.0], noise=np.array([-3.0, -3.0])), [45, 45])
    # and a sensor whose span exceeds the ADC's is held in the ADC's 0…1023
    wide = G.Sensor(deg_s_per_count=0.1, range_deg_s=5000.0)
    np.testing.assert_array_equal(G.counts([-400.0, 400.0], wide), [1023, 1023])
    np.testing.assert_array_equal(G.counts([400.0, -400.0], wide), [0, 0])


@settings(max_examples=200, deadline=None)
@given(st.floats(-299.0, 299.0), st.floats(-299.0, 299.0), st.floats(-0.49, 0.49))
def test_within_its_range_a_reading_is_the_rate_through_the_scale(fb, rl, noise):
    s = G.Sensor()
    got = G.counts([fb, rl], s, np.array([noise, noise]))
    want = np.rint(250.0 + np.array([-fb, rl]) / s.deg_s_per_count + noise)
    np.testing.assert_array_equal(got, want)
    assert np.all(np.abs(got - (250.0 + np.array([-fb, rl]) / s.deg_s_per_count)) <= 1.0)


def test_the_calibration_averages_and_finds_no_gyro_outside_230_270():
    centre, found = G.calibrate(np.full((10, 2), 250))
    assert found and centre.tolist() == [250, 250]
    centre, found = G.calibrate(np.array([[249, 251]] * 5 + [[250, 252]] * 5))
    assert centre.tolist() == [249, 251]  # the remainder dropped, as the task's division does
    assert G.calibrate(np.full((10, 2), 230))[1] and G.calibrate(np.full((10, 2), 270))[1]
    assert not G.calibrate(np.full((10, 2), 229))[1]
    assert not G.calibrate(np.array([[250, 271]] * 10))[1]  # either axis out: no gyro
    assert not G.calibrate(np.zeros((10, 2)))[1]  # nothing on the ports


# -- the stock balance ----------------------------------------------------------------------------
@settings(max_examples=300, deadline=None)
@given(st.integers(-250, 250), st.integers(-250, 250))
def test_the_stock_offsets_are_the_tasks_integer_arithmetic(g_fb, g_rl):
    """knee = 4·g_fb/54 and hip roll = 4·g_rl/40 in the task's integer division (toward zero);
    ankle pitch 3 × knee, ankle roll −2 × hip roll; the left leg's pitch joints mirrored."""
    knee = int(4 * g_fb / 54)
    hip = int(4 * g_rl / 40)
    want = {13: knee, 14: -knee, 15: 3 * knee, 16: -3 * knee, 9: hip, 10: hip, 17: -2 * hip, 18: -2 * hip}
    got = dict(zip(G.STOCK.ids, G.offsets([g_fb, g_rl], G.STOCK)))
    assert got == want


def test_the_stock_gains_in_physical_terms():
    """≈ 0.015 s (knee), 0.045 s (ankle pitch), 0.020 s (hip roll), 0.040 s (ankle roll) of joint
    offset per °/s of body rate (../shared/docs/gyro.md)."""
    s = G.seconds_per_deg_s(G.STOCK)
    assert s[13] == pytest.approx(0.0148, abs=2e-4) and s[14] == pytest.approx(-s[13])
    assert s[15] == pytest.approx(0.0445, abs=2e-4)
    assert s[9] == pytest.approx(0.0200, abs=2e-4) and s[17] == pytest.approx(-0.0400, abs=2e-4)
    assert set(G.STOCK.ids) == {9, 10, 13, 14, 15, 16, 17, 18}
    # a small rate is below the integer division's step: no offset (the knee's below 13.5 counts)
    assert not G.offsets([13, 9], G.STOCK).any() and G.offsets([14, 10], G.STOCK).any()


def test_the_stock_offsets_oppose_the_rate_kinematically(robot):
    """The mount's signs are the ones for which the task's offsets turn the trunk against its rate
    with both feet down (the tutorial: the servos move opposite to the tilt): pitching forward
    (about +left) the offsets pitch it back, rolling about +front they roll it back."""
    from bioloidctl.kinematics import tree_of
    from bioloidctl.model import pose as posemod

    tree = tree_of(robot)
    ids = list(robot.motor_ids)
    q0 = posemod.named_pose(robot, "init")
    R0 = tree.parts[0].T[:3, :3]
    front, up = R0.T @ [1.0, 0.0, 0.0], R0.T @ [0.0, 0.0, 1.0]
    left = np.cross(up, front)

    def turn(rate_deg_s, foot):  # the trunk's rotation relative to the foot (about front, left), °
        c = G.counts(rate_deg_s) - 250
        q = q0.copy()
        for i, u in zip(G.STOCK.ids, G.offsets(c, G.STOCK)):
            q[ids.index(i)] += u * G.UNIT_DEG
        Ta = tree.relative(["torso"], np.radians(q0)[None], relative_to=foot)["torso"][1][0]
        Tb = tree.relative(["torso"], np.radians(q)[None], relative_to=foot)["torso"][1][0]
        R = Ta[:3, :3].T @ Tb[:3, :3]
        w = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
        return np.degrees([w @ front, w @ left])

    for foot in ("r_foot", "l_foot"):
        d_front, d_left = turn([100.0, 0.0], foot)  # pitching forward at 100 °/s
        assert d_left < -1.0 and abs(d_front) < 0.1
        d_front, d_left = turn([0.0, 100.0], foot)  # rolling about +front (the left side rising)
        assert d_front < -1.0 and abs(d_left) < 0.1


# -- the file -------------------------------------------------------------------------------------
def test_the_gyro_files_round_trip_and_the_examples_load():
    assert G.loads(G.dumps(G.STOCK)) == G.STOCK
    assert G.load(str(EXAMPLES / "stock.json")) == G.STOCK
    op3 = G.load(str(EXAMPLES / "op3-like.json"))
    assert op3.filter_alpha == 0.4 and op3.interval_s == 0.008 and op3.rounding == "nearest"
    assert set(op3.ids) == set(G.STOCK.ids) and G.shape_of(op3) is None
    s = G.seconds_per_deg_s(op3)  # OP3's gains in this robot's units: 0.05 × gain s
    assert s[13] == pytest.approx(0.015, abs=1e-4) and s[15] == pytest.approx(0.045, abs=1e-4)
    assert s[9] == pytest.approx(0.025, abs=1e-4) and s[17] == pytest.approx(-0.05, abs=1e-4)
    obj = G.to_dict(G.STOCK)
    assert obj["terms"]["knee"]["gain"] == "4/54" and obj["task_program"][0].startswith("knee = g_fb × 4/54")
    assert G.resolve("off") is None and G.resolve("stock") is G.STOCK
    assert G.resolve(str(EXAMPLES / "stock.json")) == G.STOCK


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"shape": 1}, "unknown key 'shape'"),
        ({"terms": {"knee": {"axis": "up", "gain": 1}}}, "terms.knee: axis 'up'"),
        ({"terms": {"knee": {"axis": "fb", "gain": "4/0"}}}, "terms.knee: gain '4/0'"),
        ({"joints": {"5": {"term": "knee", "times": 1}}}, "joints.5: id 5"),
        ({"joints": {"13": {"term": "ankle", "times": 1}}}, "joints.13: no term 'ankle'"),
        ({"interval_s": 0.001}, "interval_s"),
        ({"rounding": "floor"}, "rounding 'floor'"),
        ({"sensor": {"fb_sign": 0}}, "sensor: fb_sign"),
        ({"sensor": {"centre": 250}}, "unknown key 'centre'"),
        ({"calibration": {"accept": [270, 230]}}, "low above high"),
        ({"format": "bioloidctl-actuator"}, "format"),
    ],
)
def test_a_bad_gyro_file_is_one_line_naming_the_key(change, words):
    obj = G.to_dict(G.STOCK) | change
    with pytest.raises(UsageError) as exc:
        G.loads(json.dumps(obj), "g.json")
    msg = str(exc.value)
    assert msg.startswith("g.json") and words in msg and "\n" not in msg


def _stock_with(**terms) -> dict:
    obj = G.to_dict(G.STOCK)
    obj["terms"] = {**obj["terms"], **terms}
    return obj


@pytest.mark.parametrize(
    ("obj", "words"),
    [
        # what the file says against what its gains do (issue 38 review: task_program was never read)
        (_stock_with(knee={"axis": "fb", "gain": "4/18"}), "task_program: line 1 says 'knee = g_fb × 4/54"),
        (G.to_dict(G.STOCK) | {"task_program": ["knee"]}, "task_program: line 1 says 'knee'"),
        (G.to_dict(G.STOCK) | {"seconds_per_deg_s": {"13": 1}}, "seconds_per_deg_s: must name the joints' ids"),
        (
            G.to_dict(G.STOCK) | {"seconds_per_deg_s": {**G.to_dict(G.STOCK)["seconds_per_deg_s"], "15": 0.5}},
            "seconds_per_deg_s: id 15: 0.5",
        ),
        # gains bounded as walk tune --tune-gyro bounds them
        ({k: v for k, v in _stock_with(knee={"axis": "fb", "gain": 5}).items() if k != "task_program"}, "joints.13"),
        ({k: v for k, v in _stock_with(knee={"axis": "fb", "gain": "1e300"}).items()}, "terms.knee"),
        # one id twice (13 and 013), a term no joint uses
        (
            G.to_dict(G.STOCK) | {"joints": G.to_dict(G.STOCK)["joints"] | {"013": {"term": "knee", "times": 1}}},
            "joints: id 13 given twice",
        ),
        (_stock_with(spare={"axis": "fb", "gain": 0}), "terms.spare: no joint uses"),
    ],
)
def test_a_gyro_file_says_what_its_gains_do(obj, words):
    with pytest.raises(UsageError) as exc:
        G.loads(json.dumps(obj), "g.json")
    assert str(exc.value).startswith("g.json") and words in str(exc.value) and "\n" not in str(exc.value)


def test_a_gyro_file_of_duplicate_keys_nan_or_deep_nesting_is_one_line():
    for text, words in [
        ('{"interval_s": 0.01, "interval_s": 0.02}', "key 'interval_s' is given twice in one object"),
        ("[" * 100000, "nested too deep"),
        ('{"interval_s": ' + "1" * 5000 + "}", "a number too long to read"),  # was exit 70
        (json.dumps(G.to_dict(G.STOCK)).replace('"times": 3', '"times": NaN'), "joints.15: times: nan"),
        (json.dumps(G.to_dict(G.STOCK) | {"filter_alpha": 0}), "filter_alpha"),
        (json.dumps(G.to_dict(G.STOCK) | {"interval_s": -1}), "interval_s"),
    ]:
        with pytest.raises(UsageError) as exc:
            G.loads(text, "g.json")
        assert words in str(exc.value), text[:80]
    # the examples and what walk tune writes still read
    for f in EXAMPLES.glob("*.json"):
        G.load(str(f))
    b = G.stock_shape({k: v[2] for k, v in G.GAIN_KNOBS.items() if "div" not in k} | {"gyro_knee_div": 18})
    assert G.loads(G.dumps(b)) == b  # the tuner's strongest gains are a file's


_JSON = st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=5),
    lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=5), kids, max_size=3),
    max_leaves=8,
)


@settings(max_examples=300, deadline=None)
@given(
    key=st.sampled_from(
        ["interval_s", "filter_alpha", "rounding", "terms", "joints", "sensor", "calibration", "pages", "name"]
        + ["task_program", "seconds_per_deg_s", "format", "version", "extra"]
    ),
    value=_JSON,
    sub=st.sampled_from([None, "knee", "13", "hip_roll"]),
)
def test_a_malformed_gyro_file_is_a_usage_error_never_a_crash(tmp_path_factory, key, value, sub):
    """Any value at any key (or inside a term or a joint): the CLI's reader (``--gyro FILE``)
    gives a balance or one UsageError line naming the file: exit 2, never a traceback (70)."""
    from bioloidctl.cli import options as opt

    obj = G.to_dict(G.STOCK)
    if sub in ("knee", "hip_roll"):
        obj["terms"][sub] = value
    elif sub == "13":
        obj["joints"]["13"] = value
    else:
        obj[key] = value
    p = tmp_path_factory.mktemp("g") / "g.json"
    p.write_text(json.dumps(obj))
    try:
        b = opt.balance(str(p))
    except UsageError as exc:
        assert exc.exit_code == 2 and "\n" not in str(exc) and str(exc).startswith(f"--gyro {p}")
    else:
        assert isinstance(b, G.Balance)


def test_a_gyro_file_that_is_not_a_file_is_one_line(tmp_path):
    import os

    from bioloidctl.cli import options as opt

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for p, words in [(fifo, "FIFO"), ("/dev/zero", "not a file")]:
        with pytest.raises(UsageError, match=words):
            opt.balance(str(p))


def test_a_bad_gyro_option_is_one_line(tmp_path):
    with pytest.raises(UsageError, match="neither off, stock nor a gyro file"):
        G.resolve("nope.json")
    p = tmp_path / "params.json"
    p.write_text(json.dumps({"params": {"period_s": 0.3}}))
    with pytest.raises(UsageError, match="without a gyro entry"):
        G.resolve(str(p))
    p.write_text(json.dumps({"params": {"period_s": 0.3}, "gyro": G.to_dict(G.STOCK)}))
    assert G.resolve(str(p)) == G.STOCK  # what walk tune --gyro writes reads back


def test_the_stock_shape_with_other_gains():
    assert G.shape_of(G.STOCK) == {k: v[0] for k, v in G.GAIN_KNOBS.items()}
    b = G.stock_shape({"gyro_knee_div": 27, "gyro_ankle_roll_times": 0})
    assert G.offsets([27, 40], b).tolist() == [4, -4, 12, -12, 4, 4, 0, 0]
    assert G.shape_of(b)["gyro_knee_div"] == 27 and b.name == "stock, tuned"
    assert G.stock_shape({}) == G.STOCK
    with pytest.raises(UsageError, match="gyro_knee_div"):
        G.stock_shape({"gyro_knee_div": 5})
    assert "joint offset 17 = 0 × hip_roll" in G.task_lines(b)


# -- in the simulation ----------------------------------------------------------------------------
def _mujoco():
    return pytest.importorskip("mujoco", reason="the sim extra (mujoco) is not installed")


@pytest.fixture(scope="module")
def sim(robot):
    _mujoco()
    from bioloidctl.sim import build

    return build(robot)


@pytest.fixture(scope="module")
def walk_job(robot):
    """A short walk of the library's (4 steps) as pages, then a 0.5 s hold after them."""
    _mujoco()
    from bioloidctl.gait import tune
    from bioloidctl.gait.walk import WalkParams
    from bioloidctl.sim import jobs

    m, _ = tune.walk_motion(robot, WalkParams(steps=4), 4)
    return jobs.motion_job(robot, m, 1, hold_s=0.5, start="stand", source="walk", from_="first")


def test_the_stock_balance_offsets_the_tasks_ids_by_the_tasks_offsets(robot, sim, walk_job):
    """Issue 38's "done when": with the stock balance the goals of ids 9, 10 and 13–18 differ from
    the page's by the task's offsets (each the stock law of the latest callback's readings, the
    callbacks every 10 ms), no other id's do, and after the pages (the player stopped) the goals
    keep the last offsets written."""
    from bioloidctl.sim import jobs

    res = jobs.run(robot, walk_job, sim, balance=G.STOCK)
    rep = res.report["balance"]
    assert rep["name"] == "stock" and rep["gyro"] == "found"
    task = res.task
    diff = res.target_deg - res.page_target_deg
    ids = list(robot.motor_ids)
    others = [j for j, i in enumerate(ids) if i not in G.STOCK.ids]
    assert not diff[:, others].any()
    cols = [ids.index(i) for i in res.balance_ids]
    np.testing.assert_allclose(diff[:, cols], res.balance_units * G.UNIT_DEG, atol=1e-12)
    assert np.abs(res.balance_units).max() >= 1  # the walk's rates reach the offsets
    # every callback's offsets are the stock law of its readings less the centres
    c = np.array(task.log_counts)
    np.testing.assert_array_equal(np.array(task.log_offsets), G.offsets(c - task.centre, G.STOCK))
    np.testing.assert_allclose(np.diff(task.log_t), 0.010, atol=1e-9)
    # each tick's offsets: the latest callback run before the tick, while the pages play
    cb_steps = np.nonzero(task.cb_step)[0]
    nsub = round(0.008 / sim.model.opt.timestep)
    playing = walk_job.playing
    for k in range(len(playing)):
        if not playing[k]:
            continue
        before = np.nonzero(cb_steps < k * nsub)[0]
        want = np.zeros(len(G.STOCK.ids)) if not len(before) else np.array(task.log_offsets[before[-1]])
        np.testing.assert_array_equal(res.balance_units[k], want)
    last = np.nonzero(playing)[0][-1]
    assert not playing[-1] and (res.balance_units[last:] == res.balance_units[last]).all()
    # the report's largest offsets per id
    for i, col in zip(res.balance_ids, range(len(res.balance_ids))):
        assert rep["max_offset_units"][str(i)] == np.abs(res.balance_units[:, col]).max()
    # the JSON Lines carry them, and the ADC's counts
    rec = res.records()[len(res.t_s) // 2]
    assert set(rec["balance_units"]) == {str(i) for i in G.STOCK.ids} and set(rec["gyro_adc"]) == {"x", "y"}


def test_without_a_balance_the_goals_are_the_pages(robot, sim, walk_job):
    from bioloidctl.sim import jobs

    res = jobs.run(robot, walk_job, sim)
    assert res.report["balance"] == {"name": "off"} and res.balance_units is None
    np.testing.assert_array_equal(res.target_deg, walk_job.target_deg)
    assert "balance_units" not in res.records()[0] and "gyro_adc" in res.records()[0]


def test_no_gyro_leaves_the_balance_off(robot, sim, walk_job):
    """A centre outside 230–270 at the calibration (a gyro that is not there, or a robot moved
    while it calibrated): the task does not balance."""
    from bioloidctl.sim import jobs

    off = dataclasses.replace(G.STOCK, name="moved", sensor=dataclasses.replace(G.STOCK.sensor, centre_counts=200.0))
    res = jobs.run(robot, walk_job, sim, balance=off)
    assert res.report["balance"]["gyro"] == "no gyro"
    assert not res.balance_units.any()
    np.testing.assert_array_equal(res.target_deg, walk_job.target_deg)


def test_the_task_balances_only_the_pages_it_names(robot, sim, walk_job):
    """A balance with ``pages`` (the task's UseGyro true there) writes no offset on other pages."""
    from bioloidctl.sim import jobs

    other = dataclasses.replace(G.STOCK, pages=((200, 255),))  # the walk plays pages from 1
    res = jobs.run(robot, walk_job, sim, balance=other)
    assert res.report["balance"]["gyro"] == "found" and not res.balance_units.any()
    walking = G.load(str(EXAMPLES / "stock-walking.json"))
    assert walking.pages == ((31, 224),) and walking.balances([30, 31, 224, 225]).tolist() == [0, 1, 1, 0]
    assert G.STOCK.balances([0, 255]).all()
    with pytest.raises(UsageError, match="pages"):
        G.loads(json.dumps(G.to_dict(G.STOCK) | {"pages": [[40, 30]]}))


def _site_rate(sim, imu_gyro):
    """The trunk's rate (rad/s) in the gs12 site's axes (front, left, up) from the IMU's (the
    torso's axes)."""
    mujoco = _mujoco()
    q = sim.model.site("gs12").quat
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, q)
    return np.asarray(imu_gyro) @ R.reshape(3, 3)


@pytest.mark.parametrize(
    "sensor",
    [
        G.Sensor(noise_counts=0.0, range_deg_s=50.0),  # the output's span: held at 250 ± 34 counts
        G.Sensor(noise_counts=0.0, deg_s_per_count=0.25, range_deg_s=5000.0),  # beyond the ADC: 0…1023
    ],
)
def test_the_counts_in_the_json_lines_follow_the_trunks_rate(robot, sim, sensor):
    """Falling on its face (both ankles pitched 40°) the trunk turns at up to ~400 °/s: every
    tick's ``gyro_adc`` is the rate at the GS-12's site through the scale, held in the output's
    span and the ADC's range (and some ticks are held)."""
    from bioloidctl.model import pose as posemod
    from bioloidctl.sim import jobs

    ids = list(robot.motor_ids)
    q = posemod.named_pose(robot, "init")
    q[ids.index(15)] += 40
    q[ids.index(16)] -= 40
    bal = dataclasses.replace(G.STOCK, sensor=sensor)
    res = jobs.run(robot, jobs.pose_job(robot, q, 1.0), sim, balance=bal)
    assert res.report["fell"]
    recs = res.records()
    got = np.array([[r["gyro_adc"]["x"], r["gyro_adc"]["y"]] for r in recs])
    w = np.degrees(_site_rate(sim, [r["imu"]["gyro_rad_s"] for r in recs]))
    rate = np.stack([w[:, 1], w[:, 0]], axis=1)  # about left (X), about front (Y)
    lo, hi = G.output_range(sensor)
    want = np.clip(np.rint(np.clip(250 + np.array([-1, 1]) * rate / sensor.deg_s_per_count, lo, hi)), 0, 1023)
    np.testing.assert_array_equal(got, want)
    held = (got == max(lo, 0)) | (got == min(round(hi), 1023))
    assert held[:, 0].any()
    assert res.report["gyro_adc_counts"]["x"] == [int(got[:, 0].min()), int(got[:, 0].max())]


def test_the_counts_carry_the_sensors_noise_about_the_rate(robot, sim):
    """Standing (the default sensor, σ 1 count): each tick's ``gyro_adc`` is the site's rate
    through the scale plus white noise of about σ, whole counts about the 250 centre."""
    from bioloidctl.model import pose as posemod
    from bioloidctl.sim import jobs

    res = jobs.run(robot, jobs.pose_job(robot, posemod.named_pose(robot, "init"), 2.0), sim, balance=G.STOCK)
    assert not res.report["fell"]
    recs = res.records()
    got = np.array([[r["gyro_adc"]["x"], r["gyro_adc"]["y"]] for r in recs], dtype=float)
    w = np.degrees(_site_rate(sim, [r["imu"]["gyro_rad_s"] for r in recs]))
    s = G.STOCK.sensor
    ideal = 250 + np.stack([-w[:, 1], w[:, 0]], axis=1) / s.deg_s_per_count
    resid = got - ideal
    assert len(resid) >= 200 and np.abs(resid.mean(axis=0)).max() < 0.25
    # noise σ and rounding's 1/12 count²: sqrt(1 + 1/12) ≈ 1.04
    np.testing.assert_allclose(resid.std(axis=0), np.hypot(s.noise_counts, 12**-0.5), rtol=0.2)
    assert np.abs(resid).max() < 6 * s.noise_counts


def test_a_gyro_mounted_the_other_way_round_topples_the_robot(robot, sim):
    """The stock signs damp a push; with the front/back axis reversed the same offsets push the
    trunk the way it turns, and a kick a standing robot takes without the gyro topples it."""
    from bioloidctl.model import pose as posemod
    from bioloidctl.sim import jobs
    from bioloidctl.sim.randomize import Perturbation

    job = jobs.pose_job(robot, posemod.named_pose(robot, "init"), 2.5)
    kick = Perturbation(0.7, 1.0, 1.0, 1.0, (1.0,) * (sim.model.nbody - 1), (0.3, 0.0), 1.0)
    reversed_ = dataclasses.replace(G.STOCK, sensor=dataclasses.replace(G.STOCK.sensor, fb_sign=1))
    off = jobs.run(robot, job, sim, perturb=kick).report
    stock = jobs.run(robot, job, sim, perturb=kick, balance=G.STOCK).report
    wrong = jobs.run(robot, job, sim, perturb=kick, balance=reversed_).report
    assert not off["fell"] and not stock["fell"] and wrong["fell"]
    assert stock["max_tilt_deg"] <= off["max_tilt_deg"]


def test_randomised_runs_run_the_balance(robot, sim):
    from bioloidctl.model import pose as posemod
    from bioloidctl.sim import jobs

    job = jobs.pose_job(robot, posemod.named_pose(robot, "init"), 0.5)
    rz = jobs.randomized(robot, job, 2, 0, 0.2, True, sm=sim, balance=G.STOCK)
    assert rz["balance"] == "stock" and rz["runs"] == 2 and rz["failed_runs"] == 0
    assert jobs.randomized(robot, job, 1, 0, 0.0, True, sm=sim)["balance"] == "off"


def _kicked(cli, mtn, page: int, gyro: str, loops: str, runs: int = 8, seed: int = 0) -> dict:
    r = cli("sim", "motion", str(mtn), "--page", str(page), "--loops", loops, "--randomize", str(runs),
            "--seed", str(seed), "--push", "0.3", "--gyro", gyro, "--format", "json")  # fmt: skip
    assert r.code == 0, r.err
    rep = json.loads(r.out)
    assert rep["randomized"]["runs"] == runs and rep["randomized"]["balance"] == gyro
    return rep


def _stood(rep: dict) -> int:
    return round(rep["randomized"]["stood_fraction"] * rep["randomized"]["runs"])


def _balanced(stock: dict) -> None:
    assert not stock["fell"] and stock["balance"]["gyro"] == "found"
    assert max(stock["balance"]["max_offset_units"].values()) >= 1
    assert set(stock["balance"]["max_offset_units"]) == {str(i) for i in G.STOCK.ids}


def test_page_32_stands_at_least_as_often_with_the_stock_balance(cli):
    """Issue 38's "done when": under ``--randomize 8 --push 0.3`` (0.3 m/s kicks, the same seed,
    the same draws) ROBOTIS' page 32 (3 loops) stands in at least as many of the 8 runs with
    ``--gyro stock`` as with ``--gyro off``, and the balance ran (offsets written on the task's ids)."""
    _mujoco()
    mtn = data_file("motions/bio_prm_humanoidtypea_en.mtn")
    off, stock = (_kicked(cli, mtn, 32, g, "3") for g in ("off", "stock"))
    assert _stood(stock) >= _stood(off), (_stood(off), _stood(stock))
    _balanced(stock)


def test_the_default_walk_with_the_stock_balance_is_as_the_docs_say(cli, tmp_path):
    """Issue 38's "done when", its other branch: the docs show where the balance harms and why.
    The default walk (``walk -o walk.mtn``, page 1; session 17's, issue 36 item 7) stands in at
    least as many of 40 kicked runs (``--seed 1``) with ``--gyro stock`` as without, but under
    ``--randomize 8 --push 0.3`` (``--seed 0``) it loses one run to the balance, 7 of 8 against 8:
    docs/simulation.md, *The default walk*, says which run and why (the balance brakes the kicked
    body while the pages keep stepping). It fails when either count changes: measure again and
    say so there."""
    _mujoco()
    mtn = tmp_path / "walk.mtn"
    r = cli("walk", "-o", str(mtn))
    assert r.code == 0, r.err
    off, stock = (_kicked(cli, mtn, 1, g, "1") for g in ("off", "stock"))
    assert (_stood(off), _stood(stock)) == (8, 7)
    _balanced(stock)
    off, stock = (_kicked(cli, mtn, 1, g, "1", runs=40, seed=1) for g in ("off", "stock"))
    assert _stood(stock) >= _stood(off) and (_stood(off), _stood(stock)) == (38, 39)
    text = (ROOT / "docs" / "simulation.md").read_text(encoding="utf-8")
    assert "harms the default walk by one run**: 7 of 8 with it, 8 of 8 without" in text
    assert "in 39 of 40 kicked runs with it against 38 without" in text


# -- the command line -----------------------------------------------------------------------------
def test_sim_pose_and_motion_take_gyro(cli, tmp_path):
    _mujoco()
    r = cli("sim", "pose", "--pose", "init", "--seconds", "0.3", "--gyro", "stock", "--format", "json")
    assert r.code == 0, r.err
    rep = json.loads(r.out)
    assert rep["balance"]["name"] == "stock" and rep["balance"]["gyro"] == "found"
    assert set(rep["balance"]["max_offset_units"]) == {"9", "10", "13", "14", "15", "16", "17", "18"}
    assert "with the stock gyro balance" in rep["verdict"], rep["verdict"]  # the verdict says which ran
    r = cli("sim", "pose", "--pose", "init", "--seconds", "0.3", "--format", "json")
    assert r.code == 0 and "gyro balance" not in json.loads(r.out)["verdict"], r.err
    r = cli("sim", "pose", "--seconds", "0.3", "--gyro", "sideways")
    assert r.code == 2 and r.out == "" and r.err.count("\n") == 1 and "--gyro" in r.err
    bad = tmp_path / "g.json"
    bad.write_text(json.dumps(G.to_dict(G.STOCK) | {"interval_s": 0}))
    r = cli("sim", "motion", "nowhere.mtn", "--page", "1", "--gyro", str(bad))
    assert r.code == 2 and r.err.count("\n") == 1 and "interval_s" in r.err


def test_walk_tune_refuses_tune_gyro_on_another_shape(cli):
    pytest.importorskip("optuna", reason="the tune extra (optuna) is not installed")
    r = cli("walk", "tune", "--trials", "1", "--gyro", str(EXAMPLES / "op3-like.json"), "--tune-gyro")
    assert r.code == 2 and r.err.count("\n") == 1 and "--tune-gyro" in r.err


def test_the_parameters_file_holds_the_tuned_gains_apart(tmp_path):
    """walk tune --tune-gyro: the gains go under "gyro" (a gyro file, with the lines to type),
    the walk's knobs under "params" (what walk --params reads)."""
    from bioloidctl.gait import tune
    from bioloidctl.gait.walk import load_params

    best = {"params": {"period_s": 0.3, "gyro_knee_div": 30, "gyro_hip_roll_div": 60}, "speed_mm_s": 100.0}
    out = tune.params_file(best, "forward", G.STOCK)
    assert out["params"] == {"period_s": 0.3}
    b = G.from_dict(out["gyro"])
    assert G.shape_of(b) == {**G.shape_of(G.STOCK), "gyro_knee_div": 30, "gyro_hip_roll_div": 60}
    assert any("4/30" in ln for ln in out["gyro"]["task_program"])
    p = tmp_path / "params.json"
    p.write_text(json.dumps(out))
    assert load_params(p) == {"period_s": 0.3} and G.load(str(p)) == b
    assert "gyro" not in tune.params_file({"params": {"period_s": 0.3}}, "forward", None)
    assert tune.balance_for({"gyro_knee_div": 30}, None).terms[0].den == 30
    assert tune.balance_for({}, None) is None


def test_offsets_beyond_the_joint_limits_are_reported_not_clipped(robot, walk_job):
    """Issue 38 review: a balance's offsets that take a goal past the joint limits are sent as the
    task computes them (not clipped), and the report says so per id (ticks, the worst excess)
    and the CLI's summary warns. The robot here has the balance ids' limits narrowed to
    the span the page plays: the played goals stay within, the stock offsets go past."""
    from bioloidctl.sim import build, jobs
    from bioloidctl.sim.verdict import beyond_limits_text, tally

    _mujoco()
    ids = list(robot.motor_ids)
    span = {i: walk_job.target_deg[:, ids.index(i)] for i in G.STOCK.ids}
    narrow = robot.with_limits({i: (float(v.min()), float(v.max())) for i, v in span.items()})
    res = jobs.run(narrow, walk_job, build(narrow), force=True, balance=G.STOCK)  # (the key frames pass)
    past = res.report["balance"]["beyond_limits"]
    assert set(past) <= {str(i) for i in G.STOCK.ids} and past, past
    lim = narrow.limits_deg()
    for i, v in past.items():
        c = ids.index(int(i))
        q = res.target_deg[:, c]  # the goals written: page + offsets, unclipped
        excess = np.maximum(np.maximum(q - lim[c, 1], lim[c, 0] - q), 0)
        assert v["ticks"] == int((excess > 1e-9).sum()) and v["worst_deg"] == pytest.approx(excess.max(), abs=1e-3)
        assert excess.max() > 0  # not clipped at the limit
    said = beyond_limits_text(res.report)
    assert said.startswith(f"page {res.report['page']}: the balance's offsets took goals beyond the joint limits")
    assert "unclipped" in said and "with balance offsets beyond the joint limits" in tally([res.report])
    # the model's own limits: the stock balance on this walk stays within them
    ok = jobs.run(robot, walk_job, build(robot), balance=G.STOCK)
    assert ok.report["balance"]["beyond_limits"] == {} and beyond_limits_text(ok.report) is None

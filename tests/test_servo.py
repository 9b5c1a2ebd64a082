"""Dynamixel Protocol 1.0 codec, the simulated AX-12 bus, the bus client, safety, CLI."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from bioloidctl.errors import (
    JointLimitError,
    ServoError,
    ServoStatusError,
    ServoTimeoutError,
    UnsafeWriteError,
    UsageError,
)
from bioloidctl.servo import protocol as P
from bioloidctl.servo.bus import Bus
from bioloidctl.servo.clock import ManualClock
from bioloidctl.servo.control_table import register, speed_to_rpm
from bioloidctl.servo.guard import Guard
from bioloidctl.servo.pose import checked_goals, send_pose
from bioloidctl.servo.simulator import Faults, SimBus
from bioloidctl.servo.transport import SimTransport, open_transport, parse_ids
from conftest import first_line, need_module, stop

#: ROBOTIS' own client, the independent check of the emulator's Protocol 1.0
SDK = "ROBOTIS' DynamixelSDK, the independent Protocol 1.0 client: pip install dynamixel-sdk"


def test_golden_packet_from_the_manual():
    pkt = P.instruction(1, P.WRITE, [0x0C, 0x64, 0xAA])
    assert pkt == bytes.fromhex("FF FF 01 05 03 0C 64 AA DC")
    d = P.decode(pkt)
    assert (d.id, d.code, d.params) == (1, P.WRITE, bytes([0x0C, 0x64, 0xAA]))
    # the e-manual's status example: id 1, no error, 2 parameters
    st = P.status(1, 0, [0x20, 0x00])
    assert P.decode(st).params == b"\x20\x00"
    assert st[-1] == (~(1 + 4 + 0 + 0x20)) & 0xFF


@pytest.mark.parametrize(
    ("data", "msg"),
    [
        (bytes.fromhex("FF FF 01 05 03 0C 64 AA DD"), "checksum"),
        (bytes.fromhex("FF FE 01 05 03 0C 64 AA DC"), "header"),
        (bytes.fromhex("FF FF 01 06 03 0C 64 AA DC"), "length"),
        (bytes.fromhex("FF FF 01"), "too short"),
    ],
)
def test_strict_decode(data, msg):
    with pytest.raises(P.PacketError, match=msg):
        P.decode(data)


def test_stream_decoder_resynchronises():
    good1 = P.status(3, 0, [1, 2])
    good2 = P.status(4, 0, [])
    bad = bytearray(P.status(5, 0, [9]))
    bad[-1] ^= 0xFF
    noise = b"\x00\x13\xff\x42"
    stream = noise + bytes(bad) + good1 + b"\xff\xff\xff" + good2[2:] + P.status(6, 0, [7])[:5]
    dec = P.StreamDecoder()
    got = []
    for i in range(0, len(stream), 3):  # partial packets
        got += list(dec.feed(stream[i : i + 3]))
    assert [p.id for p in got] == [3, 4]
    got = list(dec.feed(P.status(6, 0, [7])[5:]))  # the partial one completes
    assert [p.id for p in got] == [6]
    assert dec.dropped > 0


def test_sync_write_is_62_bytes_for_18_servos():
    pkt = P.sync_write(30, {i: P.le16(512) for i in range(1, 19)})
    assert len(pkt) == 62
    assert pkt[2] == 0xFE and pkt[3] == (2 + 1) * 18 + 4 and pkt[4] == P.SYNC_WRITE


def test_control_table():
    assert register("goal_position").address == 30 and register("goal").size == 2
    assert register(43).name == "present_temperature"
    with pytest.raises(UsageError, match="unknown AX-12 register"):
        register("warp_drive")
    assert speed_to_rpm(0x400 | 100) == pytest.approx(-11.1)
    assert parse_ids("1-3,7") == [1, 2, 3, 7]
    with pytest.raises(UsageError):
        parse_ids("5-2")


# --- simulator rules -------------------------------------------------------------------------------


@pytest.fixture
def sim():
    """A bench bus: no joint limits (every goal 0…1023 goes), the registers that change a servo
    permitted where a test writes them; 18 simulated servos on an injected clock (a timeout costs
    no time)."""
    clock = ManualClock()
    bus = SimBus.with_ids(range(1, 19), clock=clock)
    return bus, Bus(SimTransport(bus, clock=clock), timeout=0.01, retries=0, guard=Guard.unlimited())


def raw(bus, servo_id: int, instr: int, params: bytes) -> P.Packet:
    """One instruction straight to the transport, past the guard (what a client without it
    could send), and the status reply."""
    bus.transport.write(P.instruction(servo_id, instr, params))
    dec = P.StreamDecoder()
    pkts = list(dec.feed(bus.transport.read(64, 0.05)))
    assert pkts, "no reply"
    return pkts[0]


def test_simulator_registers_and_errors(sim):
    _, bus = sim
    assert bus.read(1, "model_number") == 12
    assert bus.read(1, "return_delay_time") == 250
    # range error: the status reply carries bit 3, and the value is not written
    with pytest.raises(JointLimitError, match="goal 2000 is not a position"):
        bus.transaction(2, P.WRITE, bytes([30]) + P.le16(2000))  # the guard sends no such goal
    pkt = raw(bus, 2, P.WRITE, bytes([30]) + P.le16(2000))
    assert pkt.code & (1 << 3)
    # read-only register
    pkt = bus.transaction(2, P.WRITE, bytes([36, 0, 0]))
    assert pkt.code & (1 << 6)
    # angle limit error
    bus.write(3, "cw_angle_limit", 200)
    with pytest.raises(ServoStatusError, match="servo 3: angle limit error"):
        bus.write(3, "goal_position", 100)
    # EEPROM is written only with torque off
    bus.write(4, "torque_enable", 1)
    with pytest.raises(UnsafeWriteError, match="gives id 4 the id 40"):
        bus.write(4, "id", 40)  # the guard: set-id is the way (or servo write --force)
    with bus.guard.permit("id"), pytest.raises(ServoStatusError, match="servo 4: instruction error"):
        bus.write(4, "id", 40)
    bus.write(4, "torque_enable", 0)
    with bus.guard.permit("id"):
        bus.write(4, "id", 40)
    assert bus.ping(40) == 0
    with pytest.raises(ServoTimeoutError, match="servo 4"):
        bus.ping(4)


def test_status_return_level(sim):
    _, bus = sim
    with bus.guard.permit("status_return_level"):
        bus.write(5, "status_return_level", 1)
    with pytest.raises(ServoTimeoutError):
        bus.write(5, "led", 1)  # no reply to writes
    assert bus.read(5, "led") == 1  # reads still answered
    bus.transport.write(P.instruction(5, P.WRITE, [16, 0]))  # level 0 (no reply expected)
    assert bus.ping(5) == 0  # PING is always answered


def test_reg_write_action_and_reset(sim):
    _, bus = sim
    bus.reg_write(6, "led", 1)
    assert bus.read(6, "registered") == 1 and bus.read(6, "led") == 0
    bus.action()
    assert bus.read(6, "led") == 1 and bus.read(6, "registered") == 0
    with pytest.raises(UsageError, match="--yes"):
        bus.reset(7)
    bus.reset(7, confirm=True)
    # servo 7 is now id 1 too (as a real RESET does): both answer id 1 and their replies collide
    from bioloidctl.servo.doctor import probe

    assert probe(bus, 1)[0] == "garbled"
    with pytest.raises(ServoTimeoutError, match="invalid reply"):
        bus.ping(1)
    assert probe(bus, 7)[0] == "silent"


def test_motion_toward_the_goal():
    """The servo moves at its moving speed, on an injected clock (no sleeping, the same numbers on
    any machine): 30 → 3.33 rpm = 19.98 °/s = 68.2 units a second."""
    clock = ManualClock()
    sim = SimTransport(SimBus.with_ids(range(1, 19), clock=clock), clock=clock)
    bus = Bus(sim, timeout=0.01, retries=0, guard=Guard.unlimited())
    assert bus.clock is clock
    bus.write(9, "moving_speed", 30)  # 100 units take 1.466 s
    bus.write(9, "torque_enable", 1)
    bus.write(9, "goal_position", 612)  # +29.3°
    assert clock.now == 0.0  # the simulated line answers at once
    clock.advance(0.2)
    st = bus.state(9)
    units_s = 30 * 0.111 * 6.0 / (300 / 1024)
    assert st["present_position"] == round(512 + units_s * 0.2) == 526 and st["moving"] == 1
    assert speed_to_rpm(st["present_speed"]) == pytest.approx(3.33, abs=0.01)
    clock.advance(100 / units_s - 0.2 - 0.01)  # 10 ms short of the goal: still moving
    st = bus.state(9)
    assert st["moving"] == 1 and 610 <= st["present_position"] < 612
    clock.advance(0.02)
    st = bus.state(9)
    assert st["present_position"] == 612 and st["moving"] == 0 and st["present_speed"] == 0


def test_sync_write_goal_speed(sim):
    _, bus = sim
    bus.torque(range(1, 19), True)
    n = bus.sync_write_goal_speed({i: (500 + i, 300) for i in range(1, 19)})
    assert n == 4 + 2 + 18 * 5 + 2
    assert bus.read(18, "goal_position") == 518 and bus.read(18, "moving_speed") == 300


# --- faults -------------------------------------------------------------------------------------------


def test_bus_recovers_from_dropped_and_corrupted_replies():
    simbus = SimBus.with_ids(range(1, 19), faults=Faults(drop=0.2, corrupt=0.2, seed=3))
    bus = Bus(SimTransport(simbus, clock=ManualClock()), timeout=0.005, retries=5)
    for _ in range(5):
        assert bus.scan(range(1, 19)) is not None
    values = [bus.read(i, "model_number") for i in range(1, 19)]
    assert values == [12] * 18
    assert bus.stats.retries > 0 and bus.stats.dropped_bytes > 0


def test_bus_reports_a_dead_servo():
    simbus = SimBus.with_ids([1], faults=Faults(drop=1.0))
    bus = Bus(SimTransport(simbus, clock=ManualClock()), timeout=0.002, retries=2)
    with pytest.raises(ServoTimeoutError, match=r"servo 1: no reply after 3 tries \(READ\)"):
        bus.read(1, "present_position")


class Trickle(SimTransport):
    """Replies arrive one byte per read, after some noise: partial packets."""

    def write(self, data):
        super().write(data)
        self.pending.insert(0, (0.0, b"\x13\xff\x00"))

    def read(self, n, timeout):
        return super().read(1, timeout)


class Babble(SimTransport):
    """A line that never stops sending noise: the bus must still time out."""

    def read(self, n, timeout):
        return b"\xff\x00" * 8


def test_endless_noise_times_out():
    bus = Bus(Babble(SimBus.with_ids([1], faults=Faults(drop=1.0))), timeout=0.005, retries=1)
    with pytest.raises(ServoTimeoutError, match="invalid reply"):
        bus.read(1, "present_position")


def test_partial_packets_and_noise():
    bus = Bus(Trickle(SimBus.with_ids([2])), timeout=0.01, retries=0)
    assert bus.read(2, "model_number") == 12


# --- safety ---------------------------------------------------------------------------------------------


class Recorder(SimTransport):
    def __init__(self, bus):
        super().__init__(bus)
        self.log = bytearray()

    def write(self, data):
        self.log += data
        super().write(data)


def test_out_of_limit_pose_puts_no_byte_on_the_wire():
    rec = Recorder(SimBus.with_ids(range(1, 19)))
    limits = {13: (-142, 0), 14: (0, 142)}
    bus = Bus(rec, guard=Guard(limits))
    with pytest.raises(JointLimitError, match=r"nothing sent: id 13 at 20.215° \(limit 0°, by 20.215°\)"):
        send_pose(bus, checked_goals({13: 20.2, 14: 30.0}, limits))
    assert bytes(rec.log) == b""
    goals = checked_goals({13: 20.2}, {13: (-142, 0)}, force=True)
    with pytest.raises(JointLimitError, match=r"id 13: goal 581 is 20.215°, beyond its limit 0°"):
        send_pose(bus, goals)  # the bus's guard checks the bytes again: its own force decides
    with pytest.raises(ServoError, match="without the model's joint limits"):
        send_pose(Bus(rec), goals)  # a bus given no limits sends no goal
    assert bytes(rec.log) == b""
    warned = []
    bus = Bus(rec, guard=Guard(limits, force=True, warn=warned.append))
    assert send_pose(bus, goals) == len(rec.log) > 0
    assert warned == ["--force: id 13: goal 581 is 20.215°, beyond its limit 0° (by 20.215°): sent anyway"]
    with pytest.raises(JointLimitError, match="outside the AX-12 range"):
        checked_goals({1: 200.0}, {}, force=True)


def test_an_angle_at_its_limit_is_sent_within_it_not_refused_for_the_rounding():
    """4° at id 13's 4° limit: the nearest unit, 526, is 4.102°, beyond it; the next unit inside,
    525 (3.809°), is sent, as the bus's guard admits. An angle beyond the limit is still refused,
    and a rounding that stays inside is untouched. For any angle within any limit the goal is
    within it and at most one unit off the nearest."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from bioloidctl.ax12 import deg_from_position, position_from_deg

    assert checked_goals({13: 4.0}, {13: (-150.0, 4.0)}) == {13: 525}
    assert checked_goals({13: -4.0}, {13: (-4.0, 150.0)}) == {13: 499}
    assert checked_goals({13: 3.0}, {13: (-150.0, 4.0)}) == {13: int(position_from_deg(3.0))}
    with pytest.raises(JointLimitError, match=r"id 13 at 4\.395° \(limit 4°"):
        checked_goals({13: 4.3}, {13: (-150.0, 4.0)})
    rec = Recorder(SimBus.with_ids([13]))
    send_pose(Bus(rec, guard=Guard({13: (-150.0, 4.0)})), checked_goals({13: 4.0}, {13: (-150.0, 4.0)}))
    assert len(rec.log) > 0

    said: list[str] = []
    assert checked_goals(
        {1: 149.9, 2: -150.0, 13: 4.0}, {1: (-150, 150), 2: (-150, 150), 13: (-150, 4)}, warn=said.append
    ) == {
        1: 1023,
        2: 0,
        13: 525,
    }  # 149.9° rounds to 1024, past the servo's range; -150° is position 0
    assert said == [
        "id 1: 149.9° sent as position 1023 (149.707°): the nearest unit, 1024 (150.000°), is beyond the AX-12's"
        " 0…1023",
        "id 13: 4° sent as position 525 (3.809°): the nearest unit, 526 (4.102°), is beyond its limit 4°",
    ]
    with pytest.raises(JointLimitError, match="outside the AX-12 range"):
        checked_goals({1: 150.2}, {1: (-150, 151)})

    # any limit the model admits (within ±150°, at least a unit wide) and any angle within it
    @settings(max_examples=300, deadline=None)
    @given(st.floats(-150, 149.7), st.floats(0.3, 20), st.floats(0, 1))
    def check(lo, width, at):
        hi = min(lo + width, 150.0)
        deg = lo + at * (hi - lo)
        pos = checked_goals({1: deg}, {1: (lo, hi)})[1]
        assert 0 <= pos <= 1023 and lo - 1e-9 <= float(deg_from_position(pos)) <= hi + 1e-9
        assert abs(pos - int(position_from_deg(deg))) <= 1

    check()


# --- over a real pseudo-terminal -------------------------------------------------------------------


@pytest.fixture
def emulator():
    proc = subprocess.Popen(
        [sys.executable, "-m", "bioloidctl", "servo", "emulate", "--ids", "1-18", "--return-delay-us", "20"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        path = first_line(proc, "servo emulate")
        assert path.startswith("/dev/"), path
        yield path
    finally:
        stop(proc)
    assert proc.returncode == 0  # it stops cleanly on SIGTERM


def test_every_instruction_over_a_pty(emulator):
    bus = Bus(open_transport(emulator), timeout=0.5, guard=Guard.unlimited())
    try:
        assert bus.scan(range(0, 25)) == list(range(1, 19))
        assert bus.read(1, "model_number") == 12
        assert bus.read(1, "present_position") == 205  # the emulator starts at the init pose
        bus.write(2, "led", 1)
        assert bus.read(2, "led") == 1
        bus.reg_write(3, "led", 1)
        assert bus.read(3, "registered") == 1
        bus.action()
        assert bus.read(3, "led") == 1
        bus.torque([4, 5], True)
        assert bus.read(4, "torque_enable") == 1
        bus.sync_write("goal_position", {4: 600, 5: 400})
        assert bus.read(5, "goal_position") == 400
        bus.compliance([6], margin=2, slope=64)
        assert bus.read(6, "ccw_compliance_slope") == 64
        bus.reset(18, confirm=True)
        assert bus.scan([18]) == []  # it is id 1 now, as after a real factory reset
    finally:
        bus.close()


def test_dynamixel_sdk_talks_to_the_emulator(emulator):
    sdk = need_module("dynamixel_sdk", SDK)
    port = sdk.PortHandler(emulator)
    assert port.openPort() and port.setBaudRate(1_000_000)
    ph = sdk.PacketHandler(1.0)
    try:
        model, res, err = ph.ping(port, 7)
        assert res == sdk.COMM_SUCCESS and err == 0 and model == 12
        pos, res, err = ph.read2ByteTxRx(port, 7, 36)
        assert res == sdk.COMM_SUCCESS and pos == 358
        res, err = ph.write1ByteTxRx(port, 7, 24, 1)
        assert res == sdk.COMM_SUCCESS and err == 0
        res, err = ph.write2ByteTxRx(port, 7, 30, 2000)  # out of range → range error bit
        assert res == sdk.COMM_SUCCESS and err & (1 << 3)
        group = sdk.GroupSyncWrite(port, ph, 30, 2)
        for i in (8, 9, 10):
            assert group.addParam(i, [0x58, 0x02])  # 600
        assert group.txPacket() == sdk.COMM_SUCCESS  # no reply: the reads after it are served after it
        for i in (8, 9, 10):
            val, res, _ = ph.read2ByteTxRx(port, i, 30)
            assert res == sdk.COMM_SUCCESS and val == 600
        _, res, _ = ph.ping(port, 99)
        assert res != sdk.COMM_SUCCESS
    finally:
        port.closePort()


# --- CLI ----------------------------------------------------------------------------------------------


def test_cli_scan_read_pose_monitor(cli):
    r = cli("servo", "--port", "sim://?ids=1-5", "scan", "--ids", "1-10", "--format", "json")
    assert r.code == 0, r.err
    assert json.loads(r.out) == {"ids": [1, 2, 3, 4, 5]}
    r = cli("servo", "--port", "sim://", "--format", "json", "read", "present_temperature", "--ids", "1-3")
    assert json.loads(r.out)["servos"][2] == {"id": 3, "present_temperature": 32}
    r = cli("servo", "--port", "sim://", "pose", "--pose", "init", "--speed", "100", "--format", "json")
    assert r.code == 1 and r.out == "" and "torque is off on ids 1, 2" in r.err  # the simulator starts torque off
    r = cli("servo", "--port", "sim://", "pose", "--pose", "init", "--speed", "100", "--torque-on", "--format", "json")
    assert r.code == 0 and json.loads(r.out)["bytes"] == 4 + 2 + 18 * 5 + 2
    r = cli("servo", "--port", "sim://", "monitor", "--ids", "1,2", "--count", "2", "--interval", "0.01")
    lines = [json.loads(x) for x in r.out.splitlines()]
    assert len(lines) == 2 and lines[0]["servos"][1]["id"] == 2


def test_cli_errors(cli):
    r = cli("servo", "--port", "/dev/ttyNOPE0", "pose", "--angles", "13=20")
    assert r.code == 2 and "outside the joint limits, nothing sent" in r.err  # checked before the port opens
    r = cli("servo", "--port", "/dev/ttyNOPE0", "scan")
    assert r.code == 1 and "cannot open" in r.err and len(r.err.strip().splitlines()) == 1
    r = cli("servo", "--port", "sim://", "ping", "40")
    assert r.code == 1 and "servo 40: no reply" in r.err and r.out == ""
    r = cli("servo", "--port", "sim://", "reset", "3")
    assert r.code == 2 and "--yes" in r.err
    r = cli("servo", "scan")
    assert r.code == 2 and "give the port" in r.err
    r = cli("servo", "--port", "sim://", "write", "present_position", "3", "--ids", "1")
    assert r.code == 2 and "read-only" in r.err
    for res in (r,):
        assert "Traceback" not in res.err


@pytest.mark.skipif(not os.path.exists("/dev/ptmx"), reason="needs pseudo-terminals")
def test_cli_against_the_emulator(cli, emulator):
    r = cli("servo", "--port", emulator, "scan", "--ids", "1-20", "--format", "json")
    assert r.code == 0 and json.loads(r.out)["ids"] == list(range(1, 19))

"""The CM-510/530 link: motion images, ROBOTIS' play timing, the controller commands and toss
mode — all against the emulated controller (``bioloidctl controller emulate``) on a pty."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from bioloidctl.motion import image as img
from bioloidctl.motion import mtn, timing
from conftest import data_file, serving

OFFICIAL = "motions/bio_prm_humanoidtypea_en.mtn"


# --- motion images --------------------------------------------------------------------------------


def test_the_official_file_as_a_cm510_image():
    m = mtn.read(data_file(OFFICIAL))
    data, lost = img.dumps(m)
    assert len(data) == img.CM510_BYTES == 131072
    for k in range(256):
        assert img.checksum_ok(img.page_bytes(data, k)), k  # every page sums to 0xFF
    p14 = img.page_bytes(data, 14)  # "R blocking": play_param 14 15 1 1.2 4, one step 0.400 0.600
    assert p14[:14] == b"R blocking\0\0\0\0" and p14[14] == 0 and p14[15] == 1 and p14[16] == 0x0A
    assert p14[20] == 1 and p14[22] == 26 and p14[24] == 4 and (p14[25], p14[26]) == (14, 15)
    assert p14[32:58] == bytes([0x55] * 26) and p14[58:63] == bytes(5) and p14[63] == 0x55
    pos = struct.unpack_from("<31H", p14, 64)
    assert pos[0] == 0x4000 | 512 and pos[1] == 284 and pos[19] == 0x4000 | 512 and pos[26:] == (0,) * 5
    assert (p14[64 + 62], p14[64 + 63]) == (50, 75)  # pause, time in 8 ms bytes
    unused = struct.unpack_from("<31H", p14, 128)
    assert unused == (0x4200,) * 26 + (0,) * 5 and p14[128 + 62 : 128 + 64] == b"\0\0"
    empty = img.page_bytes(data, 255)
    assert not m.page(255).steps and empty == img.empty_page()
    assert empty[:14] == bytes(14) and empty[15] == 1 and empty[16] == 0x0A and empty[20] == 0
    assert (empty[22], empty[24]) == (32, 32)
    # the speed byte is int(32 / rate): every rate of the file fits it, so nothing is "not exact"
    assert lost == []
    back = mtn.loads(data, "x.bin")
    assert back.kind == "cm510" and not back.bad_pages and back.enable == m.enable
    for p, q in zip(m.pages, back.pages):
        assert [s.positions for s in p.steps] == [s.positions for s in q.steps]
        assert (p.name, p.next, p.exit, p.repeat, p.inertial_force, p.compliance, p.speed_rate) == (
            q.name,
            q.next,
            q.exit,
            q.repeat,
            q.inertial_force,
            q.compliance,
            q.speed_rate,  # read back as RoboPlus writes it: 2.7, not 32 / 11 = 2.909…
        )
        assert [(s.pause_s, s.time_s) for s in p.steps] == [(s.pause_s, s.time_s) for s in q.steps]
        assert timing.page_ticks(p) == timing.page_ticks(q)  # the same play time
    assert img.dumps(back)[0] == data  # image → motion → image: the same bytes


def test_names_keep_trailing_spaces():
    m = mtn.read(data_file(OFFICIAL))
    spaced = [p for p in m.pages if p.name != p.name.rstrip()]
    assert spaced, "the official file has names ending in spaces"
    data, _ = img.dumps(m)
    for p in spaced:
        raw = img.page_bytes(data, p.number)[:14]
        assert raw.rstrip(b"\0") == p.name.encode("latin-1")


def _cm5_file() -> tuple[bytes, list[tuple[int, tuple[int, ...]]]]:
    """A 64 KiB CM-5 Motion Editor file: speed-base pages, a leftover page with a bad checksum."""
    pages = []
    expect = []
    for k in range(img.CM5_PAGES):
        if k in (1, 2, 7):
            pos = tuple(300 + 7 * k + i for i in range(26))
            p = mtn.Page(k, f"p{k}", (4,) * 26, 0, 0, 1, 1.0, 32, (mtn.Step(pos, 0.0, 0.8),), schedule=0)
            raw = bytearray(img.encode_page(p, (0,) + (1,) * 18 + (0,) * 7)[0])
            expect.append((k, pos))
        else:
            raw = bytearray(img.empty_page())
        if k == 5:  # a leftover: bytes changed after its checksum was written
            raw[100] ^= 0x5A
        pages.append(bytes(raw))
    return b"".join(pages), expect


def test_old_cm5_files_read_by_content(tmp_path, cli):
    data, expect = _cm5_file()
    f = tmp_path / "old_robot.mtn"  # the same extension as the text files: told apart by content
    f.write_bytes(data)
    m = mtn.load(f)
    assert m.kind == "cm5" and len(m.pages) == 255
    for k, pos in expect:
        p = m.page(k)
        ids = [i for i in range(1, 19)]
        assert [p.steps[0].positions[i] for i in ids] == [pos[i] for i in ids]  # positions exact
        assert p.schedule == 0
    assert [k for k, _ in m.bad_pages] == [5] and not m.page(5).steps
    r = cli("motion", "info", str(f), "--format", "json")
    assert r.code == 0, r.err
    info = json.loads(r.out)
    assert info["format"] == "cm5" and info["bad_pages"][0]["page"] == 5
    r = cli("motion", "validate", str(f), "--format", "json")
    assert any(v["kind"] == "bad_page" and v["page"] == 5 for v in json.loads(r.out)["violations"])
    out = tmp_path / "new.bin"
    r = cli("motion", "convert", str(f), "-o", str(out))
    assert r.code == 0, r.err
    assert out.stat().st_size == 131072 and json.loads(r.out)["input_format"] == "cm5"


def test_motion_convert_round_trips(tmp_path, cli):
    src = data_file(OFFICIAL)
    a = tmp_path / "a.bin"
    r = cli("motion", "convert", str(src), "-o", str(a))
    assert r.code == 0, r.err
    rec = json.loads(r.out)
    # every speed rate's int(32 / rate) fits the byte: the image plays as the file does, nothing to say
    assert rec["bytes"] == 131072 and rec["pages"] == 225 and rec["not_exact"] == [] and "not exact" not in r.err
    t = tmp_path / "b.mtn"
    r = cli("motion", "convert", str(a), "-o", str(t))
    assert r.code == 0, r.err
    assert mtn.read(t).pages[13].name == "R blocking"
    # numbers as the file holds them: the rates and times RoboPlus wrote come back, not 1.5238095238095237
    from dataclasses import replace

    assert [replace(p, line=None) for p in mtn.read(t).pages] == [replace(p, line=None) for p in mtn.read(src).pages]
    text = t.read_text()
    assert "play_param=14 15 1 1.2 4" in text and "1.5238" not in text and " 2.7 " in text
    r = cli("motion", "info", str(a), "--format", "json")
    steps = [s for p in json.loads(r.out)["pages"] for s in p["steps"]]
    assert {s["time_s"] for s in steps} >= {0.072, 0.08} and all(len(repr(s["time_s"])) <= 5 for s in steps)
    assert all(len(repr(p["speed_rate"])) <= 4 for p in json.loads(r.out)["pages"])
    c = tmp_path / "c.bin"
    assert cli("motion", "convert", str(t), "-o", str(c)).code == 0
    assert c.read_bytes() == a.read_bytes()
    for sub in (["info"], ["validate"], ["fk", "--page", "14"]):  # every motion command reads images
        r = cli("motion", *sub, str(a), "--format", "json")
        assert r.code in (0, 1), r.err
        assert r.out.strip()
    bad = tmp_path / "short.bin"
    bad.write_bytes(a.read_bytes()[:1000])
    r = cli("motion", "info", str(bad))
    assert r.code == 1 and len(r.err.strip().splitlines()) == 1


# --- timing --------------------------------------------------------------------------------------


def test_play_timing_is_robotis_arithmetic(cli):
    m = mtn.read(data_file(OFFICIAL))
    p14 = m.page(14)
    # speed = int(32/1.2) = 26; move = 75·26 >> 5 = 60 ticks; pause = (50 << 5) // 26 = 61 ticks
    assert timing.speed_of(p14) == 26 and timing.page_ticks(p14) == 121
    assert p14.duration_s() == pytest.approx(121 / 128) and round(p14.duration_s(), 3) == 0.945
    r = cli("motion", "info", str(data_file(OFFICIAL)), "--format", "json")
    rec = {p["number"]: p for p in json.loads(r.out)["pages"]}
    assert rec[14]["duration_s"] == pytest.approx(0.945, abs=5e-4)
    for p in m.pages:  # every page: Σ (time·speed >> 5, ramp rule) + (pause << 5) // speed ticks
        speed = int(32 / p.speed_rate + 1e-9)
        want = 0
        for s in p.steps:
            move = (round(s.time_s / 0.008) * speed) >> 5
            if move <= 2 * p.inertial_force and (move == 0 or (move - 1) >> 1 == 0):
                move = 0
            want += move + (round(s.pause_s / 0.008) << 5) // speed
        assert timing.page_ticks(p) == want, p.number


def test_the_player_blends_and_ramps():
    # three steps in one direction, no pause: the joint does not stop at the middle key frames
    pos = [np.full(26, 512), np.full(26, 612), np.full(26, 712)]
    steps = tuple(mtn.Step(tuple(int(v) for v in q), 0.0, 0.4) for q in pos)
    page = mtn.Page(1, "b", steps=steps, inertial_force=10)
    played = timing.play([page], start=np.full(26, 412))
    x = played.pos[:, 1]
    v = np.diff(x)
    mid = played.steps[1].tick0
    assert v[mid] >= 2 and v[0] == 0  # leaves the key frame at speed; the first step starts from rest
    assert x[-1] == 712 and v[0] < v[5]  # ramps up, ends on the key frame
    # with a pause on the middle step the joint stops there
    steps2 = (steps[0], mtn.Step(steps[1].positions, 0.2, 0.4), steps[2])
    pl2 = timing.play([mtn.Page(1, "p", steps=steps2, inertial_force=10)], start=np.full(26, 412))
    k = pl2.steps[1].tick0 + pl2.steps[1].move
    assert pl2.pos[k, 1] == 612 and np.all(np.diff(pl2.pos[k : k + 20, 1]) == 0)
    # an id not driven keeps its start value
    drv = [1] * 26
    drv[5] = 0
    pl3 = timing.play([page], start=np.full(26, 400), driven=drv)
    assert np.all(pl3.pos[:, 5] == 400) and pl3.pos[-1, 1] != 400


# --- the emulated controller -------------------------------------------------------------------------


def _emulator(*args: str):
    return serving("controller", "emulate", *args)


@pytest.fixture
def controller():
    with _emulator("--image", str(data_file(OFFICIAL))) as path:
        yield path


def test_info_upload_download_upload(controller, tmp_path, cli, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    r = cli("controller", "info", "--port", controller, "--format", "json")
    assert r.code == 0, r.err
    info = json.loads(r.out)
    assert info["name"] == "CM-510" and info["bus_bps"] == 1_000_000
    assert [s["id"] for s in info["servos"]] == list(range(1, 19)) and info["servos"][0]["model"] == 12
    up1 = tmp_path / "up1.bin"
    r = cli("controller", "upload", "--port", controller, "-o", str(up1))
    assert r.code == 0, r.err
    want, _ = img.dumps(mtn.read(data_file(OFFICIAL)))
    assert up1.read_bytes() == want  # what the emulator was given, byte for byte
    # a walk of our own into pages 40-41 (a copy of Bravo's pages, renamed)
    m = mtn.read(data_file(OFFICIAL))
    from dataclasses import replace

    pages = list(m.pages)
    pages[39] = replace(m.page(2), number=40, name="mine", next=41)
    pages[40] = replace(m.page(3), number=41, name="", next=0)
    mine = tmp_path / "mine.mtn"
    mtn.write(replace(m, pages=tuple(pages)), mine)
    # pages 40-41 hold ROBOTIS' F_E_L and its next page, and pages 35 and 39 exit into 40: refused
    r = cli("controller", "download", str(mine), "--port", controller, "--pages", "40-41")
    assert r.code == 2 and "40 ('F_E_L'" in r.err and "35 (exit → 40)" in r.err and "--replace" in r.err, r.err
    assert "free pages here: 226-255" in r.err
    r = cli("controller", "download", str(mine), "--port", controller, "--pages", "40-41", "--replace")
    assert r.code == 0, r.err
    rec = json.loads(r.out)
    assert rec["written"] == [40, 41] and rec["verified"] and "saving what the controller holds" in r.err
    assert rec["replaced"] == [40, 41]
    from pathlib import Path

    assert Path(rec["backup"]).read_bytes() == want  # the backup is what it held before
    up2 = tmp_path / "up2.bin"
    assert cli("controller", "upload", "--port", controller, "-o", str(up2)).code == 0
    a, b = up1.read_bytes(), up2.read_bytes()
    changed = [k for k in range(256) if img.page_bytes(a, k) != img.page_bytes(b, k)]
    assert changed == [40, 41]  # only the pages named
    assert mtn.loads(b, "x.bin").page(40).name == "mine"
    # upload as text, and only some pages
    t = tmp_path / "some.mtn"
    r = cli("controller", "upload", "--port", controller, "-o", str(t), "--pages", "40")
    assert r.code == 0, r.err
    some = mtn.read(t)
    assert some.page(40).name == "mine" and some.page(40).next == 41  # the page downloaded above
    assert [s.positions for s in some.page(40).steps] == [s.positions for s in m.page(2).steps]
    assert [p.number for p in some.pages if p.steps or p.name] == [40]  # and only that page


def test_toss_mode_scan_and_read(controller, cli):
    r = cli("servo", "--port", f"cm510:{controller}", "scan", "--ids", "0-30", "--format", "table")
    assert r.code == 0, r.err
    assert "18 servo(s)" in r.out and "toss mode" in r.err and "reset" in r.err
    r = cli("servo", "--port", f"cm510:{controller}", "read", "present_position", "--ids", "1,2", "--format", "json")
    assert r.code == 0, r.err
    assert "205" in r.out  # id 1 at the init pose, read through the relay


def test_every_command_that_moves_servos_says_toss_mode_stays(controller, cli):
    """servo commands said the controller stays in toss mode until reset; motion play, walk --port
    (and view --port) through cm510: said nothing."""
    port = f"cm510:{controller}"
    r = cli("motion", "play", str(data_file(OFFICIAL)), "--page", "1", "--port", port, "--torque-on")
    assert r.code == 0, r.err
    assert "toss mode" in r.err and "until reset" in r.err
    r = cli("walk", "--steps", "1", "--port", port, "--torque-on")
    assert r.code == 0, r.err
    assert "toss mode" in r.err and "until reset" in r.err


def test_play_moves_the_simulated_servos(controller, cli):
    r = cli("controller", "play", "1", "--port", controller, "--wait")
    assert r.code == 0, r.err
    rec = json.loads(r.out)
    m = mtn.read(data_file(OFFICIAL))
    assert rec["playing"] is False and rec["seconds"] == pytest.approx(m.page(1).duration_s(), abs=0.6)
    assert "page 1 step 6" in r.err
    m1 = m.page(1).steps[-1].positions[1]
    r = cli("servo", "--port", f"cm510:{controller}", "read", "goal_position", "--ids", "1", "--format", "json")
    assert r.code == 0, r.err
    assert json.loads(r.out)["servos"][0]["goal_position"] == m1, r.out  # the player moved id 1 to Bow's end


def test_a_controller_that_is_off_or_garbled_is_one_line(tmp_path, cli, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    with _emulator("--fault", "off") as path:
        r = cli("controller", "info", "--port", path)
        assert r.code == 1 and len(r.err.strip().splitlines()) == 1
        assert "no reply" in r.err and "MODE" in r.err
    with _emulator("--image", str(data_file(OFFICIAL)), "--fault", "garble=1") as path:
        # every reply has a byte changed: caught (a page read twice differs), nothing written
        r = cli("controller", "upload", "--port", path, "-o", str(tmp_path / "x.bin"), "--pages", "1-3")
        assert r.code == 1 and len(r.err.strip().splitlines()) == 1, r.err
        assert not (tmp_path / "x.bin").exists()
        r = cli("controller", "download", str(data_file(OFFICIAL)), "--port", path, "--pages", "1")
        assert r.code == 1 and "nothing was changed" in r.err, r.err


def test_a_reset_mid_download_is_restored_from_the_backup(tmp_path, cli, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    src = data_file(OFFICIAL)
    # the backup reads 256 pages; the reset hits while the second page written arrives
    with _emulator("--image", str(src), "--fault", "reset_after=700") as path:
        other = tmp_path / "other.bin"
        data, _ = img.dumps(mtn.read(src))
        buf = bytearray(data)
        for k in (1, 2):  # two pages that differ from what the controller holds
            page = mtn.read(src).page(k + 10)
            from dataclasses import replace

            buf[k * 512 : (k + 1) * 512] = img.encode_page(replace(page, number=k), mtn.read(src).enable)[0]
        other.write_bytes(bytes(buf))
        r = cli("controller", "download", str(other), "--port", path, "--pages", "1-2", "--replace")
        assert r.code == 1, r.out
        assert len(r.err.strip().splitlines()) == 2 and "restored from" in r.err  # the backup note + the error
        up = tmp_path / "after.bin"
        assert cli("controller", "upload", "--port", path, "-o", str(up)).code == 0
        assert up.read_bytes() == data  # the flash as it was


class InProcessLine:
    """The emulated CM-510 on an in-process line, in an injected clock's time: what the PC
    writes is fed to it, and a read with nothing to take waits on the clock (its player ticks)."""

    name = "in-process"

    def __init__(self, cm, clock) -> None:
        self.cm, self.clock, self.buf = cm, clock, bytearray()

    def write(self, data: bytes) -> None:
        self.buf += self.cm.feed(bytes(data))

    def read(self, n: int, timeout: float) -> bytes:
        if not self.buf:
            self.clock.sleep(timeout)
            self.cm.tick()
        out = bytes(self.buf[:n])
        del self.buf[:n]
        return out

    def reset_input(self) -> None:
        self.buf.clear()

    def close(self) -> None:
        pass


def test_a_reset_mid_download_is_restored_on_an_injected_clock(tmp_path):
    """The library's side of the test above, in one process on a :class:`ManualClock`: the
    client's deadlines, its wait after each page and the restore's waits for the controller to
    come back pass on the clock (no sleeping), and the flash ends as it was."""
    from dataclasses import replace

    from bioloidctl.controller import flash
    from bioloidctl.controller.client import Controller, ControllerError
    from bioloidctl.controller.emulator import CM510, ControllerFaults
    from bioloidctl.servo.clock import ManualClock
    from bioloidctl.servo.simulator import SimBus

    m = mtn.read(data_file(OFFICIAL))
    data, _ = img.dumps(m)
    clock = ManualClock()
    cm = CM510(SimBus.with_ids(range(1, 19), clock=clock), data, faults=ControllerFaults(reset_after=700))
    cm.clock = clock.monotonic
    ctrl = Controller(InProcessLine(cm, clock), "in-process", clock=clock)
    buf = bytearray(data)
    for k in (1, 2):  # two pages that differ from what the controller holds
        buf[k * 512 : (k + 1) * 512] = img.encode_page(replace(m.page(k + 10), number=k), m.enable)[0]
    backup = tmp_path / "backup.bin"
    with pytest.raises(ControllerError, match="restored from"):
        flash.download(ctrl, bytes(buf), [1, 2], backup, replace=True)
    assert bytes(cm.flash) == data and backup.read_bytes() == data  # the flash as it was, and its backup
    # the wait after each page written (two sent, two restored) passed on the clock
    assert clock.slept == pytest.approx(4 * ctrl.s.page_wait_s) and clock.now == clock.slept
    # and a download that goes through (the reset was the emulator's one fault)
    res = flash.download(ctrl, bytes(buf), [1, 2], tmp_path / "b2.bin", replace=True)
    assert res["written"] == [1, 2] and bytes(cm.flash) == bytes(buf)
    assert clock.slept == pytest.approx(6 * ctrl.s.page_wait_s)


def test_terminal_sends_lines_and_files(controller, tmp_path, cli):
    r = cli("controller", "terminal", "--port", controller, "--linger", "0.3", input="v\n")
    assert r.code == 0, r.err
    assert "{[CM-510:emulated]}" in r.out
    f = tmp_path / "cmd.txt"
    f.write_bytes(b"v\r\n")
    r = cli("controller", "terminal", "--port", controller, "--send", str(f), "--linger", "0.3")
    assert r.code == 0 and "{[CM-510:" in r.out


def test_emulator_in_process_toss_relay():
    from bioloidctl.controller.emulator import CM510
    from bioloidctl.servo import protocol as P
    from bioloidctl.servo.simulator import SimBus

    c = CM510(SimBus.with_ids(range(1, 4)))
    assert c.feed(b"v\r\n").startswith(b"{[CM-510:")
    c.feed(b"toss\r\n")
    assert c.mode == "toss"
    reply = c.feed(P.instruction(2, P.PING))
    assert reply and reply[4] == 0  # a status packet from id 2, through the relay
    assert c.feed(b"v\r\n") != b"{[CM-510:emulated]}\n"  # no way out but a reset
    c.reset()
    assert c.feed(b"v\r\n").startswith(b"{[CM-510:")


def test_ports_says_what_answers_where(controller, tmp_path, cli, monkeypatch):
    with serving("servo", "emulate", "--ids", "1-18") as spty:
        monkeypatch.setenv("BIOLOIDCTL_PORTS", f"{controller},{spty},/dev/ttyNOPE")
        r = cli("ports", "--format", "json")
        assert r.code == 0, r.err
        by = {p["device"]: p for p in json.loads(r.out)["ports"]}
        assert by[controller]["controller"]["name"] == "CM-510"
        assert by[spty]["servos"]["1000000"] == list(range(1, 19)) and by[spty]["controller"] is None
        assert "no such device" in by["/dev/ttyNOPE"]["problem"]


def test_port_auto_takes_the_only_port(monkeypatch):
    from bioloidctl.errors import PortError
    from bioloidctl.servo import transport as T

    monkeypatch.setattr(T, "serial_ports", lambda: [{"device": "/dev/ttyUSB7"}])
    assert T.resolve_port("auto") == "/dev/ttyUSB7" and T.resolve_port("/dev/x") == "/dev/x"
    monkeypatch.setattr(T, "serial_ports", lambda: [{"device": "/dev/a"}, {"device": "/dev/b"}])
    with pytest.raises(PortError, match="2 serial ports"):
        T.resolve_port("auto")
    monkeypatch.setattr(T, "serial_ports", lambda: [])
    with pytest.raises(PortError, match="no serial port found"):
        T.resolve_port("auto")


def test_the_emulated_player_never_writes_a_disabled_id():
    """A page whose file disables ids 1–6 (a legs-only file): the player drives the legs and never
    writes the arms' goal position (#25 item 4)."""
    from bioloidctl.controller.emulator import CM510
    from bioloidctl.motion import image as img
    from bioloidctl.motion.pages import Page, Step
    from bioloidctl.servo.simulator import SimBus

    enable = (0,) + (0,) * 6 + (1,) * 12 + (0,) * 7  # ids 7–18 only
    steps = (Step(tuple([512] * 7 + [600] * 12 + [512] * 7), 0.0, 0.5),)
    page = Page(number=5, name="legs", steps=steps, next=0, exit=0, repeat=1, speed_rate=1.0)
    flash = img.splice(img.empty_page() * img.CM510_PAGES, {5: page}, enable)
    now = [0.0]
    bus = SimBus.with_ids(range(1, 19))
    c = CM510(bus, flash, clock=lambda: now[0])
    for i in range(1, 19):
        s = bus.by_id(i)[0]
        s._set(24, 1)  # torque on
        s._set(30, 300)  # a goal the player must not touch on the disabled ids
    writes = []

    def spy(servo_id, original):
        def _set(address, value):
            if address == 30:
                writes.append((servo_id, value))
            return original(address, value)

        return _set

    for i in range(1, 7):  # every write to an arm's goal is seen
        s = bus.by_id(i)[0]
        s._set = spy(i, s._set)
    c.feed(b"play 5\r\n")
    for _ in range(200):
        now[0] += 0.01
        c.tick()
    assert writes == []
    assert [bus.by_id(i)[0]._get(30) for i in range(1, 7)] == [300] * 6
    assert [bus.by_id(i)[0]._get(30) for i in range(7, 19)] == [600] * 12


# --- messages (issue 35's leftovers) --------------------------------------------------------------


def _official_image(tmp_path, name: str, patch=None) -> str:
    m = mtn.read(data_file(OFFICIAL))
    data = bytearray(img.dumps(m)[0])
    if patch is not None:
        patch(data)
    p = tmp_path / name
    p.write_bytes(bytes(data))
    return str(p)


def test_download_checks_its_backup_path_before_the_port(cli, tmp_path):
    """M1: an unwritable --backup is found before anything opens (not after the 27 s flash read),
    also where os.access says yes (root, /proc): the check creates a file there."""
    src = _official_image(tmp_path, "a.bin")
    for bad in ("/proc/bk.bin", str(tmp_path / "a.bin" / "bk.bin")):
        r = cli("controller", "download", src, "--port", str(tmp_path / "no-such-port"), "--backup", bad)
        assert r.code != 0 and r.err.count("\n") == 1 and bad in r.err and "no-such-port" not in r.err, r.err


def test_a_full_disk_names_the_file(tmp_path, monkeypatch):
    """M2: ENOSPC while a backup or an upload is written names the file, and leaves none."""
    import errno
    import os

    from bioloidctl import fileio

    real = os.fdopen

    class Full:
        def __init__(self, fd):
            self.fh = real(fd, "wb")

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

    monkeypatch.setattr(fileio.os, "fdopen", lambda fd, mode="r": Full(fd))
    for write in (fileio.write_new, fileio.write_atomic):
        target = tmp_path / f"{write.__name__}.bin"
        with pytest.raises(OSError) as exc:
            write(target, b"x" * 100)
        assert exc.value.errno == errno.ENOSPC and exc.value.filename == str(target)
        assert "No space left" in exc.value.strerror and not target.exists()
    monkeypatch.undo()
    assert sorted(os.listdir(tmp_path)) == []  # no temporary file left


def test_control_characters_in_names_are_escaped_everywhere(cli, tmp_path):
    """M3/M4: a page name holding control characters (ESC [2J clears a terminal) is shown escaped
    in tables and in messages (errors.shown, the one helper); JSON keeps the name as it is."""
    from bioloidctl.errors import BioloidError, shown

    def patch(data):
        page = bytearray(data[img.PAGE_BYTES : 2 * img.PAGE_BYTES])
        page[0:6] = b"\x1b[2JXY"
        page[-1] = 0
        page[-1] = (0xFF - sum(page[:-1]) % 256) % 256
        data[img.PAGE_BYTES : 2 * img.PAGE_BYTES] = page

    src = _official_image(tmp_path, "ctl.bin", patch)
    assert img.checksum_ok(img.page_bytes(open(src, "rb").read(), 1))
    r = cli("motion", "info", src, "--format", "table")
    assert r.code == 0 and "\x1b" not in r.out and "\\x1b[2JXY" in r.out
    r = cli("motion", "info", src, "--format", "json")
    assert json.loads(r.out)["pages"][0]["name"].startswith("\x1b[2JXY")
    assert shown("a\x1bb\x07\x9b\n") == "a\\x1bb\\x07\\x9b\\n" and shown("Bow 日本") == "Bow 日本"
    assert str(BioloidError("page 1 'X\x1b[2J'", where="f\x00.bin")) == "f\\x00.bin: page 1 'X\\x1b[2J'"


@pytest.mark.parametrize("name", [b"[/]", b"[conceal]X", b"ok[reverse]", b"[link=x]Bow"])
def test_a_page_name_is_never_read_as_table_markup(cli, tmp_path, name):
    """A page name with rich's markup in it ("[/]", "[conceal]…") is shown as it is in a table:
    before, "[/]" stopped the table with an internal error (exit 70) and "[conceal]" hid the
    rest of the name."""

    def patch(data):
        page = bytearray(data[img.PAGE_BYTES : 2 * img.PAGE_BYTES])
        page[0:14] = name.ljust(14, b"\0")
        page[-1] = 0
        page[-1] = (0xFF - sum(page[:-1]) % 256) % 256
        data[img.PAGE_BYTES : 2 * img.PAGE_BYTES] = page

    src = _official_image(tmp_path, "ctl.bin", patch)
    r = cli("motion", "info", src, "--format", "table")
    assert r.code == 0, r.err
    assert name.decode() in r.out


def test_invisible_characters_are_shown_escaped():
    """errors.shown also escapes what reorders or hides text beyond the controls: the bidirectional
    override U+202E (which turns the rest of a line around: a page name "\u202egnp.exe" reads as
    "exe.png") and the other bidi marks and isolates, the zero-width space, U+FEFF, the line and
    paragraph separators; letters, accents, CJK, Arabic and Hebrew, and the joiners scripts and
    emoji need (ZWJ, ZWNJ) stay as they are. For any text: no control or bidi mark is left, and
    every other character is kept."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from bioloidctl.errors import _INVISIBLE, BioloidError, shown

    assert shown("Bow \u202egnp.exe") == "Bow \\u202egnp.exe"
    assert shown("a\u200bb\u2028c\ufeff\u2066") == "a\\u200bb\\u2028c\\ufeff\\u2066"
    kept = ["Übung é 日本 ß", "שלום", "مرحبا", "👨\u200d👩\u200d👧", "می\u200cخواهم"]
    assert [shown(k) for k in kept] == kept
    assert str(BioloidError("page 'x\u2029y'")) == "page 'x y'"  # one line: a separator is whitespace
    assert str(BioloidError("page '\u202ex'", where="a\u200b.mtn")) == "a\\u200b.mtn: page '\\u202ex'"
    assert {0x202A, 0x202E, 0x200E, 0x200F, 0x061C, 0x2066, 0x2069} <= _INVISIBLE

    @settings(max_examples=300, deadline=None)
    @given(st.text())
    def check(text):
        out = shown(text)
        hidden = [c for c in out if ord(c) < 32 or 127 <= ord(c) < 160 or ord(c) in _INVISIBLE]
        assert not hidden
        visible = [c for c in text if not (ord(c) < 32 or 127 <= ord(c) < 160 or ord(c) in _INVISIBLE)]
        assert all(c in out for c in visible) and (out == text) == (len(visible) == len(text))

    check()


def test_an_erased_image_is_one_line_and_download_says_which_bad_pages_it_leaves(cli, tmp_path):
    """M5: an erased image (all 0xFF) is one warning line for its 255 pages, not 256; I5: a
    download without --pages says which pages fail their checksum and are not sent."""
    ff = tmp_path / "ff.bin"
    ff.write_bytes(b"\xff" * img.CM510_BYTES)
    r = cli("motion", "convert", str(ff), "-o", str(tmp_path / "ff.mtn"))
    said = [ln for ln in r.err.splitlines() if "not a motion" in ln or "not motions" in ln]
    assert said == [
        "warning: page 0 is not a motion (checksum fails (offsets page)): written empty",
        "warning: pages 1-255 are not motions (erased flash (all 0xFF)): written empty",
    ]

    def patch(data):
        for k in (3, 200):
            data[k * img.PAGE_BYTES + 100] ^= 0x55

    src = _official_image(tmp_path, "bad.bin", patch)
    r = cli("controller", "download", src, "--port", str(tmp_path / "no-such-port"))
    lines = [ln for ln in r.err.splitlines() if "not sent" in ln]
    assert r.code == 1 and len(lines) == 1 and lines[0].startswith("warning: pages 3,200 are not motions"), r.err

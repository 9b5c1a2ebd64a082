"""A fault never loses the owner's motions (#35 items 4–8, 14, 15): Ctrl-C and a vanishing
controller mid-download, backups never overwritten, one client per port, pages that hold motions
never replaced unasked, and the messages that say what happened — all on the emulated controller
(``controller emulate``, ``--flash FILE`` to see what a killed one held)."""

from __future__ import annotations

import hashlib
import json
import os
import random
import re
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bioloidctl.controller import flash
from bioloidctl.errors import PortError
from bioloidctl.motion import image as img
from bioloidctl.motion import mtn
from conftest import data_file, serving

OFFICIAL = "motions/bio_prm_humanoidtypea_en.mtn"


def _official() -> tuple[mtn.Motion, bytes]:
    m = mtn.read(data_file(OFFICIAL))
    return m, img.dumps(m)[0]


def _image_over(pages: range, tmp_path: Path, name: str = "eight.bin") -> Path:
    """The official image with ``pages`` replaced by copies of pages 1, 2, … (unlinked)."""
    m, data = _official()
    new = {n: replace(m.page(1 + k), number=n, next=0, exit=0) for k, n in enumerate(pages)}
    f = tmp_path / name
    f.write_bytes(img.splice(data, new, m.enable))
    return f


def _env(tmp_path: Path) -> dict[str, str]:
    return dict(os.environ, COLUMNS="200", NO_COLOR="1", XDG_STATE_HOME=str(tmp_path / "state"))


def _bioloidctl(*args: str, env=None, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "bioloidctl", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        **kw,
    )


def _emulator(*args: str, env=None) -> tuple[subprocess.Popen, str]:
    proc = _bioloidctl("controller", "emulate", *args, env=env)
    path = proc.stdout.readline().strip()
    assert path.startswith("/dev/"), proc.stderr.read()
    return proc, path


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _pages_of(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


# --- the transport ---------------------------------------------------------------------------------


@pytest.fixture
def pty_pair():
    from bioloidctl.servo.simulator import raw_pty

    with raw_pty() as (master, _slave, path):
        yield master, path


def test_a_read_with_no_timeout_returns_what_is_waiting(pty_pair):
    """``read(n, 0.0)`` returned b"" even with bytes waiting, so the interactive terminal showed
    nothing the controller said."""
    from bioloidctl.servo.transport import SerialTransport

    master, path = pty_pair
    t = SerialTransport(path, 57600)
    try:
        os.write(master, b"{[CM-510:x]}\n")
        time.sleep(0.1)
        assert t.read(4096, 0.0) == b"{[CM-510:x]}\n"
        assert t.read(4096, 0.0) == b""  # nothing more: at once
    finally:
        t.close()


def test_a_signal_during_the_drain_is_not_a_pulled_cable(pty_pair, monkeypatch):
    """A Ctrl-C a command holds back (a download counts it between pages) that lands in the drain
    after a write: ``termios.tcdrain`` raises EINTR (termios is not retried as os calls are), and
    the write said "the port went away" (exit 1 where the interrupt meant 130; once, a second
    Ctrl-C then killed the process, exit -2: CI, session 17). The drain is retried; any other
    error still fails the write."""
    import errno
    import termios

    from bioloidctl.servo.transport import SerialTransport

    _, path = pty_pair
    t = SerialTransport(path, 57600)
    try:
        calls = []
        real = t.ser.flush

        def interrupted_twice():
            calls.append(1)
            if len(calls) == 1:
                raise termios.error(errno.EINTR, "Interrupted system call")
            if len(calls) == 2:
                raise InterruptedError(errno.EINTR, "Interrupted system call")
            real()

        monkeypatch.setattr(t.ser, "flush", interrupted_twice)
        t.write(b"v\r\n")
        assert len(calls) == 3

        def always():
            raise termios.error(errno.EINTR, "Interrupted system call")

        monkeypatch.setattr(t.ser, "flush", always)
        with pytest.raises(PortError, match="write failed"):
            t.write(b"v\r\n")  # not forever: a drain that never completes still fails
    finally:
        t.close()


def test_termios_errors_are_port_errors(pty_pair, monkeypatch):
    """A vanished device raises ``termios.error`` from tcdrain/tcgetattr, which is no OSError:
    it was an internal error (exit 70). Every such failure is a one-line PortError."""
    import termios

    from bioloidctl.servo.transport import SerialTransport

    _, path = pty_pair
    t = SerialTransport(path, 57600)
    try:

        def dead(*_a, **_k):
            raise termios.error(5, "Input/output error")

        monkeypatch.setattr(t.ser, "flush", dead)
        with pytest.raises(PortError, match=r"write failed \(\[Errno 5\] Input/output error\): the port went away"):
            t.write(b"v\r\n")
        monkeypatch.setattr(t.ser, "read", dead)
        with pytest.raises(PortError, match="read failed"):
            t.read(10, 0.1)
        with pytest.raises(PortError, match="read failed"):
            t.read_some(10, 0.1)
        monkeypatch.setattr(t.ser, "reset_input_buffer", dead)
        t.reset_input()  # a dead port says so at the next read or write, not here
    finally:
        t.close()


def test_a_port_is_locked_and_a_second_client_is_told_who_has_it(pty_pair, tmp_path, cli):
    from bioloidctl.servo import transport as T

    _, path = pty_pair
    t = T.SerialTransport(path, 57600)
    try:
        assert T.lock_holder(path) == os.getpid()
        again = T.SerialTransport(path, 57600)  # this process again (servo set-baud reopens): shared
        again.close()
        assert T.lock_holder(path) == os.getpid()  # still held by the first
        for args in (("controller", "info", "--port", path), ("servo", "--port", path, "scan", "--ids", "1")):
            r = cli(*args)
            assert r.code == 1 and len(r.err.strip().splitlines()) == 1, r.err
            assert f"busy: used by another bioloidctl, pid {os.getpid()}" in r.err
        env = dict(BIOLOIDCTL_PORTS=path)
        r = subprocess.run(
            [sys.executable, "-m", "bioloidctl", "ports", "--format", "json"],
            capture_output=True,
            text=True,
            env=dict(os.environ, **env),
            timeout=60,
        )
        rec = {p["device"]: p for p in json.loads(r.stdout)["ports"]}[path]
        assert f"pid {os.getpid()}" in rec["problem"]
    finally:
        t.close()
    assert T.lock_holder(path) is None
    t = T.SerialTransport(path, 57600)  # free again
    t.close()


def test_two_clients_on_one_pty_the_first_finishes(tmp_path):
    """A download and, while it runs, an upload on the same pty: the upload is refused in one
    line naming the download's pid, and the download finishes and verifies."""
    f = _image_over(range(226, 234), tmp_path)
    env = _env(tmp_path)
    emu, path = _emulator("--image", str(data_file(OFFICIAL)), env=env)
    try:
        port = f"{path}?page_wait_ms=500"  # 4 s of writing: the upload starts meanwhile
        dl = _bioloidctl("controller", "download", str(f), "--port", port, "--pages", "226-233", env=env)
        assert "saving" in dl.stderr.readline()
        up = subprocess.run(
            [sys.executable, "-m", "bioloidctl", "controller", "upload", "--port", path, "-o", str(tmp_path / "u.bin")],
            capture_output=True,
            text=True,
            env=env,
            timeout=60,
        )
        out, err = dl.communicate(timeout=120)
        assert up.returncode == 1 and f"busy: used by another bioloidctl, pid {dl.pid}" in up.stderr, up.stderr
        assert len(up.stderr.strip().splitlines()) == 1 and not (tmp_path / "u.bin").exists()
        assert dl.returncode == 0, err
        assert json.loads(out)["written"] == list(range(226, 234))
    finally:
        _stop(emu)


# --- backups ---------------------------------------------------------------------------------------


def test_write_new_never_replaces_a_file(tmp_path):
    from bioloidctl.fileio import write_new

    p = tmp_path / "b.bin"
    write_new(p, b"first")
    with pytest.raises(FileExistsError):
        write_new(p, b"second")
    assert p.read_bytes() == b"first"
    assert [x.name for x in tmp_path.iterdir()] == ["b.bin"]  # no temporary file left


def test_default_backups_never_share_a_name(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path))
    fixed = tmp_path / "bioloidctl" / "backups" / "cm510-same.bin"
    monkeypatch.setattr(flash, "default_backup_path", lambda: fixed)
    a = flash.save_backup(b"a")
    b = flash.save_backup(b"b")
    assert a == fixed and b != a and b.name == "cm510-same-2.bin"
    assert a.read_bytes() == b"a" and b.read_bytes() == b"b"
    monkeypatch.undo()
    names = {flash.default_backup_path().name for _ in range(50)}
    assert all(re.fullmatch(r"cm510-\d{8}-\d{6}-\d{6}\.bin", n) for n in names)


def test_a_backup_that_exists_or_is_the_input_is_refused_before_the_controller_is_read(tmp_path, cli):
    """The port named does not even exist: the refusal comes first (exit 2), nothing touched."""
    f = _image_over(range(226, 228), tmp_path)
    old = tmp_path / "good-backup.bin"
    old.write_bytes(b"the good backup")
    # (the input as --backup: the one check every command runs, fileio.refuse_same, says it first)
    for bk, what in (
        (old, "exists: a backup never replaces a file"),
        (f, "is both the input PATH and the output --backup"),
    ):
        r = cli("controller", "download", str(f), "--port", "/dev/nonexistent-port", "--backup", str(bk))
        assert r.code == 2 and what in r.err and len(r.err.strip().splitlines()) == 1, r.err
    assert old.read_bytes() == b"the good backup"
    link = tmp_path / "link.bin"
    link.symlink_to(f)
    r = cli("controller", "download", str(link), "--port", "/dev/nonexistent-port", "--backup", str(f))
    assert r.code == 2 and "is both the input PATH and the output --backup" in r.err


# --- pages replaced ---------------------------------------------------------------------------------


def test_the_official_files_free_pages():
    _, data = _official()
    assert flash.free_pages(data) == list(range(226, 256))


@settings(max_examples=40, deadline=None)
@given(
    emptied=st.sets(st.integers(1, 255), max_size=60),
    written=st.sets(st.integers(1, 255), min_size=1, max_size=12),
    source=st.integers(1, 225),
)
def test_what_a_download_would_replace_or_reroute(emptied, written, source):
    """Over flashes made from the official one with pages emptied: a page written that held
    steps or a name is listed as replaced, each page kept that links into a written page is
    listed, and pages written only into the free pages conflict with nothing."""
    m, official = _official()
    before = img.splice(official, {n: mtn.Page(n) for n in emptied}, m.enable)
    bm = mtn.loads(before, "before.bin")
    donor = m.page(source)
    image = img.splice(before, {n: replace(donor, number=n, next=0, exit=0) for n in written}, m.enable)
    changed = [n for n in sorted(written) if img.page_bytes(before, n) != img.page_bytes(image, n)]
    c = flash.conflicts(before, image, changed, sorted(written))
    held = {n for n in changed if bm.page(n).steps or bm.page(n).name.strip()}
    assert {r["page"] for r in c["replaced"]} == held
    links = {(p.number, t) for p in bm.pages if p.steps and p.number not in written for t in (p.next, p.exit)}
    assert {(li["page"], li["to"]) for li in c["linking"]} == {(a, t) for a, t in links if t in changed and t != a}
    free = set(c["free"])
    if set(changed) <= free:
        assert not c["replaced"] and not c["linking"]
    for n in free:
        assert not bm.page(n).steps and not bm.page(n).name.strip()


@pytest.fixture
def controller(tmp_path):
    with serving("controller", "emulate", "--image", str(data_file(OFFICIAL))) as path:
        yield path


def test_pages_holding_motions_are_refused_without_replace(controller, tmp_path, cli, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    walk = tmp_path / "walk100.mtn"
    r = cli("walk", "--steps", "8", "-o", str(walk), "--first-page", "100")
    assert r.code == 0, r.err
    r = cli("controller", "download", str(walk), "--port", controller)
    lines = r.err.strip().splitlines()
    assert r.code == 2 and lines[-1].startswith("error: ") and sum(x.startswith("error") for x in lines) == 1, r.err
    assert "100 ('R_E_L'" in r.err and "95 (exit → 100)" in r.err and "99 (exit → 100)" in r.err
    assert "nothing was written" in r.err and "free pages here: 226-255" in r.err
    assert not list((tmp_path / "state").rglob("*.bin"))  # refused before a backup is made
    # --pages N of a page the file lacks would erase the flash's page N
    r = cli("controller", "download", str(walk), "--port", controller, "--pages", "20")
    assert r.code == 2 and "20 (" in r.err and "erased" in r.err, r.err
    # in free pages: no word needed
    ok = tmp_path / "walk226.mtn"
    assert cli("walk", "--steps", "8", "-o", str(ok), "--first-page", "226").code == 0
    r = cli("controller", "download", str(ok), "--port", controller)
    assert r.code == 0, r.err
    assert json.loads(r.out)["replaced"] == [] and json.loads(r.out)["written"][0] == 226


# --- faults mid-download, mid-play ----------------------------------------------------------------


def test_ctrl_c_mid_download_restores_the_backup(tmp_path):
    f = _image_over(range(40, 48), tmp_path)
    fl = tmp_path / "flash.bin"
    env = _env(tmp_path)
    emu, path = _emulator("--image", str(data_file(OFFICIAL)), "--flash", str(fl), env=env)
    try:
        original = fl.read_bytes()
        dl = _bioloidctl(
            "controller", "download", str(f), "--port", f"{path}?page_wait_ms=200", "--pages", "40-47", "--replace",
            env=env,
        )  # fmt: skip
        assert "saving" in dl.stderr.readline()
        time.sleep(1.2)  # the backup is read (~0.5 s), a page or two written
        dl.send_signal(signal.SIGINT)
        time.sleep(0.05)
        dl.send_signal(signal.SIGINT)  # a second Ctrl-C, while it restores: held back
        out, err = dl.communicate(timeout=60)
        assert dl.returncode == 130, err
        assert err.strip().splitlines()[-1].startswith("interrupted; restored from "), err
        assert out == "" and "Traceback" not in err
        assert fl.read_bytes() == original
        bk = Path(err.strip().splitlines()[-1].removeprefix("interrupted; restored from "))
        assert bk.read_bytes() == original
    finally:
        _stop(emu)


def test_the_controller_vanishing_mid_play_is_one_line(tmp_path, cli):
    emu, path = _emulator("--image", str(data_file(OFFICIAL)))
    try:
        play = _bioloidctl("controller", "--port", path, "play", "1", "--wait")
        assert "playing page 1" in play.stderr.readline()
        emu.kill()
        emu.wait()
        _, err = play.communicate(timeout=60)
        assert play.returncode == 1, err
        last = err.strip().splitlines()[-1]
        assert last.startswith(f"error: {path}: ") and "the port went away" in last, err
        assert "internal error" not in err
    finally:
        _stop(emu)


def test_faults_at_random_points_of_20_downloads(tmp_path):
    """The done-when test: 20 seeded downloads of 8 pages, each killed (``kill -9`` of the
    emulator: a pulled cable) or interrupted (SIGINT, once or twice) at a random moment after it
    connected. Afterwards the flash equals the backup or the file's pages, or the last line names
    the pages written and the backup, whose restore command then brings the flash back; never
    exit 70; no backup is ever replaced (every one keeps the bytes it was written with)."""
    _, original = _official()
    f = _image_over(range(40, 48), tmp_path)
    want = f.read_bytes()
    env = _env(tmp_path)
    folder = tmp_path / "state" / "bioloidctl" / "backups"
    seen: dict[str, str] = {}  # backup name → its hash when first seen
    rng = random.Random(35)
    outcomes: list[str] = []
    for trial in range(20):
        kind = rng.choice(["kill", "kill", "int", "int2"])
        delay = rng.uniform(0.0, 1.2)
        fl = tmp_path / f"flash{trial}.bin"
        emu, path = _emulator("--image", str(data_file(OFFICIAL)), "--flash", str(fl), env=env)
        try:
            dl = _bioloidctl(
                "controller", "download", str(f), "--port", f"{path}?page_wait_ms=100", "--pages", "40-47",
                "--replace", env=env,
            )  # fmt: skip
            assert "saving" in dl.stderr.readline()
            time.sleep(delay)
            if kind == "kill":
                emu.kill()
                emu.wait()
            else:
                dl.send_signal(signal.SIGINT)
                if kind == "int2":
                    time.sleep(0.03)
                    dl.send_signal(signal.SIGINT)
            _, err = dl.communicate(timeout=120)
        finally:
            _stop(emu)
        assert dl.returncode != 70 and "internal error" not in err and "Traceback" not in err, (trial, err)
        last = err.strip().splitlines()[-1]
        after = fl.read_bytes()
        if dl.returncode == 0 or after == want:
            assert after == want, trial  # it finished before the fault (a Ctrl-C as it exits: exit -2 or 130)
            assert "wrote 8 page(s)" in err or dl.returncode != 0, (trial, err)
            outcome = "finished"
        elif after == original:
            assert dl.returncode in (1, 130), (trial, err)
            outcome = "restored" if "restored from" in last else "untouched"
        else:
            # the flash is neither: the last line must say which pages and where the backup is
            assert dl.returncode == (130 if kind != "kill" else 1), (trial, err)
            got = re.search(r"page\(s\) ([\d,-]+) written", last)
            bk = re.search(r"the backup is (\S+): restore it with `([^`]+)`", last)
            diff = [n for n in range(256) if img.page_bytes(after, n) != img.page_bytes(original, n)]
            assert got and bk, (trial, err, diff, len(after))
            named = set(_pages_of(got.group(1)))
            part = re.search(r"page (\d+) perhaps in part", last)
            if part:
                named.add(int(part.group(1)))
            backup = Path(bk.group(1)).read_bytes()
            assert backup == original
            for n in range(256):
                a = img.page_bytes(after, n)
                if n in named:
                    assert a in (img.page_bytes(backup, n), img.page_bytes(want, n)), (trial, n)
                else:
                    assert a == img.page_bytes(backup, n), (trial, n)
            # the command it gives brings the flash back
            emu, path2 = _emulator("--flash", str(fl), env=env)
            try:
                cmd = shlex.split(bk.group(2).replace(path, path2))
                assert cmd[:2] == ["bioloidctl", "controller"]
                r = subprocess.run(
                    [sys.executable, "-m", "bioloidctl", *cmd[1:]], capture_output=True, text=True, env=env, timeout=120
                )
                assert r.returncode == 0, r.stderr
            finally:
                _stop(emu)
            assert fl.read_bytes() == original
            outcome = "named"
        outcomes.append(f"{kind}:{outcome}")
        for p in folder.glob("*.bin") if folder.exists() else []:
            h = hashlib.sha256(p.read_bytes()).hexdigest()
            assert seen.setdefault(p.name, h) == h, p  # no backup overwritten
    print("outcomes:", outcomes)
    # the seeded points reach every phase: some finish, some are restored, some name their pages
    kinds = {o.split(":")[1] for o in outcomes}
    assert {"restored", "named"} <= kinds, outcomes


# --- messages -----------------------------------------------------------------------------------------


def test_no_reply_in_toss_mode_says_so(controller, cli):
    r = cli("controller", "info", "--port", f"cm510:{controller}")
    assert r.code == 2 and "toss mode" in r.err and f"--port {controller}" in r.err
    r = cli("controller", "info", "--port", controller)  # still in manage mode: nothing was sent
    assert r.code == 0, r.err
    r = cli("servo", "--port", f"cm510:{controller}", "scan", "--ids", "1-2")
    assert r.code == 0, r.err
    r = cli("controller", "info", "--port", controller)
    assert r.code == 1 and len(r.err.strip().splitlines()) == 1, r.err
    assert "toss mode" in r.err and "servo 1 answers" in r.err and "MODE" in r.err and "power" in r.err


def test_no_reply_and_no_servos_is_the_checklist(tmp_path, cli):
    with serving("controller", "emulate", "--fault", "off") as path:
        r = cli("controller", "info", "--port", path)
        assert r.code == 1 and "no reply" in r.err and "MODE" in r.err and "toss mode" not in r.err


def test_page_zero_and_usage_errors_before_warnings(controller, tmp_path, cli, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    src = str(data_file(OFFICIAL))  # a text file: four "not exact" warnings when it is converted
    r = cli("controller", "download", src, "--port", controller, "--pages", "0")
    assert r.code == 2 and r.err.strip().splitlines() == ["error: --pages: page 0 (the offsets) needs --offsets"]
    r = cli("controller", "download", src, "--port", controller, "--pages", "300")
    assert r.code == 2 and len(r.err.strip().splitlines()) == 1 and "not exact" not in r.err
    up = tmp_path / "up.bin"
    assert cli("controller", "upload", "--port", controller, "-o", str(up)).code == 0
    r = cli("controller", "download", str(up), "--port", controller, "--pages", "0", "--offsets")
    assert r.code == 0, r.err
    assert json.loads(r.out)["unchanged"] == [0]


def test_upload_into_a_missing_folder_fails_before_reading(tmp_path, cli):
    with serving("controller", "emulate", "--fault", "off") as path:  # reading would say "no reply"
        r = cli("controller", "upload", "--port", path, "-o", str(tmp_path / "missing" / "sub" / "x.bin"))
        assert r.code == 2 and "does not exist" in r.err and "no reply" not in r.err, r.err


@pytest.mark.parametrize("size", [1000, 65535, 131071])
def test_a_binary_file_of_another_size_is_not_an_image(tmp_path, cli, size):
    _, data = _official()
    f = tmp_path / "x.bin"
    f.write_bytes(data[:size])
    r = cli("motion", "info", str(f))
    assert r.code == 1 and len(r.err.strip().splitlines()) == 1
    assert f"{size} bytes of binary data: not a motion image" in r.err and "unexpected line" not in r.err
    if size == 65535:
        assert "1 byte(s) short of a CM-5 file" in r.err


def test_port_auto_picks_the_port_that_answers(controller, monkeypatch):
    from bioloidctl.controller.client import Controller
    from bioloidctl.servo import transport as T

    with serving("servo", "emulate", "--ids", "1-3") as servos:
        monkeypatch.setattr(T, "serial_ports", lambda: [{"device": servos}, {"device": controller}])
        ctrl = Controller.open("auto")
        try:
            assert ctrl.where == f"{controller} (--port auto)" and ctrl.version()[0] == "CM-510"
        finally:
            ctrl.close()
        t = T.open_transport("auto", 1_000_000)
        try:
            assert t.name == f"{servos} (--port auto)"
        finally:
            t.close()
        monkeypatch.setattr(T, "serial_ports", lambda: [{"device": servos}, {"device": servos + "x"}])
        with pytest.raises(PortError, match="none answers"):
            Controller.open("auto")


def test_port_auto_names_the_port_it_tried(monkeypatch):
    from bioloidctl.controller.client import Controller, ControllerError
    from bioloidctl.servo import transport as T

    with serving("controller", "emulate", "--fault", "off") as path:
        monkeypatch.setattr(T, "serial_ports", lambda: [{"device": path}])
        ctrl = Controller.open("auto")
        try:
            with pytest.raises(ControllerError) as exc:
                ctrl.version()
        finally:
            ctrl.close()
        assert str(exc.value).startswith(f"{path} (--port auto): no reply"), str(exc.value)


def test_ports_on_a_regular_file(tmp_path):
    f = tmp_path / "notaport"
    f.write_text("x")
    r = subprocess.run(
        [sys.executable, "-m", "bioloidctl", "ports", "--format", "json"],
        capture_output=True,
        text=True,
        env=dict(os.environ, BIOLOIDCTL_PORTS=str(f)),
        timeout=60,
    )
    rec = {p["device"]: p for p in json.loads(r.stdout)["ports"]}[str(f)]
    assert "not a serial device (a regular file)" in rec["problem"] and "switched on" not in rec["problem"]


def test_ctrl_c_in_forked_workers_prints_no_worker_tracebacks(tmp_path):
    """``walk tune``'s candidates run in forked workers (engines.local_mapper): a Ctrl-C reached
    every worker, and each printed "Process ForkPoolWorker-N" and its traceback."""
    script = (
        "import sys, time\n"
        "from bioloidctl.engines import local_mapper\n"
        "def slow(a, b):\n"
        "    time.sleep(30)\n"
        "    return a\n"
        "print('started', flush=True)\n"
        "try:\n"
        "    list(local_mapper(2)(slow, [(1, 0), (2, 0)]))\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted', file=sys.stderr)\n"
    )
    pipe = subprocess.PIPE
    p = subprocess.Popen([sys.executable, "-c", script], stdout=pipe, stderr=pipe, text=True, start_new_session=True)
    assert p.stdout.readline().strip() == "started"
    time.sleep(1.0)  # the workers are forked and sleeping
    os.killpg(p.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    _, err = p.communicate(timeout=60)
    assert "interrupted" in err and "ForkPoolWorker" not in err and "Traceback" not in err, err


# --- the port before or after the command, the console ----------------------------------------------


def test_the_port_before_or_after_the_command(controller, cli):
    for args in (("controller", "--port", controller, "info"), ("controller", "info", "--port", controller)):
        r = cli(*args, "--format", "json")
        assert r.code == 0 and json.loads(r.out)["name"] == "CM-510", r.err
    r = cli("controller", "-P", controller, "info", "--port", controller, "--format", "json")
    assert r.code == 0, r.err  # the same port twice is fine
    r = cli("controller", "--port", controller, "info", "--port", "/dev/other")
    assert r.code == 2 and "two ports" in r.err
    r = cli("controller", "info")
    assert r.code == 2 and "give the controller's port" in r.err
    r = cli("servo", "scan", "--ids", "1-3", "--port", "sim://", "--format", "table")
    assert r.code == 0 and "3 servo(s)" in r.out, r.err
    r = cli("servo", "scan", "--port=sim://?ids=1-2", "--ids", "1-3", "--format", "table")
    assert r.code == 0 and "2 servo(s)" in r.out, r.err


def test_the_interactive_terminal_shows_what_the_controller_says(controller):
    import pty

    master, slave = pty.openpty()
    p = subprocess.Popen(
        [sys.executable, "-m", "bioloidctl", "controller", "terminal", "--port", controller],
        stdin=slave,
        stdout=slave,
        stderr=slave,
        close_fds=True,
    )
    os.close(slave)
    seen = b""
    try:
        deadline = time.monotonic() + 30
        while b"Ctrl-] quits" not in seen and time.monotonic() < deadline:
            seen += _read_some(master)
        os.write(master, b"v\r")
        deadline = time.monotonic() + 10
        while b"{[CM-510:emulated]}" not in seen and time.monotonic() < deadline:
            seen += _read_some(master)
        os.write(master, b"\x1d")  # Ctrl-] quits
        assert p.wait(20) == 0
    finally:
        if p.poll() is None:
            p.kill()
        os.close(master)
    assert b"{[CM-510:emulated]}" in seen, seen


def _read_some(fd: int) -> bytes:
    import select

    r, _, _ = select.select([fd], [], [], 0.2)
    if not r:
        return b""
    try:
        return os.read(fd, 4096)
    except OSError:
        return b""


# --- the restore, in process: every kind of failure -------------------------------------------------


class _Link:
    """An in-process serial line to an emulated CM-510 (what it answers is read back at once)."""

    name = "link"

    def __init__(self, cm) -> None:
        self.cm, self.buf = cm, bytearray()

    def write(self, data: bytes) -> None:
        self.buf += self.cm.feed(data)

    def read(self, n: int, timeout: float) -> bytes:
        out = bytes(self.buf[:n])
        del self.buf[:n]
        return out

    def reset_input(self) -> None:
        self.buf.clear()

    def close(self) -> None:
        pass


def _link_controller():
    from bioloidctl.controller.client import Controller, LinkSettings
    from bioloidctl.controller.emulator import CM510
    from bioloidctl.servo.simulator import SimBus

    _, data = _official()
    cm = CM510(SimBus.with_ids(range(1, 19)), data)
    return cm, Controller(_Link(cm), "link", LinkSettings(page_wait_s=0.0, timeout_s=0.2))


def _failing_on(ctrl, call: int, exc: BaseException):
    """``ctrl.write_page`` raising ``exc`` on its ``call``-th use (once: the restore's writes work)."""
    real, count = ctrl.write_page, [0]

    def write_page(n, data):
        count[0] += 1
        if count[0] == call:
            raise exc
        return real(n, data)

    ctrl.write_page = write_page


@pytest.mark.parametrize(
    "exc,cls,text",
    [
        (OSError(28, "No space left on device"), "ControllerError", "No space left on device"),
        (PortError("write failed: gone", where="link"), "PortError", "write failed: gone"),
        (KeyboardInterrupt(), "InterruptError", "interrupted"),
    ],
)
def test_every_failure_mid_write_restores_the_backup(tmp_path, exc, cls, text):
    cm, ctrl = _link_controller()
    before = bytes(cm.flash)
    f = _image_over(range(40, 46), tmp_path)
    _failing_on(ctrl, 4, exc)  # three pages written, then the fault
    with pytest.raises(Exception) as err:
        flash.download(ctrl, f.read_bytes(), list(range(40, 46)), tmp_path / "bk.bin", replace=True)
    assert type(err.value).__name__ == cls and text in str(err.value)
    assert "restored from" in str(err.value) and str(tmp_path / "bk.bin") in str(err.value)
    assert bytes(cm.flash) == before == (tmp_path / "bk.bin").read_bytes()


def test_a_bug_mid_write_restores_and_is_reported_as_a_bug(tmp_path):
    cm, ctrl = _link_controller()
    before = bytes(cm.flash)
    f = _image_over(range(40, 46), tmp_path)
    _failing_on(ctrl, 2, ZeroDivisionError("a bug"))
    with pytest.raises(ZeroDivisionError):
        flash.download(ctrl, f.read_bytes(), list(range(40, 46)), tmp_path / "bk.bin", replace=True)
    assert bytes(cm.flash) == before


def test_when_the_restore_fails_the_line_says_what_to_run(tmp_path):
    from bioloidctl.controller.client import ControllerError

    m, data = _official()
    _, ctrl = _link_controller()
    image = bytearray(
        img.splice(data, {k: replace(m.page(k + 10), number=k, next=0, exit=0) for k in range(1, 5)}, m.enable)
    )
    image[64] ^= 1  # page 0 too (the offsets), its checksum kept: the command needs --offsets
    image[31] = 0
    image[31] = (0xFF - sum(image[:512])) & 0xFF
    real, calls = ctrl.write_page, [0]

    def write_page(n, page):
        calls[0] += 1
        if calls[0] > 3:  # the fourth page written, and every write of the restore, fail
            raise ControllerError("no reply", where="link")
        return real(n, page)

    ctrl.write_page = write_page
    ctrl.port = "/dev/ttyUSB0?eol=cr"
    bk = tmp_path / "my backup.bin"
    with pytest.raises(ControllerError) as err:
        flash.download(ctrl, bytes(image), [0, 1, 2, 3, 4], bk, replace=True)
    msg = str(err.value)
    assert "restoring failed too (no reply)" in msg and "page(s) 0-2 written, page 3 perhaps in part" in msg, msg
    cmd = re.search(r"restore it with `([^`]+)`", msg).group(1)
    assert shlex.split(cmd) == [
        "bioloidctl",
        "controller",
        "download",
        str(bk),
        "--port",
        "/dev/ttyUSB0?eol=cr",
        "--pages",
        "1-3",
        "--offsets",
        "--replace",
    ]  # fmt: skip  (page 0 written, the backup's no offsets page: controller restore would not put it back)


@given(st.sets(st.integers(0, 300), min_size=1))
def test_page_lists_as_the_messages_write_them_read_back(nums):
    from bioloidctl.ranges import format_ranges, int_ranges

    text = format_ranges(sorted(nums))
    assert int_ranges(text, "a page", "--pages") == sorted(nums)
    assert ",," not in text and not re.search(r"(\d+)-\1\b", text)

"""Byte transports for the bus. The only module that imports pyserial.

* :class:`SerialTransport`: any port or URL pyserial accepts (``/dev/ttyUSB0``, ``COM3``,
  ``loop://``, ``rfc2217://…``), 8N1, default 1 Mbps.
* :class:`SimTransport`: the in-process simulator (``sim://``, ``sim://?ids=1-18``).
* :class:`TossTransport`: the bus through a CM-510/530 in toss mode (``cm510:/dev/ttyUSB0``).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Protocol
from urllib.parse import parse_qs, urlparse

from ..errors import PortError
from ..optional import interrupted
from .clock import REAL, Clock
from .simulator import Faults, SimBus, VirtualClock

DEFAULT_BAUD = 1_000_000
#: what Enter sends at a controller's console, by name (RoboPlus Terminal: CR LF)
EOLS = {"crlf": b"\r\n", "cr": b"\r", "lf": b"\n"}


class Transport(Protocol):
    name: str

    def write(self, data: bytes) -> None: ...

    def read(self, n: int, timeout: float) -> bytes: ...

    def reset_input(self) -> None: ...

    def close(self) -> None: ...


def parse_ids(text: str) -> list[int]:
    """``"1-18"``, ``"1,3,5"``, ``"1-6,9"`` → ids."""
    from ..errors import UsageError
    from ..ranges import int_ranges

    out = int_ranges(text, "an id", "--ids")
    for i in out:
        if not 0 <= i <= 253:
            raise UsageError(f"id {i} is outside 0…253", where="--ids")
    return out


#: what a host's USB-serial adapter adds to each write and to each reply it waits for on a
#: simulated bus with a virtual clock: half of the ≈ 1 ms a transaction owners measure through
#: USB-serial adapters at latency timer 1 (ax12-actuator.md §2), a guess at how it splits
USB_HALF_S = 0.0005


class SimTransport:
    """In-process simulated bus: writes go to the simulator, its replies are read back as they
    would arrive — after the faults of the relay between them (``duplicate``, ``split``,
    ``late`` by ``delay_ms``; the simulator itself drops and corrupts). ``clock``: the time the
    replies travel in (:mod:`.clock`; a bus on this transport uses it too; default the simulator's
    own); a :class:`~.simulator.VirtualClock` is advanced by each write's bytes on the wire (10
    bits a byte at the baud), each reply's return delay and bytes, and :data:`USB_HALF_S` for each."""

    def __init__(self, bus: SimBus, name: str = "sim://", baud: int | None = None, clock: Clock | None = None) -> None:
        import random

        self.bus = bus
        self.name = name
        self.baud = baud
        self.clock = clock if clock is not None else bus.clock
        self.pending: list[tuple[float, bytes]] = []  # (when it arrives, bytes), in order
        self.written = 0
        self.rng = random.Random(bus.faults.seed + 1)

    def write(self, data: bytes) -> None:
        self.written += len(data)
        f = self.bus.faults
        virtual = isinstance(self.clock, VirtualClock)
        byte_s = 10.0 / (self.baud or DEFAULT_BAUD)
        if virtual:
            self.clock.advance(USB_HALF_S + len(data) * byte_s)
        now = self.clock.monotonic()
        for sid, reply in self.bus.feed(bytes(data), self.baud):
            if virtual:
                self.clock.advance(self.bus.reply_delay_s(sid) + len(reply) * byte_s + USB_HALF_S)
                now = self.clock.monotonic()
            at = now
            if f.late and self.rng.random() < f.late:
                at += f.delay_ms / 1000.0
            if f.split and len(reply) > 2 and self.rng.random() < f.split:
                cut = self.rng.randrange(1, len(reply))
                self.pending += [(at, reply[:cut]), (at + max(f.delay_ms, 1.0) / 1000.0, reply[cut:])]
            else:
                self.pending.append((at, reply))
            if f.duplicate and self.rng.random() < f.duplicate:
                self.pending.append((at, reply))
        self.pending.sort(key=lambda x: x[0])

    def read(self, n: int, timeout: float) -> bytes:
        end = self.clock.monotonic() + timeout
        while True:
            now = self.clock.monotonic()
            out = bytearray()
            while self.pending and self.pending[0][0] <= now and len(out) < n:
                at, b = self.pending.pop(0)
                take = n - len(out)
                out += b[:take]
                if len(b) > take:
                    self.pending.insert(0, (at, b[take:]))
            if out or now >= end or not self.pending:  # nothing in flight: nothing will come
                return bytes(out)
            nxt = self.pending[0][0] if self.pending else end
            self.clock.sleep(max(0.0, min(nxt, end) - now))

    def reset_input(self) -> None:
        now = self.clock.monotonic()
        self.pending = [p for p in self.pending if p[0] > now]  # only what has arrived is flushed

    def close(self) -> None:
        pass


def _failures(serial_module) -> tuple[type[BaseException], ...]:
    """What a port that went away raises: pyserial's error, an ``OSError``, and on POSIX
    ``termios.error`` (a ``tcdrain``/``tcgetattr`` on a pty whose other end closed, or a pulled
    USB adapter: not an ``OSError``)."""
    errs: tuple[type[BaseException], ...] = (serial_module.SerialException, OSError)
    try:
        import termios

        errs += (termios.error,)
    except ImportError:  # pragma: no cover - Windows
        pass
    return errs


def _why(exc: BaseException) -> str:
    """A port failure in words (``termios.error`` carries ``(errno, text)``; pyserial's own text
    starts with what failed, which the caller says already)."""
    args = getattr(exc, "args", ())
    if type(exc).__name__ == "error" and len(args) == 2 and isinstance(args[1], str):  # termios.error
        text = f"[Errno {args[0]}] {args[1]}"
    else:
        text = str(exc) or type(exc).__name__
    for lead in ("read failed: ", "write failed: "):
        text = text.removeprefix(lead)
    return text


GONE = "the port went away (a pulled cable, or the controller switched off?)"


#: the locks this process holds, by :func:`device_key`: [file descriptor, how many opens]
_HELD: dict[str, list[int]] = {}


def _lock_dir() -> Path:
    base = os.environ.get("XDG_RUNTIME_DIR")
    if base and os.path.isdir(base):
        return Path(base) / "bioloidctl"
    return Path(tempfile.gettempdir()) / f"bioloidctl-{os.getuid() if hasattr(os, 'getuid') else 'user'}"


def device_key(device: str) -> str:
    """What a lock is taken on: the device's real path (``/dev/ttyUSB0`` and a udev symlink to it
    share one) and, for a character device, the time its node was made (``st_ctime_ns``). A pty's
    number (``/dev/pts/7``) is given again once its emulator has gone, and a replugged adapter
    gets a new node: a client still holding the old one (retrying, restoring) holds that one, not
    the new device that came by the same name."""
    import stat

    real = os.path.realpath(device)
    try:
        st = os.stat(real)
    except OSError:
        return real
    return f"{real}@{st.st_ctime_ns}" if stat.S_ISCHR(st.st_mode) else real


def lock_path(device: str) -> Path:
    """The lock file of ``device`` (:func:`device_key`), in ``$XDG_RUNTIME_DIR/bioloidctl`` or
    ``/tmp/bioloidctl-UID``."""
    from urllib.parse import quote

    return _lock_dir() / (quote(device_key(device), safe="") + ".lock")


def _sweep_stale(path: Path) -> None:
    """Remove the lock files of earlier nodes of the same device (other ``@ctime`` keys) that no
    process holds: a pty number's past emulators leave one each."""
    import fcntl

    stem = path.name.rsplit("%40", 1)[0]
    try:
        others = [p for p in path.parent.glob(f"{stem}%40*.lock") if p.name != path.name]
    except OSError:
        return
    for other in others:
        try:
            fd = os.open(other, os.O_RDWR)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            os.unlink(other)  # held while removed: nobody can take a node that is gone
        except OSError:
            pass
        finally:
            os.close(fd)


def lock_holder(device: str) -> int | None:
    """The pid of the other bioloidctl that holds ``device`` now (None when none does)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: ports are exclusive there
        return None
    real = device_key(device)
    if real in _HELD:
        return os.getpid()
    try:
        fd = os.open(lock_path(device), os.O_RDONLY)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
            return int(text) if text.isdigit() else 0
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def _lock(device: str) -> str | None:
    """Take ``device``'s lock file for this process (a second open in this process shares it):
    the real path to give back to :func:`_unlock`, or None when locks are not available here. A
    device another bioloidctl holds is a :class:`PortError` naming its pid."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: ports are exclusive there
        return None
    real = device_key(device)
    if real in _HELD:
        _HELD[real][1] += 1
        return real
    path = lock_path(device)
    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
    except OSError:  # no place for a lock file: the device's own exclusive open still guards it
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
        os.close(fd)
        who = f", pid {text}" if text.isdigit() else ""
        raise PortError(f"busy: used by another bioloidctl{who}; wait for it to finish", where=device) from None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
    _HELD[real] = [fd, 1]
    _sweep_stale(path)
    return real


def _unlock(real: str | None) -> None:
    if real is None or real not in _HELD:
        return
    held = _HELD[real]
    held[1] -= 1
    if held[1] <= 0:
        del _HELD[real]
        try:
            os.ftruncate(held[0], 0)  # no pid left behind: the next holder writes its own
        except OSError:
            pass
        os.close(held[0])  # releases the flock


#: drains retried after a signal interrupted them, before a last one whose failure counts
EINTR_TRIES = 100


def _eintr(exc: BaseException) -> bool:
    """``exc`` is a call interrupted by a signal (EINTR): an ``OSError``'s errno, or the first
    argument of a ``termios.error``, which is no ``OSError``."""
    import errno

    code = getattr(exc, "errno", None)
    if code is None and exc.args and isinstance(exc.args[0], int):
        code = exc.args[0]
    return code == errno.EINTR


class SerialTransport:
    """A pyserial port (8N1). ``timeout`` per read call is set from the bus.

    A device (not a ``xxx://`` URL) is opened exclusively: a lock file holding this process's
    pid (:func:`lock_path`), so that a second bioloidctl is told who has it, and pyserial's
    ``exclusive=True`` (``flock`` on the device), so that other programs that lock are kept out
    too. A port that fails after it opened (a ``termios.error`` too) is a :class:`PortError`."""

    def __init__(self, port: str, baud: int = DEFAULT_BAUD) -> None:
        try:
            import serial
        except ImportError as exc:
            if interrupted(exc):
                raise KeyboardInterrupt from None
            raise PortError("pyserial is needed for serial ports: pip install pyserial", where=port) from None
        self.name = port
        self._serial = serial
        self._errors = _failures(serial)
        is_url = "://" in port
        shared = not is_url and device_key(port) in _HELD  # this process has it open already
        self._lock = None if is_url else _lock(port)
        try:
            self.ser = serial.serial_for_url(
                port, baudrate=baud, timeout=0.01, write_timeout=1.0, exclusive=None if is_url or shared else True
            )
        except (*self._errors, ValueError) as exc:
            _unlock(self._lock)
            if "exclusively lock" in str(exc):
                raise PortError(
                    "busy: another program holds it (RoboPlus, a terminal, another bioloidctl)", where=port
                ) from None
            code = getattr(exc, "errno", None)
            if isinstance(code, int) and code > 0:  # pyserial's "[Errno 2] could not open port P: [Errno 2] …"
                raise PortError(f"cannot open: {os.strerror(code)} (errno {code})", where=port) from None
            raise PortError(f"cannot open: {_why(exc)}", where=port) from None
        except BaseException:
            _unlock(self._lock)
            raise

    def write(self, data: bytes) -> None:
        try:
            self.ser.write(data)
            for _ in range(EINTR_TRIES):  # a signal during the drain (a Ctrl-C a command holds back)
                try:
                    self.ser.flush()  # tcdrain: termios does not retry EINTR as os calls do (PEP 475)
                    break
                except self._errors as exc:
                    if not _eintr(exc):
                        raise
            else:
                self.ser.flush()
        except self._errors as exc:
            raise PortError(f"write failed ({_why(exc)}): {GONE}", where=self.name) from None

    def read(self, n: int, timeout: float) -> bytes:
        """Up to ``n`` bytes within ``timeout`` s; with ``timeout`` 0, what has arrived already."""
        deadline = time.monotonic() + max(0.0, timeout)
        out = bytearray()
        try:
            while len(out) < n:
                left = max(0.0, deadline - time.monotonic())
                self.ser.timeout = left  # 0: only what is waiting (pyserial does not block)
                chunk = self.ser.read(n - len(out))
                if not chunk:
                    break
                out += chunk
        except self._errors as exc:
            raise PortError(f"read failed ({_why(exc)}): {GONE}", where=self.name) from None
        return bytes(out)

    def read_some(self, n: int, timeout: float) -> bytes:
        """Up to ``n`` bytes: what has arrived, as soon as one has (b"" at the deadline)."""
        try:
            self.ser.timeout = max(0.0, timeout)
            first = self.ser.read(1)
            if not first:
                return b""
            more = min(n - 1, self.ser.in_waiting)
            return first + (self.ser.read(more) if more > 0 else b"")
        except self._errors as exc:
            raise PortError(f"read failed ({_why(exc)}): {GONE}", where=self.name) from None

    def reset_input(self) -> None:
        try:
            self.ser.reset_input_buffer()
        except self._errors:  # a dead port says so at the next write or read
            pass

    def close(self) -> None:
        try:
            self.ser.close()
        except Exception:  # closing a dead port must not mask the real error
            pass
        finally:
            _unlock(self._lock)
            self._lock = None


class TossTransport:
    """The servo bus through a CM-510/530 in toss mode (``cm510:DEVICE``): the PC side stays at
    57600 bps, the controller relays raw Protocol 1.0 bytes to its 1 Mbps bus and the replies
    back. Entering toss mode is a line typed at the manage console (``toss`` by default, as
    owners report for the CM-510; ``?toss=t`` for the CM-5's ``t``; ``?eol=cr|lf|crlf``); what it
    answers is not public, so it is read and dropped, not checked. Nothing leaves toss mode but a
    reset (the MODE button or power). Writes are paced to the line (10 bits a byte at 57600 bps):
    an 18-servo SYNC_WRITE of goal and speed (~98 bytes) takes ~17 ms."""

    BAUD = 57600
    #: the bus's reply timeout must cover a request and its reply at 57600 plus the relay
    MIN_TIMEOUT_S = 0.04
    SETTLE_S = 0.15

    def __init__(self, spec: str) -> None:
        from ..errors import UsageError

        dev, _, query = spec[len("cm510:") :].partition("?")
        if not dev:
            raise UsageError("cm510:DEVICE names the controller's serial port, e.g. cm510:/dev/ttyUSB0", where=spec)
        q = parse_qs(query)
        toss = q.get("toss", ["toss"])[-1]
        eol = q.get("eol", ["crlf"])[-1]
        unknown = set(q) - {"toss", "eol"}
        if unknown or eol not in EOLS or toss not in ("toss", "t", "ltoss"):
            raise UsageError("cm510:DEVICE?toss=toss|t|ltoss&eol=crlf|cr|lf", where=spec)
        self.name = spec
        self.serial = SerialTransport(dev, self.BAUD)
        self._free_at = 0.0
        self.serial.reset_input()
        self.serial.write(toss.encode("ascii") + EOLS[eol])
        time.sleep(self.SETTLE_S)
        self.entered = self.serial.read(256, 0.05)  # its answer ("tossmode" on a CM-5), kept, unchecked
        self.serial.reset_input()

    def write(self, data: bytes) -> None:
        now = time.monotonic()
        if self._free_at > now:
            time.sleep(self._free_at - now)
        self.serial.write(data)
        self._free_at = max(now, self._free_at) + len(data) * 10.0 / self.BAUD

    def read(self, n: int, timeout: float) -> bytes:
        return self.serial.read(n, timeout)

    def read_some(self, n: int, timeout: float) -> bytes:
        return self.serial.read_some(n, timeout)

    def reset_input(self) -> None:
        self.serial.reset_input()

    def close(self) -> None:
        self.serial.close()


def min_timeout_s(port: str) -> float:
    """The smallest reply timeout that fits the link of ``port`` (57600 bps through a controller)."""
    return TossTransport.MIN_TIMEOUT_S if port.startswith("cm510:") else 0.0


def latency_timer_ms(port: str) -> int | None:
    """The FTDI/USB-serial latency timer of a Linux ``/dev/ttyUSBn`` port (None if not known)."""
    if not sys.platform.startswith("linux"):
        return None
    dev = os.path.basename(os.path.realpath(port))
    path = f"/sys/bus/usb-serial/devices/{dev}/latency_timer"
    try:
        with open(path, encoding="ascii") as fh:
            return int(fh.read().strip())
    except (OSError, ValueError):
        return None


def latency_warning(port: str) -> str | None:
    ms = latency_timer_ms(port)
    if ms is None or ms <= 1:
        return None
    dev = os.path.basename(os.path.realpath(port))
    return (
        f"{port}: the USB-serial latency timer is {ms} ms, so every transaction waits ~{ms} ms; fix: "
        f"echo 1 | sudo tee /sys/bus/usb-serial/devices/{dev}/latency_timer "
        '(or a udev rule: ATTR{latency_timer}="1")'
    )


def parse_presets(items: list[str], where: str = "--set") -> dict[int, dict[str, int]]:
    """``["5:present_temperature=75", "3:error=32"]`` → ``{5: {"present_temperature": 75}, …}``."""
    from ..errors import UsageError
    from .control_table import register

    out: dict[int, dict[str, int]] = {}
    for item in items:
        head, _, value = item.partition("=")
        sid, _, name = head.partition(":")
        try:
            i, v = int(sid), int(value)
            if name != "error":
                register(name)
        except (ValueError, UsageError):
            raise UsageError(f"{item!r}: expected ID:REGISTER=VALUE (or ID:error=BITS)", where=where) from None
        out.setdefault(i, {})[name] = v
    return out


#: the settings a sim:// URL takes
SIM_KEYS = ("ids", "fault", "baud", "dup", "set", "bench", "clock")
CLOCKS = ("wall", "virtual")


def sim_bus(port: str, clock: Clock = REAL) -> SimBus:
    """The simulator a ``sim://`` URL describes: ``ids=1-18``, ``fault=drop=0.01,late=0.5,delay=30``
    (see :class:`~.simulator.Faults`), ``baud=N`` (the bus's speed), ``dup=3,5`` (a second servo
    with each id), ``set=5:present_temperature=75;…``, ``bench=arm_mm=100,mass_g=200,actuator=FILE``
    (each servo swings an arm: :class:`~.bench.Bench`), ``clock=wall|virtual`` (the servos' time:
    ``clock``, default the wall clock, or one the bus's traffic advances,
    :class:`~.simulator.VirtualClock`)."""
    from ..errors import UsageError

    url = urlparse(port)
    q = parse_qs(url.query, keep_blank_values=True)
    unknown = sorted(set(q) - set(SIM_KEYS))
    if unknown or url.netloc or url.path not in ("", "/"):
        what = f"unknown setting {unknown[0]!r}" if unknown else f"unexpected {(url.netloc + url.path)!r}"
        raise UsageError(f"{what}; sim:// takes ?{'=…&'.join(SIM_KEYS)}=…", where=port)
    for k, v in q.items():
        if len(v) > 1:
            raise UsageError(f"{k} is given {len(v)} times", where=port)
    ids = parse_ids(q.get("ids", ["1-18"])[0])
    faults = Faults.parse(q.get("fault", [""])[0])
    try:
        baud = int(q["baud"][0]) if "baud" in q else None
        dups = [int(x) for x in q.get("dup", [""])[0].split(",") if x]
    except ValueError:
        raise UsageError("sim://: baud and dup take integers", where=port) from None
    presets = parse_presets([x for x in q.get("set", [""])[0].split(";") if x], where=port)
    clock_name = q.get("clock", ["wall"])[0]
    if clock_name not in CLOCKS:
        raise UsageError(f"clock={clock_name!r}: use wall or virtual", where=port)
    kw: dict = {"clock": VirtualClock() if clock_name == "virtual" else clock}
    if "bench" in q:
        from .bench import Bench, BenchServo

        bench = Bench.parse(q["bench"][0], where="sim:// bench")
        kw["factory"] = lambda i, _pos, clk: BenchServo(i, bench, clk)
    return SimBus.with_ids(ids, duplicates=dups, presets=presets, faults=faults, baud=baud, **kw)


def serial_ports() -> list[dict[str, str]]:
    """The serial ports of this machine (pyserial's list, USB adapters first), each ``device``,
    ``description``, ``hwid``; plus the paths in ``BIOLOIDCTL_PORTS`` (comma-separated: ptys of
    the emulators, which no list shows)."""
    out: list[dict[str, str]] = []
    try:
        from serial.tools import list_ports

        for p in sorted(list_ports.comports(), key=lambda p: ("USB" not in (p.hwid or ""), p.device)):
            out.append({"device": p.device, "description": p.description or "", "hwid": p.hwid or ""})
    except ImportError:  # pragma: no cover - pyserial is a dependency
        pass
    for extra in [x.strip() for x in os.environ.get("BIOLOIDCTL_PORTS", "").split(",") if x.strip()]:
        if all(e["device"] != extra for e in out):
            out.append({"device": extra, "description": "from BIOLOIDCTL_PORTS", "hwid": ""})
    return out


def open_problem(device: str) -> str | None:
    """Why ``device`` cannot be opened, with the fix (None when it opens)."""
    import errno
    import stat

    try:
        mode = os.stat(device).st_mode
    except OSError:
        mode = None
    if mode is not None and not stat.S_ISCHR(mode):
        what = "a regular file" if stat.S_ISREG(mode) else "a folder" if stat.S_ISDIR(mode) else "not a device"
        return f"not a serial device ({what}): name the adapter's port (/dev/ttyUSB0, COM3) or an emulator's pty"
    pid = lock_holder(device)
    if pid is not None and pid != os.getpid():
        return f"busy: used by another bioloidctl{f', pid {pid}' if pid else ''}"
    try:
        fd = os.open(device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    except OSError as exc:
        if exc.errno in (errno.EACCES, errno.EPERM):
            return (
                "permission denied: add yourself to the dialout group (sudo usermod -aG dialout $USER, "
                'then log in again) or add a udev rule (MODE="0666")'
            )
        if exc.errno == errno.EBUSY:
            return "busy: another program holds it (RoboPlus, a terminal, another bioloidctl)"
        if exc.errno == errno.ENOENT:
            return "no such device: is the adapter plugged in?"
        return f"cannot open: {exc.strerror}"
    try:
        import fcntl

        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            fcntl.flock(fd, fcntl.LOCK_UN)
        except OSError:
            return "busy: another program holds it (RoboPlus, a terminal, another bioloidctl)"
    finally:
        os.close(fd)
    return None


def servos_answer(device: str, baud: int, ids: range = range(1, 26), timeout: float = 0.03) -> list[int]:
    """The ids that answer a Protocol 1.0 PING on ``device`` at ``baud`` (the first one found:
    a probe, not a scan); [] when none does or the port fails."""
    from . import protocol as P

    try:
        t = SerialTransport(device, baud)
    except PortError:
        return []
    try:
        for i in ids:
            t.reset_input()
            t.write(P.instruction(i, P.PING))
            for pkt in P.StreamDecoder().feed(t.read(6, timeout)):
                if pkt.id == i:
                    return [i]
    except PortError:
        return []
    finally:
        t.close()
    return []


def console_answers(device: str, timeout: float = 0.3) -> bool:
    """Whether a controller's manage console answers a ``v`` line on ``device`` at 57600 bps
    (``{[`` opens every reply of the motion editor: ``../shared/docs/cm510.md`` §3)."""
    try:
        t = SerialTransport(device, 57600)
    except PortError:
        return False
    try:
        t.reset_input()
        t.write(b"v" + EOLS["crlf"])
        return b"{[" in t.read(64, timeout)
    except PortError:
        return False
    finally:
        t.close()


def resolve_port(port: str, answers: Callable[[str], bool] | None = None) -> str:
    """``auto`` → the only serial port there is; of several, the only one where ``answers(device)``
    (else an error listing them); anything else as is."""
    from ..errors import PortError

    if port != "auto":
        return port
    found = [p["device"] for p in serial_ports()]
    if len(found) == 1:
        return found[0]
    if not found:
        raise PortError(
            "no serial port found: is the adapter plugged in (USB2Dynamixel, LN-101, U2D2)? "
            "`bioloidctl ports` lists what answers",
            where="--port auto",
        )
    if answers is None:
        raise PortError(f"{len(found)} serial ports ({', '.join(found)}): name one", where="--port auto")
    ok = [d for d in found if open_problem(d) is None and answers(d)]
    if len(ok) == 1:
        return ok[0]
    if ok:
        raise PortError(f"{len(ok)} serial ports answer ({', '.join(ok)}): name one", where="--port auto")
    raise PortError(
        f"{len(found)} serial ports ({', '.join(found)}) and none answers: is the robot switched on? "
        "`bioloidctl ports` says what each one is",
        where="--port auto",
    )


def _auto(port: str, baud: int) -> str:
    """``auto`` and ``cm510:auto`` resolved: of several ports the one whose servos answer at
    ``baud`` (a controller's console, for ``cm510:``)."""
    if port == "auto":
        return resolve_port(port, lambda d: bool(servos_answer(d, baud)))
    if port == "cm510:auto" or port.startswith("cm510:auto?"):
        return "cm510:" + resolve_port("auto", console_answers) + port[len("cm510:auto") :]
    return port


def open_transport(port: str, baud: int = DEFAULT_BAUD, clock: Clock = REAL) -> Transport:
    """``sim://[?ids=1-18&fault=drop=0.01&baud=57600&dup=3]`` → the in-process simulator (see
    :func:`sim_bus`; ``clock``: the time it runs in, :mod:`.clock`); ``cm510:DEVICE`` → the bus
    through a controller in toss mode; anything else → pyserial."""
    if port.startswith("manage:"):
        from ..errors import UsageError

        raise UsageError(
            "manage:DEVICE is the controller in manage mode, which only motion capture takes here; the servo bus "
            f"through the controller is cm510:{port[len('manage:') :] or 'DEVICE'} (toss mode)",
            where="--port",
        )
    given = port
    port = _auto(port, baud)
    if port.startswith("sim://"):
        return SimTransport(sim_bus(port, clock), port, baud)  # the bus's own clock (a URL's virtual)
    if port.startswith("cm510:"):
        t: Transport = TossTransport(port)
    else:
        t = SerialTransport(port, baud)
    if given != port:  # errors name the port auto picked
        t.name = f"{t.name} (--port {given})"
        if isinstance(t, TossTransport):
            t.serial.name = t.name
    return t

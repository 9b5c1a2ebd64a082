"""Batch input and output in chunks: JSON Lines read :data:`CHUNK` lines at a time, each chunk
computed as one batch and written before the next is read, so memory stays flat with the number
of lines and output order is input order.

A bad line is reported with its line number: by default the lines before it are written and the
command stops there (exit 1); with ``--keep-going`` it becomes an ``{"error": …, "line": N}``
record in its place and the rest goes on (exit 1 at the end).

Pose lines take a fast path (``{"angles_deg": {id: deg}}`` with nothing else that names a pose):
one dictionary walk a line, validation per chunk; anything else goes through
:func:`bioloidctl.model.pose.from_record`, which also gives the precise message for a bad line.
JSON is parsed and written with ``orjson`` when it is installed (the stdlib otherwise).
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import BioloidError, InputError
from ..model.robot import Robot
from .plain import NOISE

#: BIOLOIDCTL_NO_FAST=1 turns the whole-chunk decoders off (every line one by one; for tests)
WHOLE_CHUNKS = not os.environ.get("BIOLOIDCTL_NO_FAST")

CHUNK = 8192
#: an angle beyond this is not a joint angle (and would make the kinematics meaningless)
MAX_ABS_DEG = 360.0

try:  # the fast JSON codec, if present
    import orjson as _orjson

    def loads(b: bytes) -> Any:
        return _orjson.loads(b)

    _OPTS = _orjson.OPT_SERIALIZE_NUMPY

    def dumps(obj: Any) -> bytes:
        return _orjson.dumps(obj, option=_OPTS)

    DecodeError: type[Exception] = _orjson.JSONDecodeError
except ImportError:  # pragma: no cover - orjson is a dependency; the stdlib still works

    def loads(b: bytes) -> Any:
        return json.loads(b)

    def dumps(obj: Any) -> bytes:
        return json.dumps(obj, default=_np_default).encode()

    DecodeError = json.JSONDecodeError


def _np_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(type(o))


def tidy(a: np.ndarray, digits: int = 15) -> np.ndarray:
    """As :func:`~bioloidctl.cli.plain.clean`: noise below :data:`NOISE` rounded to ``digits``
    decimals (1.2e-17 → 0), no −0.0, every other value exactly as computed."""
    a = np.asarray(a, dtype=np.float64)
    out = np.where(np.abs(a) < NOISE, np.round(a, digits), a)
    out += 0.0
    return out


def raw_lines(source: str) -> Iterator[tuple[int, bytes]]:
    """``(line number, bytes)`` of the non-blank lines of a file or ``-`` (stdin)."""
    from .common import read_lines

    return read_lines(source, binary=True)


def parse(line: bytes, where: str) -> Any:
    try:
        return loads(line)
    except (DecodeError, ValueError, RecursionError) as exc:
        msg = str(exc).split(":")[0] if str(exc) else type(exc).__name__
        raise InputError(f"not valid JSON ({msg})", where=where) from None


@dataclass
class Chunk:
    """Lines ``linenos`` and their outcome in order: ``rows[k]`` is the index into ``values`` of
    line k, or −1 where ``errors[k]`` holds its message. ``stop``: the error that ends the batch
    (without ``--keep-going``), after the lines before it."""

    values: list[Any] = field(default_factory=list)
    linenos: list[int] = field(default_factory=list)
    rows: list[int] = field(default_factory=list)
    errors: dict[int, str] = field(default_factory=dict)
    labels: list[str] = field(default_factory=list)
    stop: BioloidError | None = None
    keep_going: bool = False


def chunks(source: str, parse_one, keep_going: bool, size: int = CHUNK) -> Iterator[Chunk]:
    """Chunks of parsed lines: ``parse_one(obj, where)`` turns a JSON value into a row (raising a
    :class:`BioloidError` for a bad one). A chunk's lines are decoded in one call when they are
    all valid JSON (the common case), line by line otherwise."""
    where_base = "stdin" if source == "-" else source
    batch: list[tuple[int, bytes]] = []
    for item in raw_lines(source):
        batch.append(item)
        if len(batch) >= size:
            ch = _chunk(batch, where_base, parse_one, keep_going)
            yield ch
            if ch.stop is not None:
                return
            batch = []
    if batch:
        yield _chunk(batch, where_base, parse_one, keep_going)


class Labels:
    """``"<source>:<line>"`` of a chunk's lines, made when asked for (most never are)."""

    def __init__(self, base: str, linenos: list[int]) -> None:
        self.base, self.linenos = base, linenos

    def __getitem__(self, i: int) -> str:
        return f"{self.base}:{self.linenos[i]}"

    def __len__(self) -> int:
        return len(self.linenos)

    def __iter__(self):
        return (f"{self.base}:{n}" for n in self.linenos)


def _chunk(batch: list[tuple[int, bytes]], where_base: str, parse_one, keep_going: bool) -> Chunk:
    ch = Chunk(keep_going=keep_going)
    try:
        objs = loads(b"[" + b",".join(line for _, line in batch) + b"]")
        if len(objs) != len(batch):  # a line holding two values: find it line by line
            raise ValueError
    except (DecodeError, ValueError, RecursionError):
        objs = None
    many = getattr(parse_one, "many", None) if WHOLE_CHUNKS else None
    if objs is not None and many is not None:
        values = many(objs)  # the whole chunk at once when every line is the common form
        if values is not None:
            ch.values = values
            ch.linenos = [n for n, _ in batch]
            ch.rows = list(range(len(batch)))
            ch.labels = Labels(where_base, ch.linenos)  # type: ignore[assignment]
            return ch
    for k, (lineno, line) in enumerate(batch):
        where = f"{where_base}:{lineno}"
        try:
            obj = objs[k] if objs is not None else parse(line, where)
            v = parse_one(obj, where)
        except BioloidError as exc:
            if not keep_going:
                ch.stop = InputError(exc.message, where=exc.where or where)
                return ch
            ch.rows.append(-1)
            ch.errors[len(ch.rows) - 1] = str(exc)
            ch.linenos.append(lineno)
            continue
        ch.rows.append(len(ch.values))
        ch.values.append(v)
        ch.linenos.append(lineno)
        ch.labels.append(where)
    return ch


class PoseParser:
    """Pose lines → rows of degrees in the model's motor order (``__call__(obj, where)``)."""

    def __init__(self, robot: Robot) -> None:
        from ..model import pose as posemod

        self.robot = robot
        self.n = len(robot.motor_ids)
        self.col = {str(m): j for j, m in enumerate(robot.motor_ids)}
        self.keys = [str(m) for m in robot.motor_ids]
        self.zero = [0.0] * self.n
        self._slow = posemod.from_record
        #: the input ``angles_deg`` objects of the last chunk :meth:`many` took (None otherwise)
        self.last_dicts: list[dict] | None = None
        self.last_exact = False  # whether those hold exactly the chunk's angles (floats, tidy)

    def many(self, objs: list[Any]) -> np.ndarray | None:
        """A chunk of ``{"angles_deg": {every id, in order}}`` lines as ``(N, n)`` degrees, or
        ``None`` when any line is another form (then each goes through :meth:`__call__`)."""
        import itertools
        from operator import itemgetter

        self.last_dicts = None
        if not all(map(dict.__instancecheck__, objs)):
            return None
        forms = set(map(frozenset, objs))  # the key sets of the lines (a handful at most)
        if not all("angles_deg" in f and "positions" not in f and "pose" not in f for f in forms):
            return None
        A = list(map(itemgetter("angles_deg"), objs))
        if not all(map(dict.__instancecheck__, A)) or not all(map(self.keys.__eq__, map(list, A))):
            return None
        rows = list(map(list, map(dict.values, A)))
        types = set(map(type, itertools.chain.from_iterable(rows)))
        if not types <= {float, int}:
            return None
        q = np.array(rows, dtype=np.float64).reshape(len(rows), self.n)
        self.last_dicts = A  # type: ignore[assignment]
        # the input's numbers are what would be written: floats, tidy already, no −0.0
        self.last_exact = types == {float} and bool((tidy(q) == q).all()) and not np.signbit(q[q == 0]).any()
        return q

    def __call__(self, obj: Any, where: str) -> list[float] | np.ndarray:
        if type(obj) is dict:
            a = obj.get("angles_deg")
            if type(a) is dict and "positions" not in obj and "pose" not in obj:
                try:
                    if len(a) == self.n:  # every id: one lookup each (a missing id: the slow path)
                        row = [a[k] for k in self.keys]
                    else:
                        row = self.zero.copy()
                        col = self.col
                        for k, v in a.items():
                            row[col[k]] = v
                    for v in row:  # numbers only (a bool is not a number here)
                        t = type(v)
                        if t is not float and t is not int:
                            raise TypeError
                    return row
                except (KeyError, TypeError):
                    pass  # the slow path says what is wrong
        q = self._slow(self.robot, obj, where)
        self.check(q[None], [where])
        return q

    def check(self, q: np.ndarray, labels: list[str]) -> None:
        """Every value finite and a plausible joint angle (±360°)."""
        bad = ~(np.abs(q) <= MAX_ABS_DEG)
        if bad.any():
            i, j = map(int, np.argwhere(bad)[0])
            raise InputError(f"id {self.robot.motor_ids[j]}: {q[i, j]:g}° is not a joint angle", where=labels[i])

    def stack(self, ch: Chunk) -> np.ndarray:
        """The chunk's rows as ``(m, n)`` degrees; a value beyond ±360° (or not finite) ends the
        chunk there (``stop``) or, with ``keep_going``, turns its line into an error."""
        if len(ch.values) == 0:
            return np.zeros((0, self.n))
        q = np.asarray(ch.values, dtype=np.float64).reshape(len(ch.values), self.n)
        bad = ~(np.abs(q) <= MAX_ABS_DEG).all(axis=1)
        if not bad.any():
            return q
        keep = ~bad
        for r in np.nonzero(bad)[0]:
            j = int(np.argmax(~(np.abs(q[r]) <= MAX_ABS_DEG)))
            msg = f"{ch.labels[r]}: id {self.robot.motor_ids[j]}: {q[r, j]:g}° is not a joint angle"
            k = ch.rows.index(int(r))
            if ch.keep_going:
                ch.errors[k] = msg
                ch.rows[k] = -1
            else:
                ch.stop = InputError(msg)
                del ch.rows[k:], ch.linenos[k:]
                keep[r:] = False
                break
        idx = np.cumsum(keep) - 1
        ch.rows = [int(idx[r]) if r >= 0 else -1 for r in ch.rows]
        ch.labels = [lab for lab, kp in zip(ch.labels, keep) if kp]
        self.last_dicts = None  # rows were dropped: the dicts no longer line up
        return q[keep]


class LimitWarnings:
    """The joint-limit warnings of a batch: the first :data:`SHOWN` one by one, then a count."""

    SHOWN = 20

    def __init__(self, robot: Robot, warn) -> None:
        self.robot, self.warn, self.count = robot, warn, 0

    def check(self, q: np.ndarray, labels: list[str]) -> None:
        from ..model import pose as posemod

        for v in posemod.limit_violations(self.robot, q):
            self.count += 1
            if self.count <= self.SHOWN:
                self.warn(f"{labels[v.index]}: {v.message()}")

    def close(self) -> None:
        if self.count > self.SHOWN:
            self.warn(f"… {self.count - self.SHOWN} more joint values beyond the limits ({self.count} in all)")


def row_texts(a: np.ndarray) -> list[bytes]:
    """The JSON text of each row of ``a`` ``(N, …)`` without its outer brackets, from one encoder
    call: ``[[1.0,2.0],[3.0,4.0]]`` → ``[b"1.0,2.0", b"3.0,4.0"]`` (a 3-D array's rows keep
    their inner ``],[``)."""
    if len(a) == 0:
        return []
    d = a.ndim
    text = dumps(np.ascontiguousarray(a))[d:-d]
    return text.split(b"]" * (d - 1) + b"," + b"[" * (d - 1))


def row_texts_of_dicts(dicts: list[dict]) -> list[bytes]:
    """The JSON text of each flat ``{key: number}`` dict without its braces, from one call."""
    if not dicts:
        return []
    return dumps(dicts)[2:-2].split(b"},{")


def dumps_lines(records: list[dict], first_key: str) -> bytes:
    """JSON Lines of ``records`` (dicts whose first key is ``first_key``) in one encoder call:
    the same bytes as one :func:`dumps` a record, joined by newlines."""
    if not records:
        return b""
    body = dumps(records)[1:-1]
    sep = b',{"' + first_key.encode() + b'":'
    out = body.replace(b"}" + sep, b"}\n" + sep[1:])
    if out.count(b"\n") != len(records) - 1:  # the key text inside a value: do it one by one
        return b"".join(dumps(r) + b"\n" for r in records)
    return out + b"\n"


def error_record(msg: str, lineno: int) -> bytes:
    return dumps({"error": msg, "line": lineno}) + b"\n"


def write(parts: list[bytes]) -> None:
    out = sys.stdout.buffer
    out.write(b"".join(parts))
    out.flush()


__all__ = [
    "CHUNK",
    "Chunk",
    "LimitWarnings",
    "PoseParser",
    "chunks",
    "dumps",
    "dumps_lines",
    "error_record",
    "loads",
    "tidy",
    "write",
]

"""Plain-text values as users type them and JSON as written, with no typer, rich or numpy
import: what the start-up fast path (:mod:`bioloidctl.cli.fast`), the typer commands and the
batch engine share, so that all produce the same bytes."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Iterator
from typing import Any

from ..errors import InputError, UsageError
from ..rounding import DECADES, NOISE, POW10, SIGNIFICANT, clean, round_float  # noqa: F401 (the rule's names here too)


def parse_id_values(text: str, what: str) -> dict[int, float]:
    """``"1=-45,8=45"`` → ``{1: -45.0, 8: 45.0}``."""
    out: dict[int, float] = {}
    for item in [s for s in re.split(r"[,\s]+", text.strip()) if s]:
        if "=" not in item:
            raise UsageError(f"{item!r} is not ID=VALUE", where=what)
        k, v = item.split("=", 1)
        try:
            mid = int(k)
        except ValueError:
            raise UsageError(f"{k!r} is not a motor id", where=what) from None
        try:
            val = float(v)
        except ValueError:
            raise UsageError(f"{v!r} (id {mid}) is not a number", where=what) from None
        if not math.isfinite(val):
            raise UsageError(f"{v!r} (id {mid}) is not finite", where=what)
        if mid in out:
            raise UsageError(f"id {mid} is given twice", where=what)
        out[mid] = val
    return out


def parse_list(text: str | None) -> list[str] | None:
    if text is None:
        return None
    items = [s.strip() for s in text.split(",") if s.strip()]
    return items or None


#: the number rule is :mod:`bioloidctl.rounding`'s (a base module: ``sim`` and ``servo`` write by it
#: too); its names are here as well, where the commands and the batch writers take them


def number(v: float, digits: int = 1) -> str:
    """``v`` with ``digits`` decimals for a table, never ``-0.0`` (what rounds to zero is zero)."""
    t = f"{v:.{digits}f}"
    return t[1:] if t.startswith("-") and float(t) == 0 else t


#: the longest line a batch input (JSON Lines) may have: a pose record is under a kilobyte, a
#: line of fk's output with every frame a few; beyond this it is not a record (``/dev/zero``)
MAX_LINE_BYTES = 16 * 1024 * 1024


def open_input(source: str, binary: bool = False):
    """The file ``source`` or stdin (``-``), as bytes or UTF-8 text: a regular file or a pipe
    (a FIFO, ``<(…)``); a missing file, a folder, a device or a socket is a one-line
    :class:`InputError`. The caller closes it unless it is stdin."""
    import sys

    from ..errors import InputError
    from ..fileio import check_stream_input

    where = "stdin" if source == "-" else source
    check_stream_input(source, InputError)
    try:
        if binary:
            return sys.stdin.buffer if source == "-" else open(source, "rb")
        return sys.stdin if source == "-" else open(source, encoding="utf-8")
    except FileNotFoundError:
        raise InputError("no such file", where=where) from None
    except IsADirectoryError:
        raise InputError("is a directory", where=where) from None


def silence_stdout() -> None:
    """Point stdout at /dev/null (the reader went away: nothing more to write, nothing to say)."""
    import os
    import sys

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except OSError:
        pass


_NUM = re.compile(r"[,\s]+")


def parse_numbers(text: str, what: str, counts: Iterable[int] | None = None) -> list[float]:
    """``"1 2, 3"`` → floats; checks the count when ``counts`` is given."""
    toks = [t for t in _NUM.split(text.strip()) if t]
    vals = []
    for t in toks:
        try:
            v = float(t)
        except ValueError:
            raise UsageError(f"{t!r} is not a number", where=what) from None
        if not math.isfinite(v):
            raise UsageError(f"{t!r} is not finite", where=what)
        vals.append(v)
    if counts is not None:
        allowed = list(counts)
        if len(vals) not in allowed:
            want = " or ".join(map(str, allowed))
            raise UsageError(f"expected {want} numbers, got {len(vals)}", where=what)
    return vals


def read_text_lines(source: str, cap: int, what: str, error=UsageError) -> list[tuple[int, str]]:
    """``(line number, text)`` of the non-blank lines of a small whole-file input (a footstep
    plan, poses to insert): a regular file or ``-`` (stdin), at most ``cap`` bytes of UTF-8
    (:func:`bioloidctl.fileio.read_input`); anything else is one ``error`` line."""
    from ..fileio import read_input

    where = "stdin" if source == "-" else source
    data = read_input(source, cap, what=what, error=error, stdin=True)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise error("not UTF-8 text", where=where) from None
    return [(i, line) for i, line in enumerate(text.splitlines(), 1) if line.strip()]


def read_lines(source: str) -> Iterator[tuple[int, str]]:
    """``(line number, text)`` of non-blank lines of a file or ``-`` (stdin)."""
    where = "stdin" if source == "-" else source
    fh = open_input(source)
    try:
        i = 0
        while True:
            line = fh.readline(MAX_LINE_BYTES + 1)
            if not line:
                break
            i += 1
            if len(line) > MAX_LINE_BYTES:
                raise InputError(f"a line of more than {MAX_LINE_BYTES} characters: not a record", where=f"{where}:{i}")
            if line.strip():
                yield i, line
    except UnicodeDecodeError:
        raise InputError("not UTF-8 text", where=where) from None
    finally:
        if source != "-":
            fh.close()


def parse_json_line(line: str, where: str) -> Any:
    try:
        return json.loads(line)
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON ({exc.msg} at column {exc.colno})", where=where) from None
    except ValueError:  # an integer too long to convert
        raise InputError("not valid JSON (a number too long to read: over 4300 digits)", where=where) from None
    except RecursionError:
        raise InputError("not valid JSON (nested too deep)", where=where) from None

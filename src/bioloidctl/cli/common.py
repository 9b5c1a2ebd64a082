"""Shared CLI plumbing: error handling, option parsing, rendering. No domain logic here."""

from __future__ import annotations

import csv
import functools
import io
import json
import math
import os
import re
import sys
from collections.abc import Callable, Iterable, Iterator
from enum import Enum
from typing import Any, TypeVar

import numpy as np
import typer
from rich.console import Console

from ..errors import BioloidError, InputError, UsageError

F = TypeVar("F", bound=Callable[..., Any])

err_console = Console(stderr=True, highlight=False, soft_wrap=True)


class Format(str, Enum):
    table = "table"
    json = "json"
    jsonl = "jsonl"
    csv = "csv"


class InfoFormat(str, Enum):
    table = "table"
    json = "json"


def warn(message: str) -> None:
    err_console.print(f"warning: {message}", markup=False)


def handle_errors(fn: F) -> F:
    """Turn every :class:`BioloidError` into one line on stderr and its exit code."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except BioloidError as exc:
            err_console.print(f"error: {exc}", markup=False)
            raise typer.Exit(exc.exit_code) from None
        except BrokenPipeError:
            _silence_stdout()
            raise typer.Exit(0) from None
        except KeyboardInterrupt:
            err_console.print("interrupted", markup=False)
            raise typer.Exit(130) from None
        except (typer.Exit, typer.Abort, SystemExit):
            raise
        except OSError as exc:  # a file that cannot be written or read (after the domain checks)
            where = exc.filename or ""
            err_console.print(f"error: {where}{': ' if where else ''}{exc.strerror or exc}", markup=False)
            raise typer.Exit(1) from None
        except Exception as exc:  # a bug, not bad input: still one line, unless debugging
            if os.environ.get("BIOLOIDCTL_DEBUG"):
                raise
            err_console.print(
                f"error: internal error ({type(exc).__name__}: {exc}); set BIOLOIDCTL_DEBUG=1 for the traceback",
                markup=False,
            )
            raise typer.Exit(70) from None

    return wrapper  # type: ignore[return-value]


def _silence_stdout() -> None:
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except OSError:
        pass


# --- parsing -----------------------------------------------------------------------------------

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


def read_lines(source: str, binary: bool = False) -> Iterator[tuple[int, Any]]:
    """``(line number, text)`` of non-blank lines of a file or ``-`` (stdin); ``binary``: the
    lines as bytes (for the chunked JSON readers, which decode them themselves)."""
    where = "stdin" if source == "-" else source
    try:
        if binary:
            fh = sys.stdin.buffer if source == "-" else open(source, "rb")
        else:
            fh = sys.stdin if source == "-" else open(source, encoding="utf-8")
    except FileNotFoundError:
        raise InputError("no such file", where=where) from None
    except IsADirectoryError:
        raise InputError("is a directory", where=where) from None
    try:
        for i, line in enumerate(fh, 1):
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


# --- rendering ---------------------------------------------------------------------------------


def clean(x: Any, digits: int = 15) -> Any:
    """Numbers rounded to ``digits`` decimals (no −0.0), numpy converted to Python, recursively.

    15 decimals keep full precision for values near 1 and drop noise such as 1e-17.
    """
    if isinstance(x, dict):
        return {k: clean(v, digits) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [clean(v, digits) for v in x]
    if isinstance(x, np.ndarray):
        return clean(x.tolist(), digits)
    if isinstance(x, (float, np.floating)):
        v = round(float(x), digits)
        return 0.0 if v == 0 else v
    if isinstance(x, np.integer):
        return int(x)
    return x


def emit_json(obj: Any) -> None:
    sys.stdout.write(json.dumps(clean(obj), ensure_ascii=False) + "\n")


def emit_jsonl(objs: Iterable[Any]) -> None:
    out = sys.stdout
    for o in objs:
        out.write(json.dumps(clean(o), ensure_ascii=False) + "\n")


def emit_csv(header: list[str], rows: Iterable[list[Any]], with_header: bool = True) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if with_header:
        w.writerow(header)
    for r in rows:
        w.writerow([_csv_cell(v) for v in r])
    sys.stdout.write(buf.getvalue())


def _csv_cell(v: Any) -> Any:
    if isinstance(v, (float, np.floating)):
        c = clean(v)
        return repr(c)
    return v


def default_format() -> Format:
    """The format of a command that defaults to a table: a table on a terminal, JSON Lines when
    stdout is a pipe or a file (so that pipelines get data)."""
    try:
        tty = sys.stdout.isatty()
    except (AttributeError, ValueError):
        tty = False
    return Format.table if tty else Format.jsonl


def stdout_console() -> Console:
    return Console(highlight=False, soft_wrap=False, width=200 if not sys.stdout.isatty() else None)

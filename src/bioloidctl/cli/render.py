"""What a command prints on stdout: one rule for every command (``docs/commands.md``, Output).

* On a terminal, a table (or a few lines of text) for a person to read, fitted to the
  terminal's width: cells wrap at spaces, and when even the longest word of every column does
  not fit, whole columns are left out (said on stderr) — a key or a value is never cut short.
* Into a pipe or a file, JSON — or JSON Lines where the data is a stream or many records — so
  that a pipeline gets data; ``--format`` chooses either way.
* stdout carries data only: messages, warnings and progress go to stderr.

Every command decides its format with :func:`choose` and prints through :func:`table`,
:func:`record`, :func:`records` or :func:`text`; ``tests/test_output_rule.py`` runs each command
under a pseudo-terminal and through a pipe.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Sequence
from enum import Enum
from typing import Any

from rich.cells import cell_len
from rich.console import Console

from ..errors import shown

TABLE, JSON, JSONL = "table", "json", "jsonl"

#: stderr, where messages go (emoji off: a message quoting ":x:" — a passwd line, a file name — is
#: printed as written)
err_console = Console(stderr=True, highlight=False, soft_wrap=True, emoji=False)

#: the ``--format`` help of a command whose choices are table and json
FORMAT_HELP = "table or json (default: a table on a terminal, JSON in a pipe or a file)."
#: a header this wide or narrower is never wrapped
SHORT = 10
#: the width a table gets when it is asked for (``--format table``) off a terminal
PIPE_WIDTH = 200


def terminal() -> bool:
    """Whether stdout is a terminal (a person reads it) rather than a pipe or a file."""
    try:
        return sys.stdout.isatty()
    except (AttributeError, ValueError):
        return False


def choose(fmt: str | Enum | None, piped: str = JSON) -> str:
    """The format a command prints in: ``fmt`` as given (``--format``), else a table on a
    terminal and ``piped`` (JSON, or JSON Lines for a stream) in a pipe or a file."""
    if fmt is not None:
        return fmt.value if isinstance(fmt, Enum) else str(fmt)
    return TABLE if terminal() else piped


def format_option(help: str = FORMAT_HELP):
    """The ``--format`` option of a command that prints a record or a table (typer; ``None``
    when not given: :func:`choose` decides)."""
    import typer

    return typer.Option(None, "--format", help=help)


def console() -> Console:
    """stdout as rich writes to it: the terminal's width there, :data:`PIPE_WIDTH` off it."""
    return Console(highlight=False, soft_wrap=False, emoji=False, width=None if terminal() else PIPE_WIDTH)


def _err(message: str) -> None:
    err_console.print(message, markup=False)


def emit_json(obj: Any) -> None:
    """One JSON document on stdout (numpy values made plain)."""
    import json

    from ..records.plain import clean

    sys.stdout.write(json.dumps(clean(obj), ensure_ascii=False) + "\n")


def emit_jsonl(objs: Iterable[Any]) -> None:
    """JSON Lines on stdout: one record a line."""
    import json

    from ..records.plain import clean

    out = sys.stdout
    for o in objs:
        out.write(json.dumps(clean(o), ensure_ascii=False) + "\n")


# --- fitting a table to the terminal ---------------------------------------------------------------


def _words(cell: str) -> int:
    """The width of the longest word of a cell (where it may not be broken)."""
    return max((cell_len(w) for w in cell.split()), default=0)


def _lines(cell: str) -> int:
    return max((cell_len(ln) for ln in cell.splitlines()), default=0)


def fit_widths(
    header: Sequence[str],
    rows: Sequence[Sequence[str]],
    width: int,
    drop: Sequence[int] = (),
    fold: Sequence[int] = (),
) -> tuple[list[int], list[int | None]]:
    """``(kept, widths)``: the columns kept (indices, in order) and each kept column's width
    (``None``: as wide as it needs) for a table of ``width`` cells. A column is never narrower
    than its longest word, except the columns of ``fold``, whose long words (a path) are cut
    across lines rather than the column left out; when the longest words of all columns do not
    fit, the columns of ``drop`` are left out in its order until they do, then others from the
    right (the first column stays; alone, it is as wide as it must be). A rich table without
    edges takes each column's width plus 2 of padding, and 1 between columns."""
    n = len(header)
    cols = [[header[i]] + [r[i] for r in rows] for i in range(n)]
    # a short header stays on one line ("id 11" is not "id" over "11"); a long one wraps at spaces
    least = [max(_words(c) for c in col) for col in cols]
    least = [max(w, cell_len(h) if cell_len(h) <= SHORT else 0) for w, h in zip(least, header)]
    for k in fold:  # what the other columns leave, at least a few cells: its words fold
        others = sum(least[j] + 3 for j in range(n) if j != k)
        least[k] = min(least[k], max(8, width - 2 - others))
    most = [max(_lines(c) for c in col) for col in cols]
    kept = list(range(n))

    def room(ks: list[int]) -> int:
        return width - 3 * len(ks) + 1

    # the caller's order first, then from the right (the first column, a row's name, stays)
    for i in [*drop, *(k for k in range(n - 1, 0, -1) if k not in drop)]:
        if sum(least[k] for k in kept) <= room(kept) or len(kept) == 1:
            break
        if i in kept:
            kept.remove(i)
    avail = room(kept)
    if sum(most[k] for k in kept) <= avail:
        return kept, [None] * len(kept)
    # each column its longest word, then what is left shared by what each needs beyond that
    w = [least[k] for k in kept]
    spare = avail - sum(w)
    want = [most[k] - least[k] for k in kept]
    while spare > 0 and any(want):
        total = sum(want)
        share = [max(1, spare * x // total) if x else 0 for x in want]
        for j, s in enumerate(share):
            s = min(s, want[j], spare)
            w[j] += s
            want[j] -= s
            spare -= s
            if spare <= 0:
                break
    return kept, list(w)


def table(
    header: Sequence[str],
    rows: Iterable[Sequence[Any]],
    *,
    justify: Sequence[str] | str = "left",
    drop: Sequence[int] = (),
    title: str | None = None,
    show_header: bool = True,
    repeat: int | None = None,
    out: Console | None = None,
    fold: Sequence[int] = (),
) -> None:
    """Print a table on stdout, fitted to the terminal (:func:`fit_widths`): ``justify`` per
    column (or one for all), ``drop`` the columns to leave out first (indices) when it does not
    fit; the columns left out are said on stderr; ``fold``: columns whose long words are cut
    across lines instead (:func:`fit_widths`). ``repeat=k``: instead of leaving columns out,
    print the table in parts one under the other, each with the first ``k`` columns and as many
    of the others as fit."""
    from rich.table import Table

    con = out or console()
    # a name's control characters escaped (a cell's line breaks kept)
    body = [["" if c is None else shown(str(c), "\n") for c in r] for r in rows]
    head = [shown(str(h)) for h in header]
    just = [justify] * len(head) if isinstance(justify, str) else list(justify)
    if repeat is not None and len(head) > repeat:
        rest = list(range(repeat, len(head)))
        while rest:
            cols = list(range(repeat)) + rest
            sub = [[r[c] for c in cols] for r in body]
            kept, _ = fit_widths([head[c] for c in cols], sub, con.width, range(len(cols) - 1, repeat, -1))
            part = [cols[k] for k in kept]
            table(
                [head[c] for c in part],
                [[r[c] for c in part] for r in body],
                justify=[just[c] for c in part],
                title=title,
                show_header=show_header,
                out=con,
            )
            rest = [c for c in rest if c not in part]
            title = None
        return
    kept, widths = fit_widths(head, body, con.width, drop, fold)
    if len(kept) < len(head):
        gone = ", ".join(f'"{head[i]}"' for i in range(len(head)) if i not in kept)
        _err(f"note: {gone} left out to fit {con.width} columns (a wider terminal or --format json shows them)")
    from rich.text import Text

    # cells, headers and the title as plain text: a page name "[/]" or "[conceal]x" is shown as
    # typed, never read as rich markup (which hid text, wrote links, or stopped with a MarkupError)
    caption = None if title is None else Text(shown(title))
    t = Table(show_edge=False, header_style="bold", title=caption, show_header=show_header)
    for k, w in zip(kept, widths):
        t.add_column(Text(head[k]), justify=just[k], width=w, overflow="fold")  # type: ignore[arg-type]
    for r in body:
        t.add_row(*[Text(r[k]) for k in kept])
    con.print(t)


def rows(header: Sequence[str], widths: Sequence[int]):
    """A table printed a row at a time, for a stream on a terminal (a monitor): the header now,
    then each row given to the function returned, in columns of ``widths`` (right-aligned, the
    last left-aligned; a longer cell pushes the line on, it is never cut)."""

    def line(cells: Sequence[Any]) -> None:
        parts = [str(c).rjust(w) for c, w in zip(cells[:-1], widths)] + [str(cells[-1])]
        sys.stdout.write(" ".join(parts).rstrip() + "\n")
        sys.stdout.flush()

    line(header)
    return line


def text(line: str) -> None:
    """A line of text on stdout (what a table-format command says in words), as written."""
    console().print("\n".join(shown(x) for x in line.split("\n")), markup=False, highlight=False, soft_wrap=True)


# --- records -------------------------------------------------------------------------------------


def cell(value: Any) -> str:
    """A value as a table shows it: lists joined by commas, a mapping as ``key=value``, records in
    a list as compact JSON, ``None`` empty."""
    import json

    from ..records.plain import clean

    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, dict):
        return ", ".join(f"{k}={cell(v)}" for k, v in value.items())
    if isinstance(value, (list, tuple)):
        if any(isinstance(v, (dict, list, tuple)) for v in value):
            return "; ".join(json.dumps(clean(v), ensure_ascii=False) for v in value)
        return ", ".join(cell(v) for v in value)
    if isinstance(value, float):
        return f"{clean(value):.6g}"
    return str(value)


def record(rec: dict[str, Any], fmt: str | Enum | None = None, *, title: str | None = None) -> None:
    """One record: JSON in a pipe (or ``--format json``), a two-column table of its keys and
    values on a terminal (``--format table``)."""
    if choose(fmt) != TABLE:
        emit_json(rec)
        return
    table(["key", "value"], [[k, cell(v)] for k, v in _flat(rec)], title=title, show_header=False, fold=[1])


def _flat(rec: dict[str, Any], head: str = "") -> list[tuple[str, Any]]:
    """A record's rows for a table: a value that is itself a record of records or lists (a
    page, say) gives a row for each of its keys, ``page.name``; other values stay one row."""
    rows: list[tuple[str, Any]] = []
    for k, v in rec.items():
        key = f"{head}{k}"
        if isinstance(v, dict) and any(isinstance(x, (dict, list, tuple)) for x in v.values()):
            rows += _flat(v, key + ".")
        else:
            rows.append((key, v))
    return rows


def records(
    recs: Sequence[dict[str, Any]],
    fmt: str | Enum | None = None,
    *,
    columns: Sequence[str] | None = None,
    piped: str = JSONL,
    justify: Sequence[str] | str = "left",
    drop: Sequence[str] = (),
    wrap: str | None = None,
) -> None:
    """Many records: JSON Lines (``piped``) in a pipe, or one JSON list (``json``; wrapped in
    ``{wrap: [...]}`` when ``wrap`` names a key), or a table of ``columns`` (default: every key
    of the first record) on a terminal; ``drop``: the columns left out first to fit."""
    got = choose(fmt, piped)
    if got == JSONL:
        emit_jsonl(recs)
        return
    if got == JSON:
        emit_json({wrap: list(recs)} if wrap else list(recs))
        return
    cols = list(columns) if columns is not None else list(recs[0]) if recs else []
    table(
        cols,
        [[cell(r.get(c)) for c in cols] for r in recs],
        justify=justify,
        drop=[cols.index(c) for c in drop if c in cols],
    )


__all__ = [
    "FORMAT_HELP",
    "JSON",
    "JSONL",
    "TABLE",
    "cell",
    "choose",
    "console",
    "emit_json",
    "emit_jsonl",
    "err_console",
    "fit_widths",
    "format_option",
    "record",
    "records",
    "rows",
    "table",
    "terminal",
    "text",
]

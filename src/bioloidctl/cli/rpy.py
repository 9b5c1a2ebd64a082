"""``bioloidctl rpy``: pitch-roll-yaw ↔ rotation matrix."""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
import typer

from ..errors import UsageError
from ..records import rpy as R
from . import options as opt
from .common import (
    Format,
    default_format,
    emit_csv,
    emit_json,
    emit_jsonl,
    handle_errors,
    parse_numbers,
    read_lines,
    stdout_console,
)


@handle_errors
def rpy_command(
    matrix: Optional[str] = typer.Option(
        None, "--matrix", help="A rotation, 9 (3×3) or 16 (4×4) numbers, row-major; - = one a line on stdin."
    ),
    angles: Optional[str] = typer.Option(None, "--angles", help='Pitch, roll, yaw in degrees, "p r y"; - = stdin.'),
    input: Optional[str] = typer.Option(
        None, "--input", "-i", help="Batch: one item a line (3, 9 or 16 numbers, or JSON); - = stdin."
    ),
    frame: Optional[str] = typer.Option(
        None, "--frame", "-f", help="--input of fk records: the frame to take (default: the only one)."
    ),
    fmt: Optional[Format] = opt.option("fk.format"),
    keep_going: bool = opt.option("fk.keep_going", False),
    jobs: Optional[int] = opt.JobsOpt,
) -> None:
    """Pitch-roll-yaw angles of a rotation, or the rotation of pitch-roll-yaw angles.

    O = Rx(pitch) · Rz(roll) · Ry(yaw); at gimbal lock (roll = ±90°) yaw is set to 0.

    Examples:

      bioloidctl rpy --matrix "0 -1 0 1 0 0 0 0 1"

      bioloidctl rpy --angles "30 0 45" --format json

      printf '10 20 30\\n' | bioloidctl rpy --input - --format jsonl

      bioloidctl fk --pose init --frames r_foot --format jsonl | bioloidctl rpy --input -
    """
    fmt = fmt if fmt is not None else default_format()
    given = [v for v in (matrix, angles, input) if v is not None]
    if len(given) != 1:
        raise UsageError("give exactly one of --matrix, --angles, --input")
    counts: tuple[int, ...] = (3, 9, 16)
    if matrix == "-" or angles == "-":  # `--matrix -` / `--angles -`: a batch on stdin
        counts = (9, 16) if matrix == "-" else (3,)
        matrix = angles = None
        input = "-"
    items: list[dict[str, Any]] = []
    header = R.CSV_HEADER
    if input is not None and fmt is not Format.table:  # the engine: blocks, workers, input order
        code = R.rpy_batch(input, frame, counts, fmt.value, keep_going, jobs)
        if code:
            raise typer.Exit(code)
        return
    if matrix is not None:
        items.append(R.convert(parse_numbers(matrix, "--matrix", (9, 16)), "--matrix"))
    elif angles is not None:
        items.append(R.convert(parse_numbers(angles, "--angles", (3,)), "--angles"))
    else:
        assert input is not None
        items += _input_items(input, frame, counts)
    batch = input is not None
    if fmt is Format.json:
        emit_json(items if batch else items[0])
    elif fmt is Format.jsonl:
        emit_jsonl(items)
    elif fmt is Format.csv:
        emit_csv(header, [[*it["pry_deg"], *np.asarray(it["matrix"]).reshape(9)] for it in items])
    else:
        con = stdout_console()
        for it in items:
            p = it["pry_deg"]
            M = np.asarray(it["matrix"])
            con.print(
                f"pitch {p[0] + 0.0:.6f}°  roll {p[1] + 0.0:.6f}°  yaw {p[2] + 0.0:.6f}°".replace(
                    "-0.000000", "0.000000"
                )
                + ("  (gimbal lock)" if it.get("gimbal_lock") else "")
            )
            for row in M:
                con.print("  " + "  ".join(f"{v:10.6f}".replace("-0.000000", " 0.000000") for v in row))


def _input_items(source: str, frame: str | None, counts: tuple[int, ...]):
    """The converted items of ``--input``, line by line (one-line errors naming the line)."""
    base = "stdin" if source == "-" else source
    parse = R.LineParser(frame, counts)
    for lineno, line in read_lines(source):
        where = f"{base}:{lineno}"
        yield R.convert(parse(line, where), where)

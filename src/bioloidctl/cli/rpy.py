"""``bioloidctl rpy``: pitch-roll-yaw ↔ rotation matrix."""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
import typer

from ..errors import InputError, UsageError
from ..kinematics import matrix_to_pry, pry_to_matrix
from ..kinematics.rpy import GIMBAL_EPS
from ..kinematics.transforms import is_rotation
from .common import (
    Format,
    default_format,
    emit_csv,
    emit_json,
    emit_jsonl,
    handle_errors,
    parse_json_line,
    parse_numbers,
    read_lines,
    stdout_console,
)


def _convert(vals: list[float], where: str) -> dict[str, Any]:
    if len(vals) == 3:
        R = pry_to_matrix(np.radians(vals))
        return {"pry_deg": vals, "matrix": R}
    M = np.asarray(vals).reshape((3, 3) if len(vals) == 9 else (4, 4))[:3, :3]
    if not is_rotation(M, 1e-6):
        raise UsageError("the matrix is not a proper rotation (within 1e-6)", where=where)
    pry = np.degrees(matrix_to_pry(M))
    lock = bool(np.hypot(M[0, 0], M[0, 2]) <= GIMBAL_EPS)
    return {"matrix": M, "pry_deg": pry, "gimbal_lock": lock}


def _record_values(line: str, where: str, frame: str | None = None) -> list[float]:
    s = line.strip()
    if s.startswith("{"):
        obj = parse_json_line(s, where)
        if not isinstance(obj, dict):
            raise InputError("a JSON line must be an object", where=where)
        if isinstance(obj.get("frames"), dict):  # fk output: the --frame one, or its only frame
            frames = obj["frames"]
            if frame is None:
                if len(frames) != 1:
                    names = ", ".join(frames)
                    raise UsageError(f"the fk record has frames {names}: pick one with --frame", where=where)
                frame = next(iter(frames))
            if frame not in frames or not isinstance(frames[frame], dict):
                raise InputError(f"the fk record has no frame {frame!r}", where=where)
            obj = frames[frame]
        if "matrix" in obj:
            vals = np.asarray(obj["matrix"], dtype=float).reshape(-1).tolist()
        elif "pry_deg" in obj:
            vals = [float(v) for v in obj["pry_deg"]]
        else:
            raise UsageError('expected "matrix" or "pry_deg"', where=where)
        if len(vals) not in (3, 9, 16):
            raise UsageError(f"expected 3, 9 or 16 numbers, got {len(vals)}", where=where)
        return vals
    return parse_numbers(s, where, (3, 9, 16))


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
    fmt: Optional[Format] = typer.Option(
        None, "--format", help="Output format (default: table on a terminal, jsonl in a pipe or file)."
    ),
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
    header = ["pitch_deg", "roll_deg", "yaw_deg"] + [f"r{i}{j}" for i in range(1, 4) for j in range(1, 4)]
    if input is not None and fmt is not Format.table:  # a stream: flat memory, written as it goes
        _stream(input, frame, counts, fmt, header)
        return
    if matrix is not None:
        items.append(_convert(parse_numbers(matrix, "--matrix", (9, 16)), "--matrix"))
    elif angles is not None:
        items.append(_convert(parse_numbers(angles, "--angles", (3,)), "--angles"))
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
    for lineno, line in read_lines(source):
        where = f"{base}:{lineno}"
        vals = _record_values(line, where, frame)
        if len(vals) not in counts:
            raise UsageError(f"expected {' or '.join(map(str, counts))} numbers, got {len(vals)}", where=where)
        yield _convert(vals, where)


def _stream(source: str, frame: str | None, counts: tuple[int, ...], fmt: Format, header: list[str]) -> None:
    """``rpy --input`` in JSON, JSON Lines or CSV: 8192 lines at a time, written before reading on;
    a bad line stops the batch there (after the lines before it are written)."""
    import sys

    items: list[dict[str, Any]] = []
    state = {"first": True}

    def flush() -> None:
        if fmt is Format.jsonl:
            emit_jsonl(items)
        elif fmt is Format.json:
            for it in items:
                sys.stdout.write("" if state["first"] else ",")
                emit_json_inline(it)
                state["first"] = False
        else:
            emit_csv(header, [[*it["pry_deg"], *np.asarray(it["matrix"]).reshape(9)] for it in items], state["first"])
            state["first"] = False
        sys.stdout.flush()
        items.clear()

    if fmt is Format.json:
        sys.stdout.write("[")
    try:
        for item in _input_items(source, frame, counts):
            items.append(item)
            if len(items) >= 8192:
                flush()
    finally:
        if items:
            flush()
        if fmt is Format.json:
            sys.stdout.write("]\n")
        elif fmt is Format.csv and state["first"]:
            emit_csv(header, [])


def emit_json_inline(obj: Any) -> None:
    import json
    import sys

    from .plain import clean

    sys.stdout.write(json.dumps(clean(obj), ensure_ascii=False))

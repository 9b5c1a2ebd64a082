"""The entry point, and the start-up fast path.

Importing typer, rich and every command module costs ~0.3 s, twice ``import numpy``. A shell
pipeline pays that per process, so the calls that need none of it are served here without it:

* ``bioloidctl``, ``--help``, ``-h``: the root help from :data:`COMMANDS` (typer's app is built from
  the same table, and a test checks that they agree);
* ``--version``;
* ``fk`` with a single pose (``--pose``, ``--angles``, ``--positions``, ``--frames``,
  ``--relative-to``, ``--model``, ``--limits``, ``--strict``) to JSON, JSON Lines or CSV — numpy and
  the model only, through the same functions as the typer command
  (:func:`bioloidctl.records.encode.fk_records`), so the bytes are the same; and ``fk``/``ik``
  ``--input`` batches to JSON Lines (:mod:`bioloidctl.records.batch`).

The options read here are declared once, in :data:`.commands.OPTIONS`, which the typer commands
read too.

Anything else — another command or option, a table for a terminal, any error — goes to the typer
app (:mod:`.app`), which then does all the work: an error message is always the typer path's own.
``BIOLOIDCTL_NO_FAST=1`` turns the fast path off.
"""

from __future__ import annotations

import os
import sys
from typing import Any

from .commands import COMMANDS, ROOT_HELP, parser_table, root_help  # noqa: F401  (re-exported)

# -- fk ------------------------------------------------------------------------------------------
#: fk's single pose: the options served here (key in :data:`.commands.OPTIONS` → parameter)
_FK_VALUE, _FK_FLAG = parser_table(
    {
        "pose": "pose",
        "angles": "angles",
        "positions": "positions",
        "fk.frames": "frames",
        "fk.relative_to": "relative_to",
        "fk.format": "fmt",
        "model": "model",
        "limits": "limits",
        "fk.strict": "strict",
    }
)


def _parse(args: list[str], values: dict[str, str] = _FK_VALUE, flags: dict[str, str] = _FK_FLAG):
    """Options → ``{parameter: value}`` (``values``: option → parameter; ``flags``: the same for
    options without a value), or ``None`` for anything these paths do not serve (another option,
    a missing value, a repeated option: typer's rules, not ours to guess)."""
    out: dict[str, Any] = {}
    i = 0
    while i < len(args):
        a = args[i]
        key, val = (a.split("=", 1) + [None])[:2] if a.startswith("--") and "=" in a else (a, None)
        if key in flags and val is None:
            if flags[key] in out:
                return None
            out[flags[key]] = True
            i += 1
            continue
        if key not in values:
            return None
        if val is None:
            if i + 1 >= len(args):
                return None
            val = args[i + 1]
            i += 1
        name = values[key]
        if name in out:
            return None
        out[name] = val
        i += 1
    return out


def _terminal() -> bool:
    """Whether stdout is a terminal (where the commands default to a table)."""
    try:
        return sys.stdout.isatty()
    except (AttributeError, ValueError):
        return False


def _fk(args: list[str]) -> bool:
    """Serve ``fk`` here if it is a call this path covers; False hands it to typer untouched."""
    opts = _parse(args)
    if opts is None or not any(k in opts for k in ("pose", "angles", "positions")):
        return False
    fmt = opts.get("fmt")
    if fmt is None:
        if _terminal():
            return False  # a table: rich's job
        fmt = "jsonl"
    if fmt not in ("json", "jsonl", "csv"):
        return False
    import json

    from .. import model as model_pkg
    from ..errors import BioloidError
    from ..model import pose as posemod
    from ..records import encode
    from ..records.plain import clean, parse_id_values, parse_list, silence_stdout

    try:
        warnings: list[str] = []
        robot = model_pkg.load(opts.get("model"), opts.get("limits"), None, warnings.append)
        base = posemod.named_pose(robot, opts.get("pose") or "zero")
        a = parse_id_values(opts["angles"], "--angles") if "angles" in opts else None
        p = parse_id_values(opts["positions"], "--positions") if "positions" in opts else None
        q = posemod.with_values(robot, base, a, p)[None]
        violations = posemod.limit_violations(robot, q)
        if violations and opts.get("strict"):
            return False  # the error is the typer path's to say
        warnings += [f"pose: {v.message()}" for v in violations]
        order, result, record = encode.fk_records(robot, q, parse_list(opts.get("frames")), opts.get("relative_to"))
        if fmt == "csv":
            text = encode.csv_text(encode.CSV_HEADER, encode.csv_rows(q, order, result))
        else:
            text = json.dumps(clean(record(0)), ensure_ascii=False) + "\n"
    except (BioloidError, OSError, ValueError):
        return False
    for w in warnings:
        sys.stderr.write(f"warning: {w}\n")
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:
        silence_stdout()
    return True


# -- fk/ik --input to JSON Lines: the batch run by :mod:`.batch`, without typer's option parsing --
#: command → ({option: parameter}, {flag: parameter}) of its --input batch served here
_BATCH: dict[str, tuple[dict[str, str], dict[str, str]]] = {
    "fk": parser_table(
        {
            "input": "input",
            "fk.frames": "frames",
            "fk.relative_to": "relative_to",
            "fk.format": "fmt",
            "model": "model",
            "limits": "limits",
            "jobs": "jobs",
            "fk.strict": "strict",
            "fk.keep_going": "keep_going",
        }
    ),
    "ik": parser_table(
        {
            "ik.chain": "chain",
            "ik.frame": "frame",
            "ik.relative_to": "relative_to",
            "ik.input": "input",
            "ik.seed": "seed",
            "ik.solver": "solver",
            "ik.format": "fmt",
            "model": "model",
            "limits": "limits",
            "jobs": "jobs",
            "ik.all": "all_solutions",
        }
    ),
}


def _batch(name: str, args: list[str]) -> bool:
    """``fk``/``ik`` ``--input`` to JSON Lines: typer's parsing of ~20 options costs ~0.15 s a
    process (it builds a pydantic adapter for each), typer and rich ~0.08 s to import, and a
    shell pipeline pays that per command. Here the options are read and the batch run by the
    same functions the commands call (:mod:`.batch`), with their messages and exit codes.
    Anything else — another option or format, a value that does not parse, a repeated option,
    an error before the first line is read — returns False untouched: typer then parses, and
    says what is wrong."""
    got = _parse(args, *_BATCH[name])
    if got is None:
        return False
    if "input" not in got:
        return False
    if "jobs" in got:
        try:
            got["jobs"] = int(got["jobs"])
        except ValueError:
            return False
        if got["jobs"] < 1:
            return False
    fmt = got.get("fmt")
    if (fmt is None and _terminal()) or fmt not in (None, "jsonl"):
        return False  # a table (rich's job) or another format
    from ..errors import BioloidError

    warnings: list[str] = []
    try:
        run = _batch_setup(name, got, warnings.append)
    except (BioloidError, OSError, ValueError):
        return False  # typer's path says it (and prints the warnings once)
    if run is None:
        return False
    from ..records.batch import warn

    for w in warnings:
        warn(w)
    code = _guarded(run)
    if code:
        raise SystemExit(code)
    return True


def _batch_setup(name: str, got: dict[str, Any], warn):
    """The model and plan of a batch (what the command does before it reads a line) → a
    function that runs it and returns its exit code; ``None``: not a case served here."""
    from .. import kinematics
    from .. import model as model_pkg
    from ..records import batch
    from ..records.plain import parse_list

    robot = model_pkg.load(got.get("model"), got.get("limits"), None, warn)
    tree = kinematics.tree_of(robot)
    if name == "fk":
        names = parse_list(got.get("frames"))
        order = names if names is not None else tree.named_frames()
        for n in order:
            tree.frame(n)
        return lambda: batch.fk_jsonl(
            robot,
            got["input"],
            order,
            got.get("relative_to"),
            bool(got.get("strict")),
            bool(got.get("keep_going")),
            got.get("jobs"),
        )
    from ..kinematics.solve import IKPlan, closed_form_serves

    if "chain" not in got or got["chain"] == "legs":
        return None
    q_seed = batch.ik_seed(robot, got.get("seed"))
    plan = IKPlan(
        robot,
        tree,
        got["chain"],
        got.get("frame"),
        got.get("relative_to"),
        got.get("solver", "auto"),
        closed_form_serves(robot),
    )
    all_solutions = bool(got.get("all_solutions"))
    return lambda: batch.ik_jsonl(plan, got["input"], q_seed, plan.leg, all_solutions, got.get("jobs"))


def _guarded(run) -> int:
    """``run()``'s exit code, its errors as the commands' error handler writes them: a
    :class:`BioloidError` one line and its code, a reader gone (closed pipe) quietly 0, a file
    that cannot be read one line and 1."""
    from ..errors import BioloidError

    try:
        return run()
    except BioloidError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return exc.exit_code
    except BrokenPipeError:
        from ..records.plain import silence_stdout

        silence_stdout()
        return 0
    except OSError as exc:
        where = exc.filename or ""
        sys.stderr.write(f"error: {where}{': ' if where else ''}{exc.strerror or exc}\n")
        return 1


def serve_fast(argv: list[str]) -> bool:
    """Handle ``argv`` here when this module can; ``False``: the typer app must."""
    if os.environ.get("BIOLOIDCTL_NO_FAST") or os.environ.get("_BIOLOIDCTL_COMPLETE"):
        return False  # off, or the shell asking typer for completions
    if not argv or argv in (["--help"], ["-h"]):
        sys.stdout.write(root_help())
        return True
    if argv == ["--version"]:
        from .. import __version__

        sys.stdout.write(f"{__version__}\n")
        return True
    if argv[0] == "fk" and _fk(argv[1:]):
        return True
    if argv[0] in _BATCH and any(a in ("--input", "-i") or a.startswith("--input=") for a in argv[1:]):
        return _batch(argv[0], argv[1:])
    return False


def _interrupted() -> None:
    """Ctrl-C: one line, exit 130. By now every writer's cleanup has run (the interrupt came up
    through their ``finally`` blocks); the process ends here so that a second interrupt or the
    interpreter's own SIGINT exit cannot print a traceback or change the code."""
    for f in (sys.stdout, sys.stderr):
        try:
            f.flush()
        except Exception:
            pass
    try:
        os.write(2, b"interrupted\n")
    finally:
        os._exit(130)


def main() -> None:
    """``bioloidctl``: the fast path, else the typer app. Whatever escapes a command's own
    handler (an interrupt while importing, an error in a group's options) is still one line on
    stderr and its exit code, never a traceback."""
    try:
        if serve_fast(sys.argv[1:]):
            return
        from .app import make_app, refuse_empty_paths

        argv = sys.argv[1:]
        names = {n for n, _ in COMMANDS}
        single = argv[0] if argv and argv[0] in names and not os.environ.get("_BIOLOIDCTL_COMPLETE") else None
        app = make_app(single)
        refuse_empty_paths(app, argv)
        try:
            rv = app(standalone_mode=False)
        except Exception as exc:
            if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):  # click's usage errors
                ctx = getattr(exc, "ctx", None)
                path = ctx.command_path if ctx is not None else "bioloidctl"
                msg = " ".join(str(exc.format_message()).split())
                if msg:  # (a group called with nothing has printed its help: no error line)
                    sys.stderr.write(f"error: {msg} (see {path} --help)\n")
                raise SystemExit(exc.exit_code) from None
            if type(exc).__name__ == "Abort":
                _interrupted()
            raise
        raise SystemExit(rv if isinstance(rv, int) else 0)
    except KeyboardInterrupt:
        _interrupted()
    except Exception as exc:
        from ..errors import BioloidError
        from ..optional import interrupted

        if interrupted(exc):  # a Ctrl-C that a native module wrapped (pybind11's ImportError)
            _interrupted()

        if isinstance(exc, BioloidError):
            sys.stderr.write(f"error: {exc}\n")
            raise SystemExit(exc.exit_code) from None
        if os.environ.get("BIOLOIDCTL_DEBUG"):
            raise
        sys.stderr.write(
            f"error: internal error ({type(exc).__name__}: {exc}); set BIOLOIDCTL_DEBUG=1 for the traceback\n"
        )
        raise SystemExit(70) from None


__all__ = ["COMMANDS", "main", "serve_fast", "root_help"]

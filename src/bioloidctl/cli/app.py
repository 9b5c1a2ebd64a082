"""The ``bioloidctl`` command line: parse, call the core, render. One error → exit-code path."""

from __future__ import annotations

from typing import Optional

import typer

from .. import __version__
from .appkit import App
from .commands import COMMANDS, ROOT_HELP

_HELP = dict(COMMANDS)


def _version(value: bool) -> None:
    if value:
        typer.echo(__version__)
        raise typer.Exit()


def _root(
    version: Optional[bool] = typer.Option(
        None, "--version", callback=_version, is_eager=True, help="Print the version."
    ),
) -> None:
    """Models, kinematics, workspaces, 3-D conversion, motions and servos of the Bioloid Premium type A."""


#: command → (module, attribute, a group?): imported only when the app that serves it is built
_SOURCES: dict[str, tuple[str, str, bool]] = {
    "info": ("info", "info_command", False),
    "validate": ("info", "validate_command", False),
    "fk": ("fk", "fk_command", False),
    "ik": ("ik", "ik_command", False),
    "rpy": ("rpy", "rpy_command", False),
    "com": ("com", "com_command", False),
    "convert": ("convert", "convert_command", False),
    "workspace": ("workspace", "workspace_command", False),
    "walk": ("walk", "walk_app", True),
    "view": ("view", "view_command", False),
    "servo": ("servo", "servo_app", True),
    "controller": ("controller", "controller_app", True),
    "ports": ("ports", "ports_command", False),
    "motion": ("motion", "motion_app", True),
    "sim": ("sim", "sim_app", True),
}


def make_app(only: str | None = None) -> typer.Typer:
    """The typer app of every command, or of ``only`` that one (a process that runs ``bioloidctl
    ik …`` imports the ik module, not the other twelve: ~0.2 s less to start)."""
    import importlib

    app = App(
        name="bioloidctl",
        help=ROOT_HELP,
        add_completion=True,
        no_args_is_help=True,
        pretty_exceptions_enable=False,
        context_settings={"help_option_names": ["-h", "--help"]},
    )
    app.callback()(_root)
    for name, _help in COMMANDS:
        if only is not None and name != only:
            continue
        module, attr, group = _SOURCES[name]
        obj = getattr(importlib.import_module(f".{module}", __package__), attr)
        if group:
            app.add_typer(obj, name=name, short_help=_HELP[name])
        else:
            app.command(name, short_help=_HELP[name])(obj)
    return app


def _is_path(annotation) -> bool:
    import typing
    from pathlib import Path

    if annotation is Path:
        return True
    return any(_is_path(a) for a in typing.get_args(annotation))


def refuse_empty_paths(app: typer.Typer, argv: list[str]) -> None:
    """Raise :class:`UsageError` when a path option of the command ``argv`` runs is given an
    empty string (``-o ''``): a path parses ``''`` as ``.``, the current folder, and a report or
    a file would land there. Options only: an empty positional is "no such file" anyway."""
    import typer.main

    from ..errors import UsageError

    cmd = typer.main.get_command(app)
    names: set[str] = set()
    rest = list(argv)
    while True:
        for p in getattr(cmd, "params", []):
            desc = getattr(p, "type_descriptor", None)
            if getattr(p, "param_type_name", "") == "option" and desc is not None and _is_path(desc.annotation):
                names.update(p.opts)
        subs = getattr(cmd, "commands", None)
        if not subs:
            break
        nxt = next((i for i, a in enumerate(rest) if a in subs), None)
        if nxt is None:
            break
        cmd, rest = subs[rest[nxt]], rest[nxt + 1 :]
    for i, a in enumerate(argv):
        opt, eq, val = a.partition("=")
        if eq and opt in names and val == "":
            bad = opt
        elif a in names and i + 1 < len(argv) and argv[i + 1] == "":
            bad = a
        else:
            continue
        raise UsageError("an empty path names no file (give a file or folder name)", where=bad)


def __getattr__(name: str):
    if name == "app":  # the whole app, built when first asked for
        globals()["app"] = full = make_app()
        return full
    raise AttributeError(name)

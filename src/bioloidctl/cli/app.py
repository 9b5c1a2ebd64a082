"""The ``bioloidctl`` command line: parse, call the core, render. One error → exit-code path."""

from __future__ import annotations

from typing import Optional

import typer

from .. import __version__
from .com import com_command
from .convert import convert_command
from .fast import COMMANDS, ROOT_HELP
from .fk import fk_command
from .ik import ik_command
from .info import info_command, validate_command
from .motion import motion_app
from .rpy import rpy_command
from .servo import servo_app
from .sim import sim_app
from .view import view_command
from .walk import walk_command
from .workspace import workspace_command

_HELP = dict(COMMANDS)


def _no_bool_metavar() -> None:
    """This typer prints ``<bool>`` beside every flag (``--help <bool>``): a flag takes no value,
    so its help shows none. (A display fix only; parsing is untouched.)"""
    from typer import core

    show = core.TyperOption.display_type
    if getattr(show, "_bioloidctl", False):
        return

    def display_type(self, ctx):
        if getattr(self, "is_flag", False):
            return ""
        return show(self, ctx)

    display_type._bioloidctl = True  # type: ignore[attr-defined]
    core.TyperOption.display_type = display_type  # type: ignore[method-assign]


_no_bool_metavar()

app = typer.Typer(
    name="bioloidctl",
    help=ROOT_HELP,
    add_completion=True,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        typer.echo(__version__)
        raise typer.Exit()


@app.callback()
def _root(
    version: Optional[bool] = typer.Option(
        None, "--version", callback=_version, is_eager=True, help="Print the version."
    ),
) -> None:
    """Models, kinematics, workspaces, 3-D conversion, motions and servos of the Bioloid Premium type A."""


app.command("info", short_help=_HELP["info"])(info_command)
app.command("validate", short_help=_HELP["validate"])(validate_command)
app.command("fk", short_help=_HELP["fk"])(fk_command)
app.command("ik", short_help=_HELP["ik"])(ik_command)
app.command("rpy", short_help=_HELP["rpy"])(rpy_command)
app.command("com", short_help=_HELP["com"])(com_command)
app.command("convert", short_help=_HELP["convert"])(convert_command)
app.command("workspace", short_help=_HELP["workspace"])(workspace_command)
app.command("walk", short_help=_HELP["walk"])(walk_command)
app.command("view", short_help=_HELP["view"])(view_command)
app.add_typer(servo_app, name="servo", short_help=_HELP["servo"])
app.add_typer(motion_app, name="motion", short_help=_HELP["motion"])
app.add_typer(sim_app, name="sim", short_help=_HELP["sim"])


def main() -> None:
    """The entry point (the start-up fast path first: :mod:`.fast`)."""
    from .fast import main as fast_main

    fast_main()

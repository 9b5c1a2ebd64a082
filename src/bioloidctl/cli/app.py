"""The ``bioloidctl`` command line: parse, call the core, render. One error → exit-code path."""

from __future__ import annotations

from typing import Optional

import typer

from .. import __version__
from .com import com_command
from .convert import convert_command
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

app = typer.Typer(
    name="bioloidctl",
    help="Models, kinematics, workspaces, 3-D conversion, motions and servos of the Bioloid Premium type A.",
    add_completion=False,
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


app.command("info")(info_command)
app.command("validate")(validate_command)
app.command("fk")(fk_command)
app.command("ik")(ik_command)
app.command("rpy")(rpy_command)
app.command("com")(com_command)
app.command("convert")(convert_command)
app.command("workspace")(workspace_command)
app.command("walk")(walk_command)
app.command("view")(view_command)
app.add_typer(servo_app, name="servo")
app.add_typer(motion_app, name="motion")
app.add_typer(sim_app, name="sim")


def main() -> None:
    app()

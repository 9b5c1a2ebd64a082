"""The typer classes every command of this CLI is built with (public extension points only).

Typer shows the type of every option beside it in the help, its flags' too (``--help <bool>``,
``--strict <bool>``); a flag takes no value, so here its help shows none: the command and group
classes give every flag of theirs (typer's own ``--help`` and completion flags included) an empty
metavar, typer's documented way of naming an option's value.
"""

from __future__ import annotations

import typer
from typer.core import TyperCommand, TyperGroup


def _flags_without_values(params):
    for p in params:
        if getattr(p, "is_flag", False) and getattr(p, "metavar", None) is None:
            p.metavar = ""
    return params


class Command(TyperCommand):
    def get_params(self, ctx):
        return _flags_without_values(super().get_params(ctx))


class Group(TyperGroup):
    def get_params(self, ctx):
        return _flags_without_values(super().get_params(ctx))


class App(typer.Typer):
    """A :class:`typer.Typer` whose groups and commands are :class:`Group` and :class:`Command`."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("cls", Group)
        super().__init__(*args, **kwargs)

    def command(self, *args, **kwargs):
        kwargs.setdefault("cls", Command)
        return super().command(*args, **kwargs)


__all__ = ["App", "Command", "Group"]

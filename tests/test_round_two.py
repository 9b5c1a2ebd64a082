"""Bad input, round two (#28): each repro of the issue, refused in one line or fixed."""

from __future__ import annotations

import json

import pytest

from conftest import data_file

MTN = "motions/bio_prm_humanoidtypea_en.mtn"


def one_line(r) -> None:
    assert r.err.strip().count("\n") == 0, r.err
    assert "Traceback" not in r.err


def limits_commands() -> list[str]:
    """Every command that takes ``--limits``, read from the app itself (a new one must be
    added to :data:`LIMITS_ARGS` below)."""
    import typer.main

    from bioloidctl.cli.app import make_app

    def walk(c, path):
        if hasattr(c, "commands"):
            for n, sub in c.commands.items():
                yield from walk(sub, [*path, n])
        else:
            yield path, c

    out = []
    for path, c in walk(typer.main.get_command(make_app()), []):
        if any("--limits" in getattr(p, "opts", []) for p in c.params):
            out.append(" ".join(path))
    return out


#: the minimal arguments of each command that takes --limits ({mtn} = the official file, {tmp} a
#: scratch folder); with a bad limits file each must refuse before doing anything
LIMITS_ARGS = {
    "info": [],
    "fk": ["--pose", "init"],
    "ik": ["--chain", "r_leg", "--target", "0,0,-150"],
    "com": ["--pose", "init"],
    "convert": ["-o", "{tmp}/x.glb"],
    "workspace": ["--chain", "r_leg", "-o", "{tmp}/ws"],
    "walk": ["--steps", "2", "-o", "{tmp}/walk"],
    "view": ["--seconds", "1", "--port", "0"],
    "servo write": ["goal_position", "512", "--ids", "15"],
    "servo pose": ["--pose", "init", "--angles", "15=-60", "--torque-on"],
    "servo doctor": [],
    "motion validate": ["{mtn}"],
    "motion fk": ["{mtn}", "--page", "1"],
    "motion play": ["{mtn}", "--page", "1", "--port", "sim://"],
    "motion export": ["{mtn}", "--page", "1", "-o", "{tmp}/x.glb"],
    "motion edit": ["{tmp}/copy.mtn", "--page", "1", "--mirror"],
    "motion capture": ["{tmp}/copy.mtn", "--page", "1", "--port", "sim://"],
    "sim pose": ["--pose", "init"],
    "sim motion": ["{mtn}", "--page", "1"],
}


def test_every_limits_command_is_listed():
    assert sorted(limits_commands()) == sorted(LIMITS_ARGS)


BAD_LIMITS = ["[NaN, 99]", "[-23, Infinity]", "[-1e9, 99]", "[10, -10]", "[-23, 151]", "[true, 5]"]


@pytest.mark.parametrize(
    ("command", "bad"),
    [(c, "[NaN, 99]") for c in sorted(LIMITS_ARGS)]
    + [(c, b) for c in ("info", "servo pose", "motion validate") for b in BAD_LIMITS[1:]],
)
def test_bad_limits_are_refused_everywhere(cli, tmp_path, command, bad):
    """A NaN limit compares false with everything: taken as given it switched the guard off
    (the servo pose was sent). Every command that takes --limits refuses it, and ±inf, values
    beyond the servo's ±150°, min > max and booleans, before it reads or moves anything."""
    mtn = data_file(MTN)
    (tmp_path / "copy.mtn").write_bytes(mtn.read_bytes())
    lim = tmp_path / "l.json"
    lim.write_text('{"15": %s}' % bad)
    args = [a.format(mtn=mtn, tmp=tmp_path) for a in LIMITS_ARGS[command]]
    argv = command.split()
    if argv[0] == "servo":
        argv[1:1] = ["--port", "sim://"]
    r = cli(*argv, *args, "--limits", str(lim))
    assert r.code == 2, (command, r.code, r.err)
    assert "id 15" in r.err and "l.json" in r.err
    one_line(r)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["copy.mtn", "l.json"]  # nothing written
    assert (tmp_path / "copy.mtn").read_bytes() == mtn.read_bytes()

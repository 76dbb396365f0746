"""What the OpenSim oracle scripts share: a quiet log, ``--flag VALUE`` options, sub-command dispatch.

Imported by the scripts of this folder when they run as ``sys.executable SCRIPT.py`` (the script's
folder is then on ``sys.path``); it imports only opensim, json, os and sys.
"""
from __future__ import annotations

import json
import os
import sys
from typing import Callable, Mapping

import opensim as osim


def quiet() -> None:
    """OpenSim's log at ``$OSIM_LOG`` (default ``error``: the oracle's stdout is one JSON line)."""
    try:
        osim.Logger.setLevelString(os.environ.get("OSIM_LOG", "error"))
    except Exception:  # older bindings
        pass


def option(args: list[str], name: str, default=None):
    """The value after ``name`` in ``args`` (``--flag VALUE``), else ``default``."""
    if name in args:
        return args[args.index(name) + 1]
    return default


def dispatch(argv: list[str], commands: Mapping[str, Callable[[list[str]], dict]], usage: str) -> int:
    """Run ``commands[argv[0]](argv[1:])`` and print its result as one JSON line; 2 on bad usage."""
    quiet()
    if not argv:
        print(usage, file=sys.stderr)
        return 2
    cmd, rest = argv[0], argv[1:]
    if cmd not in commands:
        print(f"unknown subcommand {cmd!r}", file=sys.stderr)
        return 2
    print(json.dumps(commands[cmd](rest)))
    return 0


def append_ground_poses(out: dict, state, bodies, markers) -> None:
    """Append the realized ``state``'s body origins (m) and rotations and marker positions (m), in
    ground, to ``out["body_origin"]``, ``out["body_rotation"]`` and ``out["marker_position"]``."""
    origins, rots = [], []
    for b in bodies:
        T = b.getTransformInGround(state)
        p, R = T.p(), T.R()
        origins.append([p.get(i) for i in range(3)])
        rots.append([[R.get(i, j) for j in range(3)] for i in range(3)])
    out["body_origin"].append(origins)
    out["body_rotation"].append(rots)
    out["marker_position"].append([[m.getLocationInGround(state).get(i) for i in range(3)] for m in markers])

"""Provenance of a stage run: what went in (files, settings, upstream runs) and with what software.

Each stage folder ``derivatives/footms/<id>/<stage>/`` holds a
``provenance.json`` written last (inside the temporary folder, before the
rename that publishes the outputs)::

    {
      "stage": "build-foot", "subject": "sub-01", "key": "<sha256>",
      "implementation": "footms.foot.build.build_subject_foot",
      "config": {...the stage's config sections...},
      "inputs": {"<path>": "<sha256>", ...},
      "upstream": {"<stage>": "<key>", ...},
      "outputs": {"<relative path>": "<sha256>", ...},
      "environment": {"footms": "0.1.0", "python": "3.12.3", "numpy": "...", ...},
      "started": "2024-01-01T12:00:00+00:00", "seconds": 1.23
    }

``key`` is the content key of :mod:`footms.pipeline.keys` (the stage, its
implementation, its config sections, the input file hashes, the upstream
keys and the footms version); the runner skips a stage whose recorded key
equals the new one and whose recorded outputs are all there unchanged
(:func:`outputs_intact`).
"""
from __future__ import annotations

import json
import platform
import sys
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Mapping, Optional

from footms import __version__
from footms.io.atomic import atomic_write_text
from footms.pipeline.keys import file_hash

__all__ = [
    "PROVENANCE_FILE",
    "DEPENDENCIES",
    "environment",
    "output_hashes",
    "write_provenance",
    "read_provenance",
    "outputs_intact",
]

PROVENANCE_FILE = "provenance.json"
#: distributions whose versions are recorded
DEPENDENCIES = ("numpy", "scipy", "casadi", "trimesh", "pandas", "matplotlib", "PyYAML", "click", "ezc3d")

def environment() -> dict[str, str]:
    """footms, Python, platform and dependency versions."""
    return dict(_environment())


@lru_cache(maxsize=1)
def _environment() -> dict[str, str]:
    """:func:`environment`, looked up once per process (every stage's provenance records it)."""
    env = {"footms": __version__, "python": platform.python_version(), "platform": platform.platform(),
           "executable": sys.executable}
    for dist in DEPENDENCIES:
        try:
            env[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            env[dist] = "not installed"
    return env


def output_hashes(folder) -> dict[str, str]:
    """{relative path: sha256} of every file under ``folder`` except the provenance record."""
    folder = Path(folder)
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and p.name != PROVENANCE_FILE:
            out[p.relative_to(folder).as_posix()] = file_hash(p)
    return out


def write_provenance(folder, record: Mapping) -> Path:
    """Write ``provenance.json`` into ``folder`` atomically; returns its path."""
    path = Path(folder) / PROVENANCE_FILE
    atomic_write_text(path, json.dumps(record, indent=2, sort_keys=False, default=str) + "\n")
    return path


def read_provenance(folder) -> Optional[dict]:
    """The ``provenance.json`` of ``folder``, or None when absent or unreadable."""
    path = Path(folder) / PROVENANCE_FILE
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def outputs_intact(folder, record: Mapping) -> bool:
    """Every output the record lists is there with the recorded hash."""
    folder = Path(folder)
    for rel, h in (record.get("outputs") or {}).items():
        p = folder / rel
        if not p.is_file() or file_hash(p) != h:
            return False
    return True

"""OpenSim as a test oracle, always in a separate process.

``import casadi`` and ``import opensim`` in one process crash (OpenSim
bundles its own libcasadi), and footms imports casadi. So OpenSim only runs
in small scripts in this folder, started with ``sys.executable`` by
:func:`run_oracle`; they read inputs (JSON/CSV) and write JSON/CSV.
"""
from __future__ import annotations

import functools
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Optional, Sequence

ORACLE_DIR = Path(__file__).resolve().parent

__all__ = ["ORACLE_DIR", "OracleError", "opensim_available", "need_opensim", "run_oracle"]


class OracleError(RuntimeError):
    """An oracle script failed; the message carries its stderr."""


@functools.lru_cache(maxsize=1)
def _probe_opensim() -> tuple[bool, str]:
    try:
        proc = subprocess.run(
            [sys.executable, "-c", "import opensim; print(opensim.__version__)"],
            capture_output=True,
            text=True,
            timeout=120,
            cwd=tempfile.gettempdir(),
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return False, f"could not start {sys.executable}: {exc}"
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["(no output)"]
        return False, f"'import opensim' fails in {sys.executable}: {tail[0]}"
    return True, proc.stdout.strip()


def opensim_available() -> bool:
    """True when ``import opensim`` works in a fresh interpreter (cached)."""
    return _probe_opensim()[0]


def opensim_version() -> Optional[str]:
    ok, text = _probe_opensim()
    return text if ok else None


def need_opensim() -> None:
    """Skip the calling test when OpenSim (the oracle) is not importable."""
    import pytest

    ok, text = _probe_opensim()
    if not ok:
        pytest.skip(f"needs the OpenSim 4.6 oracle (pip install opensim==4.6): {text}")


def run_oracle(
    script_name: str,
    args: Sequence[str | os.PathLike],
    timeout: float = 600.0,
    cwd: Optional[str | os.PathLike] = None,
) -> Optional[dict]:
    """Run ``tests/oracle/<script_name> *args`` with ``sys.executable``.

    The process runs in a fresh temporary directory (``cwd`` to override), so
    OpenSim's ``opensim.log`` does not land in the repository: pass absolute
    paths in ``args``. Raises :class:`OracleError` with the captured stderr
    when the script fails or times out. Returns the JSON object the script
    printed as the last line of stdout, if any, else ``None``.
    """
    script = ORACLE_DIR / script_name
    if not script.exists():
        raise FileNotFoundError(f"no oracle script {script}")
    cmd = [sys.executable, str(script), *map(str, args)]
    env = dict(os.environ)
    env.setdefault("PYTHONUNBUFFERED", "1")
    with tempfile.TemporaryDirectory(prefix="footms-oracle-") as tmp:
        try:
            proc = subprocess.run(
                cmd,
                capture_output=True,
                text=True,
                timeout=timeout,
                cwd=str(cwd) if cwd is not None else tmp,
                env=env,
            )
        except subprocess.TimeoutExpired as exc:
            err = exc.stderr.decode() if isinstance(exc.stderr, bytes) else (exc.stderr or "")
            raise OracleError(
                f"oracle {script_name} timed out after {timeout:.0f} s: {' '.join(cmd)}\n{err[-4000:]}"
            ) from None
    if proc.returncode != 0:
        raise OracleError(
            f"oracle {script_name} failed (exit {proc.returncode}): {' '.join(cmd)}\n"
            f"--- stderr ---\n{proc.stderr[-8000:]}\n--- stdout ---\n{proc.stdout[-2000:]}"
        )
    lines = [ln for ln in proc.stdout.strip().splitlines() if ln.strip()]
    if lines:
        try:
            out = json.loads(lines[-1])
        except json.JSONDecodeError:
            return None
        return out if isinstance(out, dict) else None
    return None

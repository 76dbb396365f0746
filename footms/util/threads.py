"""One BLAS/OpenMP thread per footms process (set by the command line before numpy is imported).

footms' dense linear algebra is small (IK's normal equations, 20-40 unknowns; SO's per-frame
problems): a BLAS thread pool only costs its start-up (about 0.05 s of a 0.6 s ``footms ik``) and,
on a busy machine, threads spinning against other processes. Parallel work is done by processes
(``footms study --jobs``), each single-threaded. :func:`limit_blas_threads` sets
``OPENBLAS_NUM_THREADS``, ``OMP_NUM_THREADS``, ``MKL_NUM_THREADS`` and ``BLIS_NUM_THREADS`` to
``$FOOTMS_BLAS_THREADS`` (default 1; ``0``: leave them alone), each only when the user has not
set it; the libraries read them when numpy loads, so it must run before.
"""
from __future__ import annotations

import os
import sys
from typing import MutableMapping, Optional

__all__ = ["THREAD_VARIABLES", "limit_blas_threads"]

#: the environment variables the BLAS/OpenMP runtimes numpy and casadi load read at start-up
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")


def limit_blas_threads(environ: Optional[MutableMapping[str, str]] = None) -> dict[str, str]:
    """Set the thread-count variables that are not set yet; returns the ones it set.

    Parameters
    ----------
    environ : mapping, optional
        The environment to change (default ``os.environ``; child processes inherit it).

    Returns
    -------
    dict
        Variable -> value set (empty with ``FOOTMS_BLAS_THREADS=0``, or when numpy is already
        imported in this process and ``environ`` is ``os.environ``: too late to matter).
    """
    env = os.environ if environ is None else environ
    want = str(env.get("FOOTMS_BLAS_THREADS", "1")).strip() or "1"
    if want == "0" or (environ is None and "numpy" in sys.modules):
        return {}
    if not want.isdigit():
        want = "1"
    done = {}
    for var in THREAD_VARIABLES:
        if not env.get(var):
            env[var] = want
            done[var] = want
    return done

"""Heavy third-party modules bound at import, loaded at first use (for the command line's start-up).

:func:`install` puts a finder first on ``sys.meta_path``: ``import pandas as
pd`` (at a module's top, as usual) then binds ``pd`` to a stand-in module,
and the first attribute looked up on it (``pd.DataFrame``) imports pandas
for real and is served from it; ``sys.modules`` then holds the real module.
A ``from pandas import X`` loads the module at once (the name is looked up),
so modules on a command's import path use ``import scipy.signal`` and
``scipy.signal.butter(...)``. Only ``cli.main`` installs it: a library user's
imports are untouched.
"""
from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import signal
import sys
import threading
import types
from typing import Iterable

__all__ = ["HEAVY", "install", "is_loaded", "module"]

#: modules that cost tenths of a second to import and that many commands never use (matplotlib is
#: not among them: its submodules import one another, and a stand-in for the package made
#: matplotlib.colors load twice; figures bind pyplot with :func:`module` instead)
HEAVY = ("pandas", "trimesh", "scipy.signal", "scipy.interpolate",
         "scipy.stats", "scipy.optimize", "scipy.spatial", "scipy.sparse", "scipy.sparse.csgraph", "scipy.io",
         "scipy.integrate", "scipy.special", "scipy.linalg", "ezc3d", "h5py", "yaml")

_lock = threading.RLock()


class _StandIn(types.ModuleType):
    """A module whose attributes come from the real module, imported on first use."""

    def __getattr__(self, attr: str):
        if not self.__dict__.get("_footms_ready"):  # the import system probing __file__ etc.
            raise AttributeError(attr)
        return getattr(_load(self.__name__), attr)


def _load(name: str) -> types.ModuleType:
    with _lock:
        mod = sys.modules.get(name)
        if mod is not None and not isinstance(mod, _StandIn):
            return mod
        for f in sys.meta_path:
            if isinstance(f, _Finder):
                f.loading.add(name)
        sys.modules.pop(name, None)
        held: list = []
        previous = _hold_ctrl_c(held)
        try:
            mod = importlib.import_module(name)
        finally:
            for f in sys.meta_path:
                if isinstance(f, _Finder):
                    f.loading.discard(name)
            if previous is not None:
                signal.signal(signal.SIGINT, previous)
        if held:  # Ctrl-C was pressed during the import: interrupt now, as the user's handler would
            if callable(previous):
                previous(signal.SIGINT, None)
            elif previous == signal.SIG_DFL:
                raise KeyboardInterrupt
        return mod


def _hold_ctrl_c(held: list):
    """Hold SIGINT while a heavy module is imported at first use; returns the handler to restore (None:
    not held: not the main thread, or a handler Python did not install).

    Some packages swallow a KeyboardInterrupt raised while they import (trimesh wraps failed optional
    imports with ``except BaseException``): a Ctrl-C during such an import, now in the middle of a
    stage, would be lost. Held (the handler only notes it in ``held``), it interrupts when the import
    is done.
    """
    if threading.current_thread() is not threading.main_thread():
        return None
    previous = signal.getsignal(signal.SIGINT)
    if previous is None:  # a handler installed outside Python: left alone
        return None
    try:
        signal.signal(signal.SIGINT, lambda signum, frame: held.append(signum))
    except (ValueError, OSError):
        return None
    return previous


class _Loader(importlib.abc.Loader):
    def create_module(self, spec):
        m = _StandIn(spec.name)
        m.__spec__ = spec
        m.__loader__ = self
        return m

    def exec_module(self, module) -> None:
        module.__dict__["_footms_ready"] = True


class _Finder(importlib.abc.MetaPathFinder):
    def __init__(self, names: Iterable[str]):
        self.names = set(names)
        self.loading: set[str] = set()

    def find_spec(self, fullname, path, target=None):
        if fullname not in self.names or fullname in self.loading:
            return None
        if importlib.machinery.PathFinder.find_spec(fullname, path) is None:
            return None  # not installed: the usual ImportError now, not a stand-in that fails later
        return importlib.machinery.ModuleSpec(fullname, _Loader())  # no __path__: a submodule import loads it


def install(names: Iterable[str] = HEAVY) -> None:
    """Make later imports of ``names`` lazy in this process (once; modules already imported stay)."""
    with _lock:
        if not any(isinstance(f, _Finder) for f in sys.meta_path):
            sys.meta_path.insert(0, _Finder(n for n in names if n not in sys.modules))


def module(name: str) -> types.ModuleType:
    """Module ``name`` if already imported, else a stand-in that imports it on first attribute use.

    For a submodule whose package is itself heavy (``matplotlib.pyplot``):
    ``import matplotlib.pyplot`` would import ``matplotlib`` at once to find it.
    """
    with _lock:
        mod = sys.modules.get(name)
        if mod is not None:
            return mod
        stand_in = _StandIn(name)
        stand_in.__dict__["_footms_ready"] = True
        return stand_in


def is_loaded(name: str) -> bool:
    """True when module ``name`` has really been imported (not just bound to a stand-in)."""
    m = sys.modules.get(name)
    return m is not None and not isinstance(m, _StandIn)

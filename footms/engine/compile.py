"""Built and compiled CasADi Functions, cached on disk across processes.

Two kinds of entry, both in :func:`cache_dir` (``$FOOTMS_CACHE_DIR``, else
``$XDG_CACHE_HOME/footms``, else ``~/.cache/footms``):

``functions/<key>.casadi``
    A built Function, serialized (CasADi's ``Function.serialize``), keyed by
    what it is computed from: the content of the model
    (:func:`model_digest`), what the function is (e.g. ``inverse dynamics``
    with its loads), the source of footms and the CasADi version. A later
    process deserializes it instead of rebuilding the expression graph;
    a changed model, footms or CasADi is a different key (a miss).
``native/<name>_<key>.so``
    The function compiled to native code (C from CasADi's code generator,
    built with the system C compiler, loaded with ``casadi.external``),
    keyed by the SHA-256 of the serialized function, the CasADi version,
    the compiler and its version, the flags and the platform.
``functions/<key>.<compiler key>.native``
    Which library holds the native code of the function ``<key>`` for this
    compiler and flags: a later process loads that library without reading
    (and hashing) the serialized function, which for a muscle model's moment
    arms is several megabytes.

Every entry is written to a temporary file in the same folder and renamed
into place (``os.replace``), so concurrent processes never see half a file,
and carries a SHA-256 of its content that is checked on every load: a
damaged entry is removed and rebuilt. Native code gives the numbers of
CasADi's virtual machine (the same expression graph, evaluated in C).

When native code is used (:func:`native_mode`, ``$FOOTMS_NATIVE``):

``auto`` (default)
    Cached native code is used when it is there; on a miss the virtual
    machine runs now and a background process compiles the function for
    later runs (one line on the console says so), so a first run is not
    slowed down by the compiler.
``sync``
    On a miss, compile now and use the native code (``footms ik --compile``).
``off``
    Never native code.

Without a C compiler the virtual machine is used, with a one-line notice.
"""
from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from dataclasses import fields, is_dataclass
from pathlib import Path
from typing import Callable, Optional, Sequence

import casadi as ca
import numpy as np

__all__ = ["CompileNotice", "STATS", "cache_dir", "cache_info", "cached_function", "clear_cache",
           "compile_function", "model_digest", "native_function", "native_mode"]

#: Flags for the C compiler (-O1: most of -O2's speed at a third of the build time for
#: CasADi's long straight-line code).
FLAGS = ("-O1",)
#: Counters of this process (tests and benchmarks read them): functions built from their
#: expressions, loaded from the cache (of them, deserialized: those without native code), compiled
#: to native code, loaded as native code,
#: damaged entries found; background compiles started.
STATS = {"built": 0, "loaded": 0, "deserialized": 0, "compiled": 0, "native_loaded": 0, "corrupt": 0,
         "background": 0}
_MAGIC = b"footms-cache-1\n"
_LOCK_STALE_S = 900.0
_notices: set[str] = set()
_digests: dict = {}


class CompileNotice(UserWarning):
    """How CasADi functions are evaluated (native code compiling, no C compiler): one line."""


# ---------------------------------------------------------------- location and keys
def cache_dir() -> Path:
    """The cache folder: ``$FOOTMS_CACHE_DIR`` (or its short form ``$FOOTMS_CACHE``), else
    ``$XDG_CACHE_HOME/footms``, else ``~/.cache/footms``."""
    env = os.environ.get("FOOTMS_CACHE_DIR") or os.environ.get("FOOTMS_CACHE")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg).expanduser() if xdg else Path.home() / ".cache") / "footms"


def native_mode() -> str:
    """``$FOOTMS_NATIVE`` (``auto``, ``sync`` or ``off``; default ``auto``).

    Raises ValueError naming the variable for any other value.
    """
    mode = os.environ.get("FOOTMS_NATIVE", "auto").strip().lower() or "auto"
    if mode not in ("auto", "sync", "off"):
        raise ValueError(f"FOOTMS_NATIVE={mode!r}: use auto, sync or off")
    return mode


_SCALARS = (type(None), bool, int, float, str, bytes)
_FIELDS: dict = {}


def _field_names(t: type) -> Optional[tuple]:
    """Field names of dataclass type ``t`` (the Model's ``source`` left out), None if not a dataclass."""
    names = _FIELDS.get(t)
    if names is None:
        if not is_dataclass(t):
            return None
        names = tuple(f.name for f in fields(t) if not (f.name == "source" and t.__name__ == "Model"))
        _FIELDS[t] = names
    return names


def _canonical(obj, out: list) -> None:
    """Append a canonical text form of plain data (dataclasses, containers, numpy arrays) to ``out``.

    The parts are joined with NUL by :func:`model_digest`; a scalar is its type name and repr.
    """
    t = type(obj)
    if t is str or t is float or t is int or t is bool or t is type(None) or t is bytes:
        out.append(f"{t.__name__}\x00{obj!r}")  # the same text as appending the two parts
    elif t is list or t is tuple:
        if all(type(v) in _SCALARS for v in obj):  # repr tells int 1, float 1.0, str '1' and None apart
            out.append(("L" if t is list else "T") + repr(obj))
            return
        out.append("[" if t is list else "(")
        for v in obj:
            _canonical(v, out)
            out.append(",")
        out.append("]")
    elif t is np.ndarray:
        a = np.ascontiguousarray(obj)
        out.append(f"A{a.dtype.str}{a.shape}{a.tobytes().hex()}")  # dtype.str: '<f8' (str(dtype) is slow)
    elif t is dict:
        out.append("{")
        for k, v in obj.items():
            _canonical(k, out)
            out.append(":")
            _canonical(v, out)
            out.append(",")
        out.append("}")
    elif t in _SCALARS or isinstance(obj, np.generic):
        out.append(t.__name__)
        out.append(repr(obj))
    elif t is set or t is frozenset:
        out.append("S")
        _canonical(sorted(obj, key=repr), out)
    else:
        names = _field_names(t)
        if names is None:
            raise TypeError(f"cannot key the cache on a {t.__name__}")
        out.append("D" + t.__qualname__ + "(")
        for n in names:
            v = getattr(obj, n)
            tv = type(v)
            if tv in _SCALARS:  # inline: most fields are numbers and names
                out.append(n + "=")
                out.append(tv.__name__)
                out.append(repr(v))
            else:
                out.append(n + "=")
                _canonical(v, out)
        out.append(")")


def model_digest(obj) -> str:
    """SHA-256 (hex) of the content of plain data: a Model, loads, names, arrays.

    Two objects with equal content (every field of every component, floats
    bit for bit) have the same digest; the Model's ``source`` (the file it
    was read from) is left out.
    """
    out: list = []
    _canonical(obj, out)
    return hashlib.sha256("\x00".join(out).encode()).hexdigest()


def _source_digest() -> str:
    """SHA-256 of footms' Python sources and the CasADi version (once per process)."""
    if "source" not in _digests:
        h = hashlib.sha256(ca.__version__.encode())
        root = str(Path(__file__).resolve().parents[1])
        files = []
        for folder, subfolders, names in os.walk(root):  # os.walk: a third of rglob's time
            subfolders[:] = sorted(d for d in subfolders if d != "__pycache__")
            files += [os.path.join(folder, n) for n in names if n.endswith(".py")]
        for f in sorted(files):
            h.update(f[len(root) + 1:].encode())  # the path inside footms/
            with open(f, "rb") as fh:
                h.update(fh.read())
        _digests["source"] = h.hexdigest()
    return _digests["source"]


def _compiler() -> Optional[tuple[str, str]]:
    """(path, version line) of the C compiler (``$CC``, gcc, cc, clang), or None."""
    if "cc" not in _digests:
        cc = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc") or shutil.which("clang")
        found = None
        if cc:
            try:
                r = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
                if r.returncode == 0:
                    found = (cc, (r.stdout.splitlines() or [""])[0])
            except (OSError, subprocess.SubprocessError):
                found = None
        _digests["cc"] = found
    return _digests["cc"]


def _native_key(payload: bytes, cc: tuple[str, str], flags: Sequence[str]) -> str:
    h = hashlib.sha256(payload)
    for part in (ca.__version__, cc[0], cc[1], " ".join(flags), sys.platform, platform.machine()):
        h.update(b"\0" + part.encode())
    return h.hexdigest()[:32]


# ---------------------------------------------------------------- entries
def _write_atomic(path: Path, payload: bytes) -> None:
    """Write ``_MAGIC + sha256 + payload`` to ``path`` through a temporary file and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(_MAGIC + hashlib.sha256(payload).hexdigest().encode() + b"\n" + payload)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _read_entry(path: Path) -> Optional[bytes]:
    """The payload of an entry, None when missing; a damaged entry is removed (None)."""
    try:
        data = path.read_bytes()
    except OSError:
        return None
    head = len(_MAGIC) + 65
    ok = data.startswith(_MAGIC) and len(data) >= head and data[head - 1:head] == b"\n"
    payload = data[head:]
    if ok and hashlib.sha256(payload).hexdigest().encode() == data[len(_MAGIC):head - 1]:
        return payload
    _discard(path)
    return None


def _discard(path: Path) -> None:
    STATS["corrupt"] += 1
    try:
        path.unlink()
    except OSError:
        pass


def _notice(key: str, text: str) -> None:
    if key not in _notices:
        _notices.add(key)
        warnings.warn(text, CompileNotice, stacklevel=3)


# ---------------------------------------------------------------- built functions
def cached_function(build: Callable[[], ca.Function], key: Sequence, *, native: bool = False,
                    mode: Optional[str] = None) -> ca.Function:
    """The Function ``build()`` returns, from the on-disk cache when an earlier process built it.

    Parameters
    ----------
    build : callable
        Builds the CasADi Function (called on a miss only).
    key : sequence of plain data
        Everything the function is computed from besides footms' code, e.g.
        ``(model_digest(model), "inverse_dynamics", loads, gravity)``;
        hashed with :func:`model_digest` together with footms' sources and
        the CasADi version.
    native : bool
        Worth compiling to native code (evaluated many times): then
        :func:`native_function` applies ``mode``.
    mode : {'auto', 'sync', 'off'}, optional
        Default :func:`native_mode`.

    Returns
    -------
    casadi.Function
        Same inputs, outputs and numbers as ``build()``'s.
    """
    digest = model_digest(("function", _source_digest(), list(key)))
    path = cache_dir() / "functions" / f"{digest}.casadi"
    f = None
    if native and (native_mode() if mode is None else mode) != "off":
        fn = _native_from_pointer(path)
        if fn is not None:  # native code known for this entry: no need to read the entry itself
            STATS["loaded"] += 1
            return fn
    payload = _read_entry(path)
    if payload is not None and native:
        fn = _cached_native(payload, mode, path)
        if fn is not None:  # native code for this entry: no need to deserialize it (0.05-0.2 s)
            STATS["loaded"] += 1
            return fn
    if payload is not None:
        try:
            f = ca.Function.deserialize(payload.decode("latin-1"))
            STATS["loaded"] += 1
            STATS["deserialized"] += 1
        except RuntimeError:
            _discard(path)
            f = None
    if f is None:
        f = build()
        STATS["built"] += 1
        payload = f.serialize().encode("latin-1")
        try:
            _write_atomic(path, payload)
        except OSError as e:
            _notice("write", f"cache folder {path.parent} is not writable ({e.strerror}); "
                    "functions are rebuilt each run")
    if native:
        fn = native_function(f, mode=mode, payload=payload)
        if fn is not None:
            _write_pointer(path, _library_path(f.name(), payload, _compiler(), tuple(FLAGS)))
            return fn
    return f


# ---------------------------------------------------------------- native code
def _library_path(name: str, payload: bytes, cc: tuple[str, str], flags: Sequence[str]) -> Path:
    """Where the native library of a serialized function named ``name`` lives."""
    return cache_dir() / "native" / f"{name}_{_native_key(payload, cc, flags)}.so"


def _pointer_path(entry: Path) -> Optional[Path]:
    """The pointer from ``entry`` to its native library for this compiler and flags (None: no compiler)."""
    cc = _compiler()
    if cc is None:
        return None
    return entry.with_name(f"{entry.stem}.{_native_key(b'', cc, tuple(FLAGS))[:16]}.native")


def _write_pointer(entry: Path, lib: Path) -> None:
    """Record (atomically) that ``lib`` holds the native code of ``entry``; best effort."""
    pointer = _pointer_path(entry)
    if pointer is None:
        return
    try:
        _write_atomic(pointer, lib.name.encode())
    except OSError:
        pass


def _native_from_pointer(entry: Path) -> Optional[ca.Function]:
    """The native library the pointer of ``entry`` names, verified and loaded (None: no pointer or library)."""
    pointer = _pointer_path(entry)
    if pointer is None or not pointer.exists():
        return None
    text = _read_entry(pointer)
    if text is None:
        return None
    name = text.decode()
    lib = cache_dir() / "native" / name
    if lib.parent != cache_dir() / "native" or not name.endswith(".so") or len(name) <= 36:
        _discard(pointer)
        return None
    return _load_native(name[: -len("_.so") - 32], lib)


def _cached_native(payload: bytes, mode: Optional[str], entry: Optional[Path] = None) -> Optional[ca.Function]:
    """The native library compiled earlier for this serialized function (None: none yet, or ``off``).

    Found by its key alone (the library is named ``<function name>_<key>.so``), so the function
    need not be deserialized to learn its name. With ``entry``, a pointer from that entry to the
    library is written for later processes (:func:`_native_from_pointer`).
    """
    if (native_mode() if mode is None else mode) == "off":
        return None
    cc = _compiler()
    if cc is None:
        return None
    key = _native_key(payload, cc, tuple(FLAGS))
    found = sorted((cache_dir() / "native").glob(f"*_{key}.so"))
    if len(found) != 1:
        return None
    fn = _load_native(found[0].name[: -len(f"_{key}.so")], found[0])
    if fn is not None and entry is not None:
        _write_pointer(entry, found[0])
    return fn


def native_function(f: ca.Function, mode: Optional[str] = None, flags: Sequence[str] = FLAGS,
                    payload: Optional[bytes] = None, jacobian: bool = False,
                    options: Optional[dict] = None) -> Optional[ca.Function]:
    """Native code for ``f`` from the cache, compiled now (``sync``) or in the background (``auto``).

    With ``jacobian`` the library also holds ``f``'s Jacobian function (CasADi finds it by name),
    for solvers that need derivatives (integrators, Newton); such a library is only compiled in
    the foreground. ``options`` are passed to ``casadi.external`` (e.g. ``{"enable_fd": True}``
    for a solver that builds derivative functions it never calls).

    Returns the native Function, or None when the virtual machine is to
    be used now (mode ``off``, no C compiler, compiling in the background,
    or compilation failed).
    """
    mode = native_mode() if mode is None else mode
    if mode == "off":
        return None
    cc = _compiler()
    if cc is None:
        _notice("nocc", "no C compiler found ($CC, gcc, cc, clang); CasADi's virtual "
                "machine evaluates the functions (same numbers, slower)")
        return None
    if payload is None:
        payload = f.serialize().encode("latin-1")
    key_flags = (*flags, "+jacobian") if jacobian else tuple(flags)
    lib = _library_path(f.name(), payload, cc, key_flags)
    fn = _load_native(f.name(), lib, options)
    if fn is not None:
        return fn
    if mode == "sync" or jacobian:
        return _load_native(f.name(), lib, options) if _build_native(payload, lib, cc[0], flags, jacobian) else None
    _start_background(payload, lib, cc[0], flags)
    return None


def _load_native(name: str, lib: Path, options: Optional[dict] = None) -> Optional[ca.Function]:
    """Verify the library against its checksum file and load it; a damaged pair is removed."""
    if not lib.exists():
        return None
    sig = lib.with_name(lib.name + ".sha256")
    try:
        want = sig.read_text().strip()
        have = hashlib.sha256(lib.read_bytes()).hexdigest()
    except OSError:
        want, have = "", "missing"
    if want != have:
        _discard(lib)
        return None
    try:
        fn = ca.external(name, str(lib), dict(options or {}))
    except RuntimeError:
        _discard(lib)
        return None
    STATS["native_loaded"] += 1
    return fn


def _build_native(payload: bytes, lib: Path, cc: str, flags: Sequence[str], jacobian: bool = False) -> bool:
    """Generate C for the serialized function and compile it to ``lib`` (atomically); True if built."""
    f = ca.Function.deserialize(payload.decode("latin-1"))
    lib.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="footms-cg-", dir=lib.parent) as tmp:
        name = f.name()
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        cg.add(f)
        if jacobian:
            cg.add(f.jacobian())
        cg.generate(tmp + os.sep)
        part = Path(tmp) / lib.name
        try:
            subprocess.run([cc, "-fPIC", "-shared", *flags, str(Path(tmp) / f"{name}.c"), "-o", str(part)],
                           check=True, capture_output=True, timeout=1800)
        except (OSError, subprocess.SubprocessError):
            return False
        digest = hashlib.sha256(part.read_bytes()).hexdigest()
        sig = Path(tmp) / (lib.name + ".sha256")
        sig.write_text(digest + "\n")
        os.replace(sig, lib.with_name(lib.name + ".sha256"))  # checksum first, then the library
        os.replace(part, lib)
    STATS["compiled"] += 1
    return True


def _start_background(payload: bytes, lib: Path, cc: str, flags: Sequence[str]) -> None:
    """Compile in a detached process unless another process is compiling this library."""
    lock = lib.with_name(lib.name + ".lock")
    try:
        lib.parent.mkdir(parents=True, exist_ok=True)
        if lock.exists() and time.time() - lock.stat().st_mtime > _LOCK_STALE_S:
            lock.unlink(missing_ok=True)  # a compile that died
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return
    except OSError:
        return
    src = lib.with_name(lib.name + ".casadi")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(f"{os.getpid()}\n")
        _write_atomic(src, payload)
        _spawn_detached([sys.executable, "-m", "footms.engine.compile", str(src), str(lib), cc, *flags])
    except OSError:
        lock.unlink(missing_ok=True)
        return
    STATS["background"] += 1
    _notice("bg", f"compiling CasADi functions to native code in the background (cache "
            f"{lib.parent.parent}); later runs use it")


def _spawn_detached(argv: list[str]) -> None:
    """Start ``argv`` in its own session, not waited for (it outlives this process)."""
    if hasattr(os, "posix_spawn"):
        null = os.devnull
        os.posix_spawn(argv[0], argv, dict(os.environ), setsid=True, file_actions=[
            (os.POSIX_SPAWN_OPEN, 0, null, os.O_RDONLY, 0),
            (os.POSIX_SPAWN_OPEN, 1, null, os.O_WRONLY, 0),
            (os.POSIX_SPAWN_OPEN, 2, null, os.O_WRONLY, 0)])
    else:  # pragma: no cover - Windows
        subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         creationflags=getattr(subprocess, "DETACHED_PROCESS", 0), close_fds=True)


#: Niceness of the background compile (and of its session's scheduling group, see below).
BACKGROUND_NICE = 10


def _lower_priority(nice: int = BACKGROUND_NICE) -> None:
    """Give this process (the background compile, which runs in a session of its own) low CPU priority.

    ``os.nice`` alone is not enough on Linux with autogrouping (``kernel.sched_autogroup_enabled``,
    on by default): the scheduler first shares the CPUs equally between sessions, and a process's
    nice value only counts inside its own session. A detached compile would then take half of a
    2-core machine from the command that started it (a cold demo study ran twice as long).
    Writing the nice value to ``/proc/self/autogroup`` lowers the whole session's share; best
    effort (no such file elsewhere, or no permission).
    """
    if hasattr(os, "nice"):
        try:
            os.nice(nice)
        except OSError:
            pass
    try:
        with open("/proc/self/autogroup", "w") as fh:
            fh.write(f"{int(nice)}\n")
    except OSError:
        pass


def _background_main(argv: Sequence[str]) -> int:
    """``python -m footms.engine.compile SRC LIB CC [FLAGS...]``: the background compile."""
    src, lib, cc, flags = Path(argv[0]), Path(argv[1]), argv[2], list(argv[3:])
    lock = lib.with_name(lib.name + ".lock")
    try:
        _lower_priority()
        payload = _read_entry(src)
        return 0 if payload is not None and _build_native(payload, lib, cc, flags) else 1
    finally:
        src.unlink(missing_ok=True)
        lock.unlink(missing_ok=True)


def compile_function(f: ca.Function, flags: Sequence[str] = FLAGS, jacobian: bool = False,
                     options: Optional[dict] = None) -> Optional[ca.Function]:
    """A natively compiled copy of ``f``, from the cache or compiled now; None without a compiler.

    ``jacobian`` and ``options``: see :func:`native_function`. Callers fall back to CasADi's
    virtual machine on None (same numbers, slower).
    """
    return native_function(f, mode="sync", flags=flags, jacobian=jacobian, options=options)


# ---------------------------------------------------------------- maintenance
def cache_info() -> dict:
    """What the cache holds.

    Returns
    -------
    dict
        ``path`` (str), ``functions`` and ``native`` (number of entries),
        ``bytes`` (total size), ``compiler`` (path and version, or None),
        ``casadi`` (version), ``native_mode``.
    """
    root = cache_dir()
    files = [p for p in root.rglob("*") if p.is_file()] if root.exists() else []
    cc = _compiler()
    return {
        "path": str(root),
        "functions": sum(1 for p in files if p.parent.name == "functions" and p.suffix == ".casadi"),
        "native": sum(1 for p in files if p.parent.name == "native" and p.suffix == ".so"),
        "bytes": sum(p.stat().st_size for p in files),
        "compiler": None if cc is None else f"{cc[0]} ({cc[1]})",
        "casadi": ca.__version__,
        "native_mode": native_mode(),
    }


def clear_cache() -> int:
    """Remove every entry of the cache folder (``functions/`` and ``native/``); returns the number of files removed."""
    n = 0
    root = cache_dir()
    for sub in ("functions", "native", "casadi"):  # casadi/: the folder of footms < 0.2
        d = root / sub
        if d.exists():
            n += sum(1 for p in d.rglob("*") if p.is_file())
            shutil.rmtree(d, ignore_errors=True)
    return n


if __name__ == "__main__":  # pragma: no cover - the background compile process
    sys.exit(_background_main(sys.argv[1:]))

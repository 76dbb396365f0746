"""The on-disk cache of built and compiled CasADi functions (footms.engine.compile).

Processes are real subprocesses sharing one cache folder; what is checked is
what each process counted (functions built, loaded, compiled, native code
loaded, damaged entries) and that every process gives the same numbers as
building the functions from scratch. No timings.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from footms.engine import compile as cc
from joint_model import write_joint_model

REPO = Path(__file__).resolve().parents[1]

# A process that builds the moment arms and the inverse dynamics of the joint model (every
# joint type, couplers, Ball/Free speeds) and prints what it counted and computed.
SCRIPT = r"""
import json, sys
import numpy as np
from footms.io.osim import read_osim
from footms.engine import compile as cc
from footms.engine.kinematic_model import KinematicModel
from footms.engine.dynamics import AppliedLoad, Dynamics
m = read_osim(sys.argv[1])
km = KinematicModel(m)
rng = np.random.default_rng(3)
Q = km.complete(rng.uniform(-0.3, 0.3, (4, km.nq)))
L, MA = km.evaluate_many(km.moment_arm_function(["pin_rz", "cust_a"]), Q)
dyn = Dynamics(km, loads=[AppliedLoad("b5")])
tau = dyn.inverse_dynamics(Q, 0.5 * Q, -Q, np.tile(np.arange(9.0), (4, 1)))
print(json.dumps({"stats": cc.STATS, "L": L.tolist(), "MA": MA.tolist(), "tau": tau.tolist(),
                  "native": dyn.function.class_name() == "External"}))
"""


@pytest.fixture
def model_path(tmp_path) -> Path:
    return write_joint_model(tmp_path / "joints.osim")


def _run(model: Path, cache: Path, native: str = "off", **env) -> dict:
    e = dict(os.environ, FOOTMS_CACHE_DIR=str(cache), FOOTMS_NATIVE=native, **env)
    e["PYTHONPATH"] = os.pathsep.join([str(REPO), e.get("PYTHONPATH", "")])
    r = subprocess.run([sys.executable, "-c", SCRIPT, str(model)], capture_output=True, text=True, env=e,
                       timeout=900)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    out["stderr"] = r.stderr
    return out


def _same(a: dict, b: dict) -> None:
    for k in ("L", "MA", "tau"):
        np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]), err_msg=k)


def test_second_process_loads_what_the_first_built(model_path, tmp_path):
    cache = tmp_path / "cache"
    first = _run(model_path, cache)
    assert first["stats"]["built"] >= 3 and first["stats"]["loaded"] == 0
    entries = sorted((cache / "functions").glob("*.casadi"))
    assert len(entries) == first["stats"]["built"]
    second = _run(model_path, cache)
    assert second["stats"]["built"] == 0
    assert second["stats"]["loaded"] == first["stats"]["built"]
    _same(first, second)


def test_results_identical_without_cache(model_path, tmp_path, monkeypatch):
    """A process that loads every function from the cache gives the numbers of functions built here."""
    from footms.engine import dynamics, kinematic_model
    from footms.io.osim import read_osim

    cache = tmp_path / "cache"
    _run(model_path, cache)
    warm = _run(model_path, cache)
    assert warm["stats"]["built"] == 0
    # no cache at all in this process: every function is what its build() returns
    monkeypatch.setattr(kinematic_model, "cached_function", lambda build, key, **kw: build())
    monkeypatch.setattr(dynamics, "cached_function", lambda build, key, **kw: build())
    km = kinematic_model.KinematicModel(read_osim(model_path))
    rng = np.random.default_rng(3)
    Q = km.complete(rng.uniform(-0.3, 0.3, (4, km.nq)))
    L, MA = km.evaluate_many(km.moment_arm_function(["pin_rz", "cust_a"]), Q)
    dyn = dynamics.Dynamics(km, loads=[dynamics.AppliedLoad("b5")])
    tau = dyn.inverse_dynamics(Q, 0.5 * Q, -Q, np.tile(np.arange(9.0), (4, 1)))
    _same(warm, {"L": L, "MA": MA, "tau": tau})


def test_damaged_entry_is_detected_and_rebuilt(model_path, tmp_path):
    cache = tmp_path / "cache"
    first = _run(model_path, cache)
    entries = sorted((cache / "functions").glob("*.casadi"))
    data = bytearray(entries[0].read_bytes())
    data[len(data) // 2] ^= 0xFF  # one flipped byte in the payload
    entries[0].write_bytes(bytes(data))
    entries[1].write_bytes(entries[1].read_bytes()[:100])  # a truncated file
    second = _run(model_path, cache)
    assert second["stats"]["corrupt"] == 2
    assert second["stats"]["built"] == 2
    assert second["stats"]["loaded"] == first["stats"]["built"] - 2
    _same(first, second)
    third = _run(model_path, cache)  # the rebuilt entries are good
    assert third["stats"]["built"] == 0 and third["stats"]["corrupt"] == 0


def test_changed_model_is_a_miss(model_path, tmp_path):
    cache = tmp_path / "cache"
    first = _run(model_path, cache)
    text = model_path.read_text()
    changed = tmp_path / "changed.osim"
    # one body's mass changes: inverse dynamics must be rebuilt, the kinematics not
    i = text.index("<mass>")
    j = text.index("</mass>", i)
    changed.write_text(text[:i] + "<mass>7.25" + text[j:])
    second = _run(changed, cache)
    assert second["stats"]["built"] >= 1
    assert not np.allclose(first["tau"], second["tau"])
    _same(second, _run(changed, tmp_path / "fresh"))


def test_concurrent_processes_share_the_folder(model_path, tmp_path):
    cache = tmp_path / "cache"
    e = dict(os.environ, FOOTMS_CACHE_DIR=str(cache), FOOTMS_NATIVE="off")
    e["PYTHONPATH"] = os.pathsep.join([str(REPO), e.get("PYTHONPATH", "")])
    procs = [subprocess.Popen([sys.executable, "-c", SCRIPT, str(model_path)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=e) for _ in range(2)]
    outs = []
    for p in procs:
        out, err = p.communicate(timeout=900)
        assert p.returncode == 0, err
        outs.append(json.loads(out.strip().splitlines()[-1]))
    _same(outs[0], outs[1])
    assert not list((cache / "functions").glob("*.tmp")) and not list((cache / "functions").glob(".*"))
    after = _run(model_path, cache)
    assert after["stats"]["built"] == 0 and after["stats"]["corrupt"] == 0
    _same(outs[0], after)


def test_cache_folder(monkeypatch, tmp_path):
    monkeypatch.delenv("FOOTMS_CACHE_DIR", raising=False)
    monkeypatch.delenv("FOOTMS_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cc.cache_dir() == tmp_path / "xdg" / "footms"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cc.cache_dir() == tmp_path / "home" / ".cache" / "footms"
    monkeypatch.delenv("FOOTMS_CACHE", raising=False)
    monkeypatch.setenv("FOOTMS_CACHE", str(tmp_path / "short"))
    assert cc.cache_dir() == tmp_path / "short"
    monkeypatch.setenv("FOOTMS_CACHE_DIR", str(tmp_path / "mine"))
    assert cc.cache_dir() == tmp_path / "mine"
    monkeypatch.setenv("FOOTMS_NATIVE", "sometimes")
    with pytest.raises(ValueError, match="FOOTMS_NATIVE"):
        cc.native_mode()


def test_override_is_where_the_entries_go(model_path, tmp_path):
    cache = tmp_path / "elsewhere"
    _run(model_path, cache, XDG_CACHE_HOME=str(tmp_path / "xdg"))
    assert list((cache / "functions").glob("*.casadi"))
    assert not (tmp_path / "xdg").exists()


def test_model_digest_is_content():
    from footms.model import Body, Model

    a = Model("m", {"b": Body("b", 1.0)})
    b = Model("m", {"b": Body("b", 1.0)})
    b.source = "/somewhere/else.osim"
    assert cc.model_digest(a) == cc.model_digest(b)
    b.bodies["b"].mass = 1.0 + 2.0 ** -40
    assert cc.model_digest(a) != cc.model_digest(b)


needs_cc = pytest.mark.skipif(cc._compiler() is None, reason="no C compiler on this machine")


@needs_cc
def test_native_code_compiled_once_and_reused(model_path, tmp_path):
    cache = tmp_path / "cache"
    vm = _run(model_path, tmp_path / "vm")
    first = _run(model_path, cache, native="sync")
    assert first["stats"]["compiled"] >= 2 and first["native"]
    libs = sorted((cache / "native").glob("*.so"))
    assert len(libs) == first["stats"]["compiled"]
    second = _run(model_path, cache, native="sync")
    assert second["stats"]["compiled"] == 0 and second["stats"]["native_loaded"] == len(libs)
    # an entry with native code is loaded from its library alone, not deserialized first
    assert second["stats"]["deserialized"] == second["stats"]["loaded"] - len(libs)
    for k in ("L", "MA", "tau"):  # the same graph evaluated in C
        np.testing.assert_allclose(first[k], vm[k], rtol=1e-12, atol=1e-12, err_msg=k)
    _same(first, second)
    # each entry points to its library (found without reading the entry); a damaged pointer is
    # detected, the library found from the entry instead and the pointer written again
    pointers = sorted((cache / "functions").glob("*.native"))
    assert len(pointers) == len(libs)
    pointers[0].write_bytes(pointers[0].read_bytes()[:-3])
    again = _run(model_path, cache, native="sync")
    assert again["stats"]["corrupt"] == 1 and again["stats"]["compiled"] == 0
    assert again["stats"]["native_loaded"] == len(libs) and again["native"]
    assert len(list((cache / "functions").glob("*.native"))) == len(libs)
    _same(first, again)
    # a damaged library is detected by its checksum, removed and compiled again
    data = bytearray(libs[0].read_bytes())
    data[len(data) // 3] ^= 0xFF
    libs[0].write_bytes(bytes(data))
    third = _run(model_path, cache, native="sync")
    assert third["stats"]["corrupt"] == 1 and third["stats"]["compiled"] == 1
    _same(first, third)


@needs_cc
def test_auto_compiles_in_the_background(model_path, tmp_path):
    cache = tmp_path / "cache"
    first = _run(model_path, cache, native="auto")
    assert first["stats"]["background"] >= 2 and first["stats"]["compiled"] == 0 and not first["native"]
    assert "compiling CasADi functions to native code in the background" in first["stderr"]
    # wait for the background compiles (they remove their lock when done)
    deadline = time.monotonic() + 900
    while list((cache / "native").glob("*.lock")) and time.monotonic() < deadline:
        time.sleep(0.5)
    assert not list((cache / "native").glob("*.lock")), "background compile did not finish"
    second = _run(model_path, cache, native="auto")
    assert second["stats"]["native_loaded"] >= 2 and second["stats"]["background"] == 0 and second["native"]
    for k in ("L", "MA", "tau"):
        np.testing.assert_allclose(second[k], first[k], rtol=1e-12, atol=1e-12, err_msg=k)
    assert not list((cache / "native").glob("*.casadi"))  # the background job's input is removed


def test_without_compiler_a_notice_and_the_virtual_machine(model_path, tmp_path):
    r = _run(model_path, tmp_path / "cache", native="sync", CC="/nonexistent/cc",
             PATH=str(tmp_path / "empty"))
    assert r["stats"]["compiled"] == 0 and not r["native"]
    assert r["stderr"].count("no C compiler found") == 1


def test_cache_commands(model_path, tmp_path, monkeypatch):
    from cli.main import main

    cache = tmp_path / "cache"
    _run(model_path, cache)
    monkeypatch.setenv("FOOTMS_CACHE_DIR", str(cache))
    n = len(list((cache / "functions").glob("*.casadi")))
    r = CliRunner().invoke(main, ["cache", "info"])
    assert r.exit_code == 0, r.output
    assert str(cache) in r.output and f"built functions:  {n}" in r.output
    r = CliRunner().invoke(main, ["cache", "clear"])
    assert r.exit_code == 0 and f"removed {n} file(s)" in r.output
    assert not (cache / "functions").exists()
    r = CliRunner().invoke(main, ["cache", "info"])
    assert "built functions:  0" in r.output
    shutil.rmtree(cache, ignore_errors=True)


@pytest.mark.skipif(not Path("/proc/self/autogroup").exists(),
                    reason="no /proc/self/autogroup (not Linux, or a kernel without scheduler autogroups)")
def test_background_compile_runs_at_low_priority(tmp_path):
    """The detached compile has a session of its own; with autogroups its nice value alone would not
    lower its share of the CPUs, so its session's group is niced too (a cold demo study ran twice as
    long while the compiles took half the machine)."""
    out = tmp_path / "priority.txt"
    code = ("import os, sys; from footms.engine.compile import _lower_priority; _lower_priority(); "
            "open(sys.argv[1] + '.part', 'w').write(f'{os.getsid(0)} {os.nice(0)} ' + "
            "open('/proc/self/autogroup').read()); os.replace(sys.argv[1] + '.part', sys.argv[1])")
    cc._spawn_detached([sys.executable, "-c", code, str(out)])
    deadline = time.monotonic() + 120
    while not out.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    sid, nice, group = out.read_text().split(maxsplit=2)
    assert int(sid) != os.getsid(0)  # its own session, as the background compile runs
    assert int(nice) >= cc.BACKGROUND_NICE
    assert group.split()[-2] == "nice" and int(group.split()[-1]) >= cc.BACKGROUND_NICE

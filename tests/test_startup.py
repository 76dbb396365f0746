"""Start-up of the command line: what importing it and a command's module loads (no timings).

Each check runs in a fresh interpreter (a subprocess) so that what the test
process already imported does not count.
"""
from __future__ import annotations

import json
import signal
import time
import os
import subprocess
import sys
import types
from pathlib import Path

import pytest
from click.testing import CliRunner

from cli.main import COMMAND_TABLE, main
from footms.util import lazy

REPO = Path(__file__).resolve().parents[1]
HEAVY = ["pandas", "matplotlib", "matplotlib.pyplot", "scipy.signal", "scipy.interpolate", "scipy.stats",
         "scipy.optimize", "scipy.spatial", "scipy.linalg", "trimesh", "ezc3d", "h5py"]
#: what a command on files (footms ik/id/so) never needs: the subject pipeline and the cohort generators
PIPELINE = ["footms.pipeline.runner", "footms.pipeline.context", "footms.pipeline.executor", "footms.study.config",
            "footms.datasets.demo", "footms.datasets.real_feet"]


def _loaded_after(code: str, modules: list[str] = HEAVY, env: dict | None = None) -> list[str]:
    """Which of ``modules`` are really imported (not stand-ins) after running ``code`` in a new interpreter."""
    probe = (f"{code}\nimport json, sys\nfrom footms.util.lazy import is_loaded\n"
             f"print(json.dumps([m for m in {modules!r} if is_loaded(m)]))")
    env = dict(os.environ if env is None else env,
               PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_cli_main_imports_no_command_and_nothing_heavy():
    assert _loaded_after("import cli.main") == []
    # the group's own modules (cli.group, cli.commands) but no command module (cli.*_cmd, cli.options, cli.common)
    code = "import sys, cli.main\nassert not [m for m in sys.modules if m.startswith('cli.') and m not in " \
           "('cli.main', 'cli.group', 'cli.commands')], sorted(sys.modules)"
    assert _loaded_after(code) == []


@pytest.mark.parametrize("command", ["id", "ik", "so", "cache"])
def test_command_modules_import_no_plotting_tables_or_signal_processing(command):
    """``footms id/ik/so`` load matplotlib, pandas, scipy.signal, trimesh only when they use them."""
    module = COMMAND_TABLE[command][0]
    assert _loaded_after(f"import cli.main, {module}") == []


@pytest.mark.parametrize("command", ["id", "ik", "so"])
def test_file_commands_import_no_pipeline_runner_or_cohort_generator(command):
    """``footms id/ik/so MODEL MOTION`` do not import the subject pipeline (runner, stage context, study
    configs, executors) nor the demo cohort and the foot builder behind it."""
    assert _loaded_after(f"import cli.main, {COMMAND_TABLE[command][0]}", PIPELINE) == []


def test_splines_of_id_and_so_do_not_load_scipy_interpolate():
    """The natural splines (coordinates, external loads, model GCVSplines) are footms' own numpy code."""
    code = r"""
import numpy as np
from footms.util import lazy
lazy.install()
from footms.analyses.signal import NaturalSpline
from footms.engine.splines import gcv_spline_pieces, natural_spline_coefficients
x = np.linspace(0.0, 1.0, 30)
NaturalSpline(x, np.sin(x), 5)(x, 2); NaturalSpline(x, np.cos(x), 3)(x, 1)
gcv_spline_pieces(x, np.sin(x), 3); natural_spline_coefficients(x, np.sin(x))
"""
    assert _loaded_after(code, ["scipy.interpolate", "scipy.linalg"]) == []


def test_gait_events_and_the_grf_low_pass_do_not_load_scipy_signal():
    """Heel strikes (Zeni) and the GRF's Butterworth low-pass are footms' own numpy code (scipy.signal
    took about a second to import in every stage process that detects strides or filters GRF)."""
    code = r"""
import numpy as np
from footms.util import lazy
lazy.install()
from footms.analyses.signal import butter_lowpass
from footms.util.gait_events import zeni_events
t = np.arange(0.0, 3.0, 0.01)
heel = np.c_[1.2 * t + 0.3 * np.sin(2 * np.pi * t), 0 * t, 0 * t]
toe = heel + [0.2, 0.0, 0.0]
sacrum = np.c_[1.2 * t, 0 * t, 0 * t + 1.0]
assert len(zeni_events(t, heel, toe, sacrum).heel_strike) >= 2
butter_lowpass(np.sin(t)[:, None], 100.0, 6.0, 2)
"""
    assert _loaded_after(code, ["scipy.signal"]) == []


@pytest.mark.parametrize("preset, expected", [({}, "1"), ({"OPENBLAS_NUM_THREADS": "3"}, "3"),
                                              ({"FOOTMS_BLAS_THREADS": "2"}, "2"),
                                              ({"FOOTMS_BLAS_THREADS": "0"}, None)])
def test_the_command_line_limits_blas_threads_unless_told(preset, expected):
    """``cli.main`` sets OPENBLAS_NUM_THREADS (and OMP/MKL/BLIS) before numpy loads; a value the user
    set is kept; FOOTMS_BLAS_THREADS chooses the count (0: leave the variables alone)."""
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS",
                                                             "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
                                                             "FOOTMS_BLAS_THREADS")}
    env.update(preset)
    code = ("import os, cli.main, numpy\n"
            "print(os.environ.get('OPENBLAS_NUM_THREADS'), os.environ.get('OMP_NUM_THREADS'))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                       env=dict(env, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])))
    assert r.returncode == 0, r.stderr
    openblas, omp = r.stdout.split()
    assert openblas == str(expected)
    assert omp == ("None" if expected is None else "1" if "OPENBLAS_NUM_THREADS" in preset else str(expected))


def test_help_lines_are_the_commands_own():
    """``footms --help`` shows each command's own first help sentence (the table cannot drift)."""
    res = CliRunner().invoke(main, ["--help"])
    assert res.exit_code == 0, res.output
    for name, (module, attr, line) in COMMAND_TABLE.items():
        cmd = main.get_command(None, name)
        assert cmd is getattr(sys.modules[module], attr)
        assert cmd.name == name
        assert cmd.get_short_help_str(limit=10_000) == line, name
        assert f"  {name} " in res.output


def test_a_command_runs_through_the_lazy_group():
    res = CliRunner().invoke(main, ["cache", "info"])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(main, ["no-such-command"])
    assert res.exit_code != 0 and "No such command" in res.output


def test_stand_in_modules_load_on_first_use():
    """The stand-in of footms.util.lazy: attribute use imports the real module, which then serves it."""
    code = r"""
import sys
from footms.util import lazy
lazy.install(["json.tool", "colorsys", "xml.dom.minidom"])
import colorsys
import colorsys as again
assert not lazy.is_loaded("colorsys") and again is colorsys
rgb = colorsys.hsv_to_rgb(0.0, 1.0, 1.0)
assert rgb == (1.0, 0.0, 0.0) and lazy.is_loaded("colorsys")
from xml.dom.minidom import parseString   # a from-import loads at once
assert lazy.is_loaded("xml.dom.minidom") and parseString("<a/>").documentElement.tagName == "a"
import json.decoder
assert lazy.module("json.decoder") is json.decoder  # already imported: the real module
"""
    assert _loaded_after(code) == []


def test_a_module_that_is_not_installed_still_fails_to_import():
    code = r"""
from footms.util import lazy
lazy.install(["footms_no_such_module_xyz"])
try:
    import footms_no_such_module_xyz  # noqa: F401
except ImportError:
    pass
else:
    raise AssertionError("a stand-in for a module that does not exist")
"""
    assert _loaded_after(code) == []


def test_lazy_module_stand_in():
    m = lazy.module("footms_no_such_module_xyz")
    assert isinstance(m, types.ModuleType) and not lazy.is_loaded("footms_no_such_module_xyz")
    with pytest.raises(ModuleNotFoundError):
        m.anything


def test_ctrl_c_during_a_lazy_import_is_not_lost(tmp_path):
    """A package that swallows KeyboardInterrupt while it imports (trimesh wraps its optional imports
    in ``except BaseException``) must not eat a Ctrl-C pressed during its first-use import: it is
    held until the import ends, then interrupts."""
    (tmp_path / "swallower.py").write_text(
        "import pathlib, sys, time\n"
        "pathlib.Path(sys.argv[1]).write_text('importing')\n"
        "try:\n"
        "    for _ in range(200):\n"
        "        time.sleep(0.01)\n"
        "except BaseException:\n"
        "    pass\n"
        "VALUE = 1\n")
    marker = tmp_path / "marker"
    code = ("import sys\nfrom footms.util import lazy\nlazy.install(['swallower'])\nimport swallower\n"
            "swallower.VALUE\nimport time\nfor _ in range(500):\n    time.sleep(0.01)\nprint('not interrupted')\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    p = subprocess.Popen([sys.executable, "-c", code, str(marker)], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    for _ in range(60000):  # until the import has started (a hang guard, not a timing)
        if marker.exists() or p.poll() is not None:
            break
        time.sleep(0.01)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=600)
    assert "not interrupted" not in out
    assert p.returncode != 0 and "KeyboardInterrupt" in err

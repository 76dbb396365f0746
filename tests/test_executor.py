"""Cohorts beyond one machine: a study's subjects on a dask.distributed cluster (a LocalCluster of 2
worker processes here) give the same bytes as the serial run, provenance timestamps aside; local
worker processes too; landmark-sensitivity samples in batches on an executor give the one-batch
numbers."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from cli.main import main
from footms.datasets import demo
from footms.pipeline.cohort import run_study
from footms.pipeline.executor import DaskExecutor, LocalExecutor, make_executor
from footms.io.errors import FootmsInputError
from footms.study.study_file import load_study

STAGES = ["build-foot", "attach", "torsion", "axes", "moment-arms"]
FAST = {"build_foot": {"png": False}, "axes": {"png": False}, "moment_arms": {"png": False, "points": 5},
        "attach": {"propose_afm": False}}


def _study(root: Path) -> Path:
    specs = [demo.default_cohort()[0], demo.default_cohort()[4]]  # one control, one varus
    demo.make_demo_cohort(root / "cohort", specs, study_config=False)
    p = root / "study.yaml"
    p.write_text(yaml.safe_dump({"name": "ex", "subjects_dir": "cohort", "stages": STAGES, "overrides": FAST}))
    return p


def _outputs(root: Path) -> dict[str, bytes]:
    """Every file under the cohort's derivatives; provenance without its timestamps and run times."""
    out = {}
    for p in sorted((root / "cohort" / "derivatives").rglob("*")):
        if not p.is_file():
            continue
        data = p.read_bytes().replace(str(root).encode(), b"<root>")
        if p.name == "provenance.json":
            rec = json.loads(data)
            rec.pop("started"), rec.pop("seconds")
            rec["outputs"] = sorted(rec["outputs"])  # some outputs hold the cohort path; compared as bytes here
            data = json.dumps(rec, sort_keys=True).encode()
        out[p.relative_to(root).as_posix()] = data
    return out


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    # every run in a folder of the same path length: some outputs hold the cohort path (foot.yaml), and
    # YAML folds long lines, so the paths are replaced but must not change the folding
    root = tmp_path_factory.mktemp("ser")
    reports, failures = run_study(load_study(_study(root)), executor=LocalExecutor())
    assert not failures, failures
    assert all(r.ran == STAGES for r in reports.values())
    return root, _outputs(root)


def test_dask_cluster_gives_the_serial_bytes(serial, tmp_path_factory):
    distributed = pytest.importorskip("distributed")
    _, expected = serial
    tmp_path = tmp_path_factory.mktemp("dsk")
    study = load_study(_study(tmp_path))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            distributed.Client(cl) as client:
        reports, failures = run_study(study, executor=DaskExecutor(client))
    assert not failures, failures
    assert [r.subject for r in reports.values()] == [s.id for s in study.subjects]
    assert all(r.ran == STAGES for r in reports.values())
    got = _outputs(tmp_path)
    assert sorted(got) == sorted(expected)
    differ = [k for k in expected if got[k] != expected[k]]
    assert not differ, differ


def test_local_processes_give_the_serial_bytes(serial, tmp_path_factory):
    _, expected = serial
    tmp_path = tmp_path_factory.mktemp("loc")
    reports, failures = run_study(load_study(_study(tmp_path)), executor=LocalExecutor(jobs=2))
    assert not failures
    got = _outputs(tmp_path)
    assert sorted(got) == sorted(expected) and all(got[k] == expected[k] for k in expected)


def test_study_command_takes_the_executor_options(tmp_path):
    study = _study(tmp_path)
    r = CliRunner().invoke(main, ["study", str(study), "-q", "--executor", "dask"])
    assert r.exit_code != 0 and "--scheduler" in r.output
    with pytest.raises(FootmsInputError, match="--jobs"):
        make_executor("local", jobs=0)


def test_sensitivity_batches_on_an_executor_give_the_same_numbers(tmp_path):
    """The samples evaluated in 3 batches in 2 local processes = the samples in one batch here."""
    from footms.analyses.sensitivity import draw_perturbations, landmark_sds, landmark_sensitivity
    from footms.pipeline.stages.sensitivity import landmark_model

    folder = demo.make_demo_cohort(tmp_path / "c", [demo.default_cohort()[0]], trials=False, study_config=False)[0]
    model = landmark_model(folder)
    sds = landmark_sds(model.landmarks, 1e-3)
    dx = draw_perturbations(sds, 12, 4)
    one = landmark_sensitivity(model, 1e-3, 12, perturbations=dx)
    many = landmark_sensitivity(model, 1e-3, 12, perturbations=dx, executor=LocalExecutor(jobs=2), chunks=3)
    for k, v in one.samples.angles.items():
        np.testing.assert_array_equal(many.samples.angles[k], v)
    for k, v in one.samples.moment_arms.items():
        np.testing.assert_array_equal(many.samples.moment_arms[k], v)
    assert one.summary.equals(many.summary)


def test_serial_outputs_are_a_full_run(serial):
    root, expected = serial
    assert any(k.endswith("attach/provenance.json") for k in expected)
    shutil.rmtree(root / "cohort" / "derivatives" / "footms" / "sub-01" / "axes")  # a rerun restores it
    reports, _ = run_study(load_study(root / "study.yaml"))
    assert reports["sub-01"].ran == ["axes"]
    assert _outputs(root) == expected

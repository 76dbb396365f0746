"""footms.io.trc: reading/writing OpenSim .trc marker files.

Expected numbers come from the files' own text (header fields, first/last
rows as printed), from hand-made data, or from OpenSim 4.6's TRCFileAdapter
run in a separate process (tests/oracle/osim_io_oracle.py).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import PIPELINE, need_shared
from oracle import need_opensim, run_oracle

from footms.io.errors import FootmsInputError
from footms.io.trc import MarkerTrial, gaps, read_trc, write_trc

WALK = PIPELINE / "subject01_walk1.trc"
STATIC = PIPELINE / "subject01_static.trc"

HEADER_KEYS = "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames"


def trc_text(
    rows: list[list[str]],
    names: tuple[str, ...] = ("A", "B"),
    units: str | None = "mm",
    rate: str = "100",
    n_frames: int | None = None,
    name_sep: str = "\t\t\t",
    blank_after_header: bool = True,
    trailing_tab: bool = False,
) -> str:
    """A small hand-made .trc file; each row is [frame, time, x, y, z, ...]."""
    n = len(rows) if n_frames is None else n_frames
    keys = HEADER_KEYS if units is not None else HEADER_KEYS.replace("\tUnits", "")
    vals = [rate, rate, str(n), str(len(names))] + ([units] if units is not None else []) + [rate, "1", str(n)]
    lines = [
        "PathFileType\t4\t(X/Y/Z)\thand.trc",
        keys,
        "\t".join(vals),
        "Frame#\tTime\t" + name_sep.join(names) + "\t\t",
        "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, len(names) + 1)),
    ]
    if blank_after_header:
        lines.append("")
    end = "\t" if trailing_tab else ""
    lines += ["\t".join(r) + end for r in rows]
    return "\n".join(lines) + "\n"


def regular_rows(n: int = 5, n_markers: int = 2, rate: float = 100.0) -> list[list[str]]:
    rows = []
    for i in range(n):
        vals = [f"{1000 * i + 10 * j + k:.3f}" for j in range(n_markers) for k in range(3)]
        rows.append([str(i + 1), f"{i / rate:.4f}"] + vals)
    return rows


def _header_fields(path: Path) -> dict[str, str]:
    lines = path.read_text().splitlines()
    return dict(zip(lines[1].split("\t"), [v.strip() for v in lines[2].split("\t")]))


# --------------------------------------------------------------------- real files


def test_walk1_matches_file_text() -> None:
    need_shared(WALK)
    fields = _header_fields(WALK)
    lines = WALK.read_text().splitlines()
    first = lines[6].split("\t")
    last = lines[-1].rstrip("\t").split("\t")
    trial = read_trc(WALK)
    assert trial.n_frames == int(fields["NumFrames"]) == 151
    assert trial.n_markers == int(fields["NumMarkers"]) == 41
    assert trial.units == fields["Units"] == "mm"
    assert trial.rate == float(fields["DataRate"])
    assert trial.marker_names[0] == lines[3].split("\t")[2] == "R.ASIS"
    # first row as printed: 1  0.000000  617.247620  1055.275020  170.781980 (mm)
    assert trial.frames[0] == int(first[0])
    assert trial.time[0] == float(first[1])
    np.testing.assert_allclose(trial.positions[0, 0], [0.61724762, 1.05527502, 0.17078198], rtol=1e-15)
    np.testing.assert_allclose(trial.positions[-1, -1], np.array(last[-3:], float) / 1000, rtol=1e-15)
    assert trial.frames[-1] == int(last[0])
    assert trial.marker("R.ASIS").shape == (151, 3)
    assert all(not g for g in gaps(trial).values())


def test_static_header_and_shape() -> None:
    need_shared(STATIC)
    fields = _header_fields(STATIC)
    trial = read_trc(STATIC)
    assert trial.positions.shape == (int(fields["NumFrames"]), int(fields["NumMarkers"]), 3)
    assert trial.orig_num_frames == int(fields["OrigNumFrames"])


@pytest.mark.parametrize("units", ["mm", "cm", "m"])
def test_round_trip_real_file(tmp_path: Path, units: str) -> None:
    need_shared(WALK)
    trial = read_trc(WALK)
    out = write_trc(tmp_path / f"walk_{units}.trc", trial, units=units)
    back = read_trc(out)
    assert back.units == units
    assert back.marker_names == trial.marker_names
    np.testing.assert_array_equal(back.frames, trial.frames)
    np.testing.assert_allclose(back.time, trial.time, rtol=1e-14, atol=0)
    np.testing.assert_allclose(back.positions, trial.positions, rtol=1e-12, atol=0)
    assert [p.name for p in tmp_path.iterdir()] == [out.name]  # atomic: no temp file left


@pytest.mark.oracle
def test_opensim_reads_written_trc(tmp_path: Path) -> None:
    """OpenSim's TRCFileAdapter reads what footms wrote, gaps included."""
    need_shared(WALK)
    need_opensim()
    trial = read_trc(WALK)
    trial.positions[5:9, 3, :] = np.nan      # gap in a middle marker
    trial.positions[0, -1, :] = np.nan       # gap in the last marker (end of row)
    out = write_trc(tmp_path / "gappy.trc", trial, units="mm")
    res = run_oracle("osim_io_oracle.py", ["trc", out])
    assert res is not None
    assert res["n_rows"] == trial.n_frames
    assert res["labels"] == trial.marker_names
    assert res["meta"]["Units"] == "mm"
    assert float(res["meta"]["DataRate"]) == trial.rate
    np.testing.assert_allclose(res["time"], trial.time, rtol=0, atol=1e-15)
    values = np.array(res["values"], dtype=float).reshape(trial.n_frames, trial.n_markers, 3)
    np.testing.assert_array_equal(np.isnan(values), np.isnan(trial.positions))
    np.testing.assert_allclose(values / 1000.0, trial.positions, rtol=1e-12)


# --------------------------------------------------------------------- hand-made


def test_units_conversion(tmp_path: Path) -> None:
    rows = [["1", "0", "1", "2", "3"], ["2", "0.01", "4", "5", "6"]]
    for units, scale in (("mm", 1e-3), ("cm", 1e-2), ("m", 1.0), ("Meters", 1.0)):
        p = tmp_path / f"u_{units}.trc"
        p.write_text(trc_text(rows, names=("A",), units=units))
        t = read_trc(p)
        np.testing.assert_allclose(t.positions[1, 0], np.array([4.0, 5.0, 6.0]) * scale)


def test_units_missing(tmp_path: Path) -> None:
    p = tmp_path / "nounits.trc"
    p.write_text(trc_text(regular_rows(), units=None))
    with pytest.raises(FootmsInputError) as exc:
        read_trc(p)
    msg = str(exc.value)
    assert "nounits.trc" in msg and "Units" in msg and "mm, cm and m" in msg


def test_units_unknown(tmp_path: Path) -> None:
    p = tmp_path / "inch.trc"
    p.write_text(trc_text(regular_rows(), units="in"))
    with pytest.raises(FootmsInputError, match=r"inch\.trc.*'in'.*mm, cm and m"):
        read_trc(p)


def test_gaps_reported(tmp_path: Path) -> None:
    rows = regular_rows(6)
    rows[1][2:5] = ["", "", ""]            # A missing at frame 2 (empty cells)
    rows[2][2:5] = ["NaN", "NaN", "NaN"]   # ... and frame 3 (NaN text)
    rows[5][5:8] = ["", "", ""]            # B missing at the last frame
    p = tmp_path / "gaps.trc"
    p.write_text(trc_text(rows, trailing_tab=True))
    with pytest.warns(UserWarning, match=r"gaps\.trc.*2 marker\(s\) have gaps.*A \(1 gap\(s\), 2 frames\).*B"):
        t = read_trc(p)
    g = gaps(t)
    assert g["A"] == [(0.01, 0.02, 2)]
    assert g["B"] == [(0.05, 0.05, 1)]
    assert np.isnan(t.positions[1, 0]).all() and not np.isnan(t.positions[0]).any()


def test_gaps_round_trip(tmp_path: Path) -> None:
    pos = np.arange(4 * 3 * 3, dtype=float).reshape(4, 3, 3) / 7.0
    pos[1:3, 0] = np.nan
    pos[3, 2] = np.nan
    trial = MarkerTrial(time=np.arange(4) / 50.0, frames=np.arange(1, 5), marker_names=["a", "b", "c"],
                        positions=pos, rate=50.0)
    out = write_trc(tmp_path / "g.trc", trial, units="cm")
    with pytest.warns(UserWarning, match="gaps"):
        back = read_trc(out)
    np.testing.assert_array_equal(np.isnan(back.positions), np.isnan(pos))
    np.testing.assert_allclose(back.positions, pos, rtol=1e-13)
    assert gaps(back) == {"a": [(0.02, 0.04, 2)], "b": [], "c": [(0.06, 0.06, 1)]}


def test_missing_frames_error_names_frames(tmp_path: Path) -> None:
    rows = regular_rows(8)
    del rows[3:5]  # frames 4 and 5 dropped
    p = tmp_path / "drop.trc"
    p.write_text(trc_text(rows))
    with pytest.raises(FootmsInputError) as exc:
        read_trc(p)
    msg = str(exc.value)
    assert "drop.trc" in msg and "frame 3 -> 6" in msg and "strict=False" in msg


def test_missing_frames_warn_when_not_strict(tmp_path: Path) -> None:
    rows = regular_rows(8)
    del rows[3:5]
    p = tmp_path / "drop.trc"
    p.write_text(trc_text(rows))
    with pytest.warns(UserWarning, match="frame 3 -> 6"):
        t = read_trc(p, strict=False)
    assert t.frames.tolist() == [1, 2, 3, 6, 7, 8]


def test_irregular_time_step(tmp_path: Path) -> None:
    rows = regular_rows(5)
    rows[3][1] = "0.0500"  # frame 4 at 0.05 s instead of 0.03 s (100 Hz)
    p = tmp_path / "dt.trc"
    p.write_text(trc_text(rows))
    with pytest.raises(FootmsInputError, match=r"time 0\.02 s -> 0\.05 s at frame 4"):
        read_trc(p)


def test_times_rounded_to_3_decimals_are_regular(tmp_path: Path) -> None:
    rows = [[str(i + 1), f"{i / 60:.3f}", "1", "2", "3"] for i in range(10)]
    p = tmp_path / "r60.trc"
    p.write_text(trc_text(rows, names=("A",), rate="60.00"))
    assert read_trc(p).n_frames == 10


def test_truncated_row_names_line(tmp_path: Path) -> None:
    rows = regular_rows(4)
    rows[2] = rows[2][:5]  # only marker A on the third data row
    p = tmp_path / "cut.trc"
    p.write_text(trc_text(rows))
    with pytest.raises(FootmsInputError, match=r"cut\.trc, line 9: truncated row with 5 of 8 columns"):
        read_trc(p)


def test_num_frames_disagrees(tmp_path: Path) -> None:
    p = tmp_path / "nf.trc"
    p.write_text(trc_text(regular_rows(4), n_frames=10))
    with pytest.raises(FootmsInputError, match="NumFrames is 10 but the file has 4"):
        read_trc(p)
    with pytest.warns(UserWarning, match="NumFrames"):
        assert read_trc(p, strict=False).n_frames == 4


def test_real_world_quirks(tmp_path: Path) -> None:
    """Trailing tabs, no/extra blank lines, names separated by many tabs, CRLF."""
    rows = regular_rows(3)
    text = trc_text(rows, name_sep="\t\t\t\t\t", blank_after_header=True, trailing_tab=True)
    text = text.replace("\n\n", "\n\n\n").replace("\n", "\r\n")
    p = tmp_path / "quirks.trc"
    p.write_bytes(text.encode())
    t = read_trc(p)
    assert t.marker_names == ["A", "B"]
    np.testing.assert_allclose(t.positions[2, 1], [2.010, 2.011, 2.012])
    p2 = tmp_path / "noblank.trc"
    p2.write_text(trc_text(rows, blank_after_header=False))
    np.testing.assert_array_equal(read_trc(p2).positions, t.positions)


def test_bad_cell_and_duplicate_names(tmp_path: Path) -> None:
    rows = regular_rows(3)
    rows[1][4] = "abc"
    p = tmp_path / "bad.trc"
    p.write_text(trc_text(rows))
    with pytest.raises(FootmsInputError, match=r"line 8: cell 'abc' for marker A \(Z\)"):
        read_trc(p)
    p.write_text(trc_text(regular_rows(3), names=("A", "A")))
    with pytest.raises(FootmsInputError, match="more than once.*A"):
        read_trc(p)


def test_not_a_trc_file(tmp_path: Path) -> None:
    p = tmp_path / "x.trc"
    p.write_text("hello\nworld\n1\n2\n")
    with pytest.raises(FootmsInputError, match="PathFileType"):
        read_trc(p)
    with pytest.raises(FootmsInputError, match="not found"):
        read_trc(tmp_path / "missing.trc")


def test_trial_shape_checked() -> None:
    with pytest.raises(FootmsInputError, match="positions have shape"):
        MarkerTrial(time=np.zeros(3), frames=np.arange(3), marker_names=["a"], positions=np.zeros((3, 2, 3)),
                    rate=100.0)

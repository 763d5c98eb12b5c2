"""The reference column of closed-loop recordings (a recorded set point or dither): read with
time, u and y in one pass (``load_recording(reference_col=...)``), from the config
(``columns.reference``) and the CLI (``designer identify --reference-col``), and used by the
two-stage estimator.

References: the arrays written to the files (read back exactly: ``%.17g`` round-trips a
float64), and :func:`identification.feedback.fit_two_stage` called directly on the in-memory
arrays of a simulated P loop (tests/identification/plants.py), without any file.
"""

import json
import warnings

import numpy as np
import pandas as pd
import pytest
import scipy.io
from numpy.testing import assert_allclose, assert_array_equal

import identification.io as ident_io
from designer.cli import main
from designer.config import config_from_dict
from identification.errors import ConfigError, RecordingError
from identification.feedback import fit_two_stage
from identification.io import identify_recordings
from identification.recording import common_sample_time, load_recording, recording_from_arrays
from tests.identification.plants import closed_loop

DT = 0.01
#: The same arithmetic on the same float64 values (the file round-trips them exactly); only the
#: order of floating-point operations may differ.
SAME_RTOL = 1e-10


def _write_loop(path, *, n=3000, seed=0, with_r=True):
    r, u, y = closed_loop(seed=seed, n=n)
    cols = {"time": DT * np.arange(n), "u": u, "y": y}
    if with_r:
        cols["r"] = r
    pd.DataFrame(cols).to_csv(path, index=False, float_format="%.17g")
    return r, u, y


@pytest.mark.parametrize("fmt", ["csv", "parquet", "mat"])
def test_reference_is_read_in_the_same_pass_as_u_and_y(tmp_path, fmt):
    r, u, y = closed_loop(seed=1, n=200)
    t = DT * np.arange(r.size)
    path = tmp_path / f"loop.{fmt}"
    if fmt == "csv":
        pd.DataFrame({"time": t, "u": u, "y": y, "sp": r}).to_csv(path, index=False, float_format="%.17g")
    elif fmt == "parquet":
        pd.DataFrame({"time": t, "u": u, "y": y, "sp": r}).to_parquet(path)
    else:
        scipy.io.savemat(path, {"time": t, "u": u, "y": y, "sp": r})
    rec = load_recording(path, reference_col="sp")
    assert_array_equal(rec.reference, r)
    assert_array_equal(rec.u, u)
    assert_array_equal(rec.y, y)
    assert rec.columns["reference"] == "sp"
    assert load_recording(path).reference is None  # not asked for: not read


def test_missing_or_misnamed_reference_column_is_refused_naming_file_and_column(tmp_path):
    f = tmp_path / "tank.csv"
    _write_loop(f, n=100, with_r=False)
    with pytest.raises(RecordingError, match=r"recording 'tank\.csv': missing column 'sp'"):
        load_recording(f, reference_col="sp")
    with pytest.raises(RecordingError, match=r"'tank\.csv': reference column 'u' is also the input or"):
        load_recording(f, reference_col="u")
    g = tmp_path / "gap.csv"
    g.write_text("time,u,y,r\n" + "".join(f"{DT * k},{np.sin(k)},{k},{'' if k == 7 else 1}\n"
                                          for k in range(50)))
    with pytest.raises(RecordingError, match=r"'gap\.csv': column 'r' has 1 missing .* row 8"):
        load_recording(g, reference_col="r")


def test_a_recording_with_a_reference_is_refused_rather_than_resampled(tmp_path):
    r, u, y = closed_loop(seed=0, n=400)
    slow = recording_from_arrays(u[::2], y[::2], dt=2 * DT, name="slow")
    fast = recording_from_arrays(u, y, dt=DT, name="fast", reference=r)
    with pytest.raises(RecordingError, match=r"recording 'fast': the reference column .* cannot be used on a "
                                             r"recording resampled"):
        common_sample_time([slow, fast])
    # without the reference the same pair is resampled (reference: the existing behaviour)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = common_sample_time([slow, recording_from_arrays(u, y, dt=DT, name="fast")])
    assert out[1].dt == pytest.approx(2 * DT)


def test_identify_recordings_reads_each_file_once_and_two_stage_gets_the_reference(tmp_path, monkeypatch):
    est, val = tmp_path / "loop.csv", tmp_path / "loop_validation.csv"
    r, u, y = _write_loop(est, seed=0)
    _write_loop(val, seed=1, with_r=False)  # the validation file need not carry the reference
    reads = []

    def counting(path, **kw):
        reads.append(path)
        return load_recording(path, **kw)

    monkeypatch.setattr(ident_io, "load_recording", counting)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # closed loop: the causality check warns "partly leads"
        (m,) = identify_recordings([est], validation=[val], columns={"reference_col": "r"},
                                   orders=(2, 2, 1),
                                   options={"estimator": "two_stage", "operating_point": "none"})
    assert sorted(map(str, reads)) == sorted([str(est), str(val)])
    ref = fit_two_stage(u, y, na=2, nb=2, nk=1, dt=DT, reference=r)  # no file involved
    assert m.arx.estimator == "two_stage"
    assert_allclose(m.arx.a, ref.a, rtol=SAME_RTOL)
    assert_allclose(m.arx.b, ref.b, rtol=SAME_RTOL)
    assert m.closed_loop["evidence"]["reference_given"] is True
    assert m.recording.columns["reference"] == "r"


def test_two_stage_without_a_reference_column_names_the_config_key(tmp_path):
    f = tmp_path / "loop.csv"
    _write_loop(f, n=2000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ConfigError, match=r"'two_stage' needs a reference column .*columns\.reference"):
            identify_recordings([f], orders=(2, 2, 1), options={"estimator": "two_stage"})


def test_config_key_columns_reference():
    recs = {"recordings": [{"path": "a.csv"}]}
    assert config_from_dict(recs).get("columns.reference") is None
    assert config_from_dict({**recs, "columns": {"reference": "r"}}).get("columns.reference") == "r"
    with pytest.raises(ConfigError, match=r"columns\.reference.*a string"):
        config_from_dict({**recs, "columns": {"reference": 3}})


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_reference_col_reaches_the_two_stage_estimator(tmp_path, capsys):
    f = tmp_path / "loop.csv"
    _write_loop(f)
    code, _, err = _run(capsys, "identify", f, "--reference-col", "r", "--estimator", "two_stage",
                        "--na", 2, "--nb", 2, "--nk", 1, "--operating-point", "none", "--out", tmp_path / "o")
    assert code == 0, err
    m = json.loads((tmp_path / "o" / "models.json").read_text())["models"][0]
    assert m["estimator"]["method"] == "two_stage"
    assert m["closed_loop"]["evidence"]["reference_given"] is True
    assert m["source"]["columns"]["reference"] == "r"


def test_cli_missing_reference_column_exit_2_one_line_nothing_written(tmp_path, capsys):
    f = tmp_path / "plain.csv"
    _write_loop(f, n=500, with_r=False)
    out = tmp_path / "o"
    code, _, err = _run(capsys, "identify", f, "--reference-col", "setpoint", "--out", out)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "'plain.csv'" in lines[0] and "'setpoint'" in lines[0], err
    assert not out.exists()


def test_design_config_with_a_missing_reference_column_exit_2_one_line(tmp_path, capsys):
    f = tmp_path / "plain.csv"
    _write_loop(f, n=500, with_r=False)
    cfg = tmp_path / "plant.toml"
    cfg.write_text('[[recordings]]\npath = "plain.csv"\n\n[columns]\nreference = "setpoint"\n')
    out = tmp_path / "o"
    code, _, err = _run(capsys, "design", cfg, "--out", out, "--quiet", "--no-report")
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "'plain.csv'" in lines[0] and "'setpoint'" in lines[0], err
    assert not (out / "models.json").exists()

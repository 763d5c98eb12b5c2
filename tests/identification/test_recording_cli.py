"""Reading recordings, and every bad input through ``designer identify``: exit 2, one line."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest
import scipy.io
from numpy.testing import assert_allclose

from designer.cli import main
from identification.errors import RecordingError
from identification.recording import load_recording
from tests.conftest import DAISY_DATA, PLATFORM_DATA

GOOD = "time,u,y\n" + "".join(
    f"{0.1 * k:.1f},{np.sin(0.7 * k) + np.cos(2.3 * k):.6f},{0.2 * k:.4f}\n" for k in range(200)
)


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _with_u(row: int, value: str) -> bytes:
    lines = GOOD.splitlines()
    t, _, y = lines[row + 1].split(",")
    lines[row + 1] = f"{t},{value},{y}"
    return ("\n".join(lines) + "\n").encode()


BAD_FILES = {
    "empty.csv": (b"", "empty"),
    "header_only.csv": (b"time,u,y\n", "header only"),
    "missing_col.csv": (GOOD.replace("time,u,y", "time,u,z").encode(), "missing column 'y'"),
    "ragged.csv": (GOOD.replace("\n0.5,", "\n0.5,1.0,").encode(), "ragged"),
    "text.csv": (GOOD.replace("\n0.5,", "\n0.5,abc").encode(), "expected a number"),
    "nan.csv": (_with_u(5, "nan"), "non-finite"),
    "inf.csv": (_with_u(7, "inf"), "non-finite"),
    "empty_cell.csv": (_with_u(9, ""), "non-finite"),
    "not_increasing.csv": (GOOD.replace("\n0.5,", "\n0.3,").encode(), "not strictly increasing"),
    "jitter.csv": (GOOD.replace("\n0.5,", "\n0.53,").encode(), "not uniformly sampled (max jitter"),
    "constant_input.csv": (
        ("time,u,y\n" + "".join(f"{0.1 * k:.1f},1.0,{k}\n" for k in range(100))).encode(),
        "constant",
    ),
    "garbage.csv": (bytes(range(256)) * 4, "binary"),
    "short.csv": (
        ("time,u,y\n" + "".join(f"{k},{k % 2},{k}\n" for k in range(5))).encode(),
        "only 5 samples",
    ),
}


@pytest.mark.parametrize("fname", sorted(BAD_FILES))
def test_bad_recording_exit_2_one_line_nothing_written(tmp_path, capsys, fname):
    content, expected = BAD_FILES[fname]
    f = tmp_path / fname
    f.write_bytes(content)
    out = tmp_path / "out"
    code, _, err = _run(capsys, "identify", str(f), "--out", str(out), "--na", "1", "--nb", "1", "--nk", "0")
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert fname in lines[0] and expected in lines[0], lines[0]
    assert not out.exists()


def test_not_persistently_exciting_for_requested_order(tmp_path, capsys):
    k = np.arange(400)
    u = np.sin(0.3 * k)
    y = np.cumsum(u) * 0.1
    f = tmp_path / "sine.csv"
    pd.DataFrame({"time": 0.1 * k, "u": u, "y": y}).to_csv(f, index=False)
    code, _, err = _run(
        capsys, "identify", str(f), "--out", str(tmp_path / "o"), "--na", "2", "--nb", "4", "--nk", "0"
    )
    assert code == 2 and "persistently exciting" in err and len(err.strip().splitlines()) == 1


def test_too_few_samples_for_order(tmp_path, capsys):
    rng = np.random.default_rng(0)
    f = tmp_path / "few.csv"
    pd.DataFrame(
        {"time": np.arange(12.0), "u": rng.standard_normal(12), "y": rng.standard_normal(12)}
    ).to_csv(f, index=False)
    code, _, err = _run(
        capsys, "identify", str(f), "--out", str(tmp_path / "o"), "--na", "4", "--nb", "4", "--nk", "1"
    )
    assert code == 2 and "too few samples" in err


def test_failed_run_keeps_previous_good_artifact(tmp_path, capsys):
    out = tmp_path / "out"
    good = PLATFORM_DATA / "symmetric.csv"
    assert _run(capsys, "identify", str(good), "--out", str(out))[0] == 0
    before = (out / "models.json").read_bytes()
    bad = tmp_path / "bad.csv"
    bad.write_bytes(b"time,u,y\n")
    code, _, err = _run(capsys, "identify", str(good), str(bad), "--out", str(out))
    assert code == 2
    assert (out / "models.json").read_bytes() == before
    # no temp files left; the run marker of designer.rundir is the folder's only other file
    assert sorted(p.name for p in out.iterdir()) == [".designer-run.json", "models.json"]
    assert not [p for p in tmp_path.iterdir() if ".designer-" in p.name]  # no staging folder


def test_identify_writes_models_json_key_paths(tmp_path, capsys):
    out = tmp_path / "o"
    code, stdout, _ = _run(
        capsys,
        "identify",
        str(PLATFORM_DATA / "symmetric.csv"),
        "--out",
        str(out),
        "--validation",
        str(PLATFORM_DATA / "symmetric_validation.csv"),
        "--na",
        "3",
        "--nb",
        "2",
        "--nk",
        "0",
    )
    assert code == 0 and "symmetric" in stdout
    doc = json.loads((out / "models.json").read_text())
    m = doc["models"][0]
    assert doc["schema_version"] == 1
    assert m["name"] == "symmetric" and m["dt"] == pytest.approx(0.05)
    assert (m["arx"]["na"], m["arx"]["nb"], m["arx"]["nk"]) == (3, 2, 0)
    assert len(m["arx"]["a"]) == 3 and len(m["arx"]["b"]) == 2
    assert set(m["fit"]) >= {"simulation_percent", "prediction_percent"}
    assert np.array(m["continuous"]["A"]).shape == (3, 3)
    assert all(len(p) == 2 for p in m["continuous"]["poles"])  # [re, im] pairs
    assert len(m["continuous"]["damping"]) == 3
    assert m["validation"]["fit"]["simulation_percent"] > 90
    assert len(m["source"]["sha256"]) == 64


def test_column_options_and_dt(tmp_path, capsys):
    rng = np.random.default_rng(1)
    u = rng.standard_normal(500)
    y = np.convolve(u, [0.0, 0.5, 0.25])[:500]
    f = tmp_path / "cols.csv"
    pd.DataFrame({"volts": u, "deg": y}).to_csv(f, index=False)
    argv = ["identify", str(f), "--out", str(tmp_path / "o"), "--input-col", "volts", "--output-col", "deg"]
    code, _, err = _run(capsys, *argv)
    assert code == 2 and "no time column" in err and "--dt" in err
    code, _, _ = _run(capsys, *argv, "--dt", "0.01", "--na", "1", "--nb", "2", "--nk", "1")
    assert code == 0
    m = json.loads((tmp_path / "o" / "models.json").read_text())["models"][0]
    assert m["dt"] == 0.01
    assert_allclose(m["arx"]["b"], [0.5, 0.25], atol=1e-9)


def test_partial_orders_is_a_usage_error(tmp_path, capsys):
    code, _, err = _run(
        capsys, "identify", str(PLATFORM_DATA / "symmetric.csv"), "--out", str(tmp_path), "--na", "3"
    )
    assert code == 2 and "all three" in err


def test_mat_and_parquet_read_like_csv(tmp_path):
    d = scipy.io.loadmat(DAISY_DATA / "exchanger_dat.mat")["exchanger_dat"]
    rec = load_recording(DAISY_DATA / "exchanger_dat.mat")  # 3-column matrix: time, u, y
    assert rec.dt == pytest.approx(1.0) and rec.n_samples == 4000
    assert_allclose(rec.y, d[:, 2])
    pq = tmp_path / "ex.parquet"
    pd.DataFrame({"time": d[:, 0], "u": d[:, 1], "y": d[:, 2]}).to_parquet(pq)
    rec2 = load_recording(pq)
    assert_allclose(rec2.u, rec.u) and rec2.sha256 != rec.sha256
    shutil.copy(DAISY_DATA / "exchanger_dat.mat", tmp_path / "m.mat")
    rec3 = load_recording(
        tmp_path / "m.mat",
        time_col="exchanger_dat[0]",
        input_col="exchanger_dat[1]",
        output_col="exchanger_dat[2]",
    )
    assert_allclose(rec3.y, rec.y)


def test_garbage_mat_and_parquet(tmp_path):
    for suffix in (".mat", ".parquet"):
        f = tmp_path / f"junk{suffix}"
        f.write_bytes(b"\x00\x01garbage" * 10)
        with pytest.raises(RecordingError, match=f"junk{suffix}"):
            load_recording(f)


def test_heat_exchanger_cli_real_data(tmp_path, capsys):
    # Real DaISy data: the raw output sits at ~98; the default joint offset handles it.
    code, out, _ = _run(
        capsys,
        "identify",
        str(DAISY_DATA / "exchanger_dat.mat"),
        "--out",
        str(tmp_path),
        "--na-max",
        "6",
        "--nb-max",
        "6",
        "--nk-max",
        "3",
    )
    assert code in (0,)
    m = json.loads((tmp_path / "models.json").read_text())["models"][0]
    assert m["order_selection"]["criterion"] == "bic"
    assert m["fit"]["simulation_percent"] > 50

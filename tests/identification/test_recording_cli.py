"""Reading recordings, and every bad input through ``designer identify``: exit 2, one line."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest
import scipy.io
from numpy.testing import assert_allclose

from designer.cli import main
from identification.errors import ConfigError, RecordingError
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
    assert doc["schema_version"] == 2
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


# ---------------------------------------------------------------------------------------
# recordings read as meant (issue 11.3), bounded inputs and error lines that name the column
# ---------------------------------------------------------------------------------------
import os  # noqa: E402

import pyarrow as pa  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

N_ROWS = 200
K = np.arange(N_ROWS)
U = np.sin(0.7 * K) + np.cos(2.3 * K)
Y = 0.2 * K
T0 = pd.Timestamp("2024-01-01 08:00:00")


def _csv(tmp_path, name, header, rows):
    f = tmp_path / name
    f.write_text(header + "\n" + "\n".join(rows) + "\n")
    return f


@pytest.mark.parametrize(
    "time_values",
    [
        pd.Series(T0 + pd.to_timedelta(0.1 * K, unit="s")),  # timestamp[ns]
        pd.Series(T0 + pd.to_timedelta(0.1 * K, unit="s")).dt.tz_localize("Europe/Berlin"),
        pd.Series(pd.to_timedelta(0.1 * K, unit="s")),  # duration[ns]
    ],
    ids=["datetime", "datetime_tz", "timedelta"],
)
def test_parquet_datetime_and_timedelta_time_columns_are_seconds(tmp_path, time_values):
    # issue 11: read as nanoseconds (dt = 5e7 s in models.json); now 0.1 s
    f = tmp_path / "t.parquet"
    pd.DataFrame({"time": time_values, "u": U, "y": Y}).to_parquet(f)
    rec = load_recording(f)
    assert rec.dt == pytest.approx(0.1, rel=1e-12)
    assert rec.n_samples == N_ROWS


@pytest.mark.parametrize(
    ("stamp", "dt"),
    [(lambda i: (T0 + pd.Timedelta(seconds=0.5 * i)).isoformat(), 0.5),  # ISO 8601 date-times
     (lambda i: (T0 + pd.Timedelta(seconds=0.5 * i)).isoformat() + "+02:00", 0.5),
     (lambda i: str(pd.Timedelta(seconds=0.25 * i)), 0.25),  # pandas' '0 days 00:00:00.250000'
     (lambda i: f"00:{i // 60:02d}:{i % 60:02d}", 1.0)],  # hh:mm:ss durations
    ids=["iso", "iso_offset", "pandas_timedelta", "hms"],
)
def test_csv_iso_time_strings_are_seconds(tmp_path, stamp, dt):
    f = _csv(tmp_path, "iso.csv", "time,u,y", [f"{stamp(i)},{U[i]},{Y[i]}" for i in range(N_ROWS)])
    rec = load_recording(f)
    assert rec.dt == pytest.approx(dt, rel=1e-12)


def test_csv_unreadable_time_text_is_refused_naming_row(tmp_path):
    rows = [f"{(T0 + pd.Timedelta(seconds=i)).isoformat() if i != 5 else 'noon'},{U[i]},{Y[i]}"
            for i in range(N_ROWS)]
    f = _csv(tmp_path, "when.csv", "time,u,y", rows)
    with pytest.raises(RecordingError, match=r"when\.csv.*time column 'time' row 6.*'noon'"):
        load_recording(f)


def test_mat_column_lengths_are_checked(tmp_path):
    # issue 11: a 100-sample time beside 6000-sample u/y was accepted
    f = tmp_path / "short_time.mat"
    scipy.io.savemat(f, {"time": 0.1 * np.arange(100), "u": np.tile(U, 30), "y": np.tile(Y, 30)})
    with pytest.raises(RecordingError, match=r"short_time\.mat.*'time' has 100.*different lengths|"
                                             r"short_time\.mat.*different lengths.*'time' has 100"):
        load_recording(f)
    g = tmp_path / "uy.mat"
    scipy.io.savemat(g, {"u": U, "y": Y[:150]})
    with pytest.raises(RecordingError, match=r"'u' has 200, 'y' has 150"):
        load_recording(g, dt=0.1)


def test_bom_csv_keeps_its_time_column(tmp_path):
    f = tmp_path / "bom.csv"
    f.write_bytes(b"\xef\xbb\xbf" + GOOD.encode())
    rec = load_recording(f)
    assert rec.columns["time"] == "time" and rec.dt == pytest.approx(0.1)


def test_comment_lines_and_semicolon_separator_with_spaces(tmp_path):
    rows = [f" {0.1 * i:.1f} ; {U[i]} ; {Y[i]}" + ("\n# a note" if i == 50 else "") for i in range(N_ROWS)]
    f = _csv(tmp_path, "semi.csv", "# exported by a logger\ntime ; u ; y", rows)
    rec = load_recording(f)
    assert rec.n_samples == N_ROWS and rec.dt == pytest.approx(0.1)
    assert_allclose(rec.u, U)


BAD_READS = {
    "dup.csv": (("time,y,y", [f"{0.1 * i:.1f},{U[i]},{Y[i]}" for i in range(N_ROWS)]),
                r"duplicate column name 'y' \(columns 2 and 3\)"),
    "underscore.csv": (("time,u,y", [f"{0.1 * i:.1f},{'1_000' if i == 3 else U[i]},{Y[i]}"
                                      for i in range(N_ROWS)]),
                       r"column 'u' row 4: expected a number, got '1_000'"),
    "hex.csv": (("time,u,y", [f"{0.1 * i:.1f},{U[i]},{'0x10' if i == 8 else Y[i]}" for i in range(N_ROWS)]),
                r"column 'y' row 9: expected a number, got '0x10'"),
    "huge.csv": (("time,u,y", [f"{0.1 * i:.1f},{'1e300' if i == 3 else U[i]},{Y[i]}" for i in range(N_ROWS)]),
                 r"column 'u' holds values up to 1e\+300 \(first at row 4\)"),
    "tiny.csv": (("time,u,y", [f"{0.1 * i:.1f},{U[i]},{1e-120 * i}" for i in range(N_ROWS)]),
                 r"column 'y' varies by only"),
}


@pytest.mark.parametrize("fname", sorted(BAD_READS))
def test_data_not_read_as_meant_exit_2_naming_file_and_column(tmp_path, capsys, fname):
    (header, rows), pattern = BAD_READS[fname]
    f = _csv(tmp_path, fname, header, rows)
    code, _, err = _run(capsys, "identify", str(f), "--out", str(tmp_path / "o"), "--na", "1", "--nb", "1",
                        "--nk", "0")
    assert code == 2, err
    line = err.strip().splitlines()
    assert len(line) == 1 and fname in line[0], err
    import re

    assert re.search(pattern, line[0]), line[0]


@pytest.mark.parametrize(
    ("column", "expected"),
    [(pa.array(U > 0), "is boolean"),
     (pa.array([str(v).encode() for v in U], pa.binary()), "holds bytes"),
     (pa.array([str(v) for v in U]), "holds text")],
    ids=["bool", "bytes", "string"],
)
def test_parquet_non_numeric_columns_are_refused(tmp_path, column, expected):
    f = tmp_path / "typed.parquet"
    pq.write_table(pa.table({"time": 0.1 * K, "u": column, "y": Y}), f)
    with pytest.raises(RecordingError, match=rf"typed\.parquet.*column 'u' {expected}.*expected a numeric"):
        load_recording(f)


def test_parquet_reads_only_the_used_columns(tmp_path):
    # an unused text column does not matter; integer columns are numbers
    f = tmp_path / "extra.parquet"
    pq.write_table(pa.table({"time": 0.1 * K, "u": (100 * U).astype(np.int64), "y": Y,
                             "note": ["x"] * N_ROWS}), f)
    rec = load_recording(f)
    assert_allclose(rec.u, (100 * U).astype(np.int64))


def test_directory_fifo_device_refused_at_once_with_what_it_is(tmp_path, capsys):
    d = tmp_path / "adir.csv"
    d.mkdir()
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    for path, kind in ((d, "a directory"), (fifo, "a FIFO"), ("/dev/zero", "a device")):
        code, _, err = _run(capsys, "identify", str(path), "--out", str(tmp_path / "o"))
        assert code == 2 and kind in err and "expected a regular file" in err, err


def test_recording_size_is_bounded(tmp_path, monkeypatch):
    import identification.recording as recording

    f = tmp_path / "big.csv"
    f.write_text(GOOD)
    monkeypatch.setattr(recording, "MAX_RECORDING_BYTES", 100)
    with pytest.raises(RecordingError, match=r"big\.csv.*larger than the 100-byte limit"):
        load_recording(f)


def test_order_grid_too_large_exit_2_names_key_and_estimate(tmp_path, capsys):
    # issue 11: identification.na_max = 200 ran for more than 5 minutes. The CLI refuses the
    # option itself; the library refuses the grid with its cost estimate (API users, configs).
    from identification.order import check_grid

    code, _, err = _run(capsys, "identify", str(PLATFORM_DATA / "symmetric.csv"), "--out", str(tmp_path),
                        "--na-max", "200")
    assert code == 2
    assert "--na-max" in err and "200" in err
    assert not (tmp_path / "models.json").exists()
    with pytest.raises(ConfigError, match=r"identification\.na_max = 200.*floating-point operations"):
        check_grid(6000, na_max=200, nb_max=10, nk_max=3)


def test_identification_errors_name_the_file_and_column(tmp_path, capsys):
    # a sine input cannot support nb = 4: the line names the file and the input column
    k = np.arange(400)
    f = tmp_path / "sine.csv"
    pd.DataFrame({"time": 0.1 * k, "volts": np.sin(0.3 * k), "deg": np.cumsum(np.sin(0.3 * k)) * 0.1}).to_csv(
        f, index=False)
    code, _, err = _run(capsys, "identify", str(f), "--out", str(tmp_path / "o"), "--input-col", "volts",
                        "--output-col", "deg", "--na", "2", "--nb", "4", "--nk", "0")
    assert code == 2
    assert "recording 'sine.csv'" in err and "'volts'" in err and "persistently exciting" in err


def test_identify_several_recordings_writes_common_order_and_model_checks(tmp_path, capsys):
    out = tmp_path / "o"
    paths = [str(PLATFORM_DATA / f"{n}.csv") for n in ("no_payload", "symmetric", "asymmetric")]
    code, stdout, err = _run(capsys, "identify", *paths, "--out", str(out), "--na-max", "5", "--nb-max", "4",
                             "--nk-max", "2")
    assert code == 0, err
    doc = json.loads((out / "models.json").read_text())  # validated against the schema on write
    assert doc["order_selection"]["selected"] == {"na": 3, "nb": 2, "nk": 0}
    assert len(doc["order_selection"]["candidates"]) > 1
    for m in doc["models"]:
        assert (m["arx"]["na"], m["arx"]["nb"], m["arx"]["nk"]) == (3, 2, 0)
        assert m["delay_samples"] == 0 and m["dead_time_s"] == 0 and m["feedthrough"] is True
        assert m["delay_free"]["method"] == "zoh_inverse"
        assert set(m["ranges"]) == {"u_min", "u_max", "y_min", "y_max"}
        assert m["noise_std"] > 0
        assert {"u0", "y0", "rule"} <= set(m["operating_point"])
        for key in ("mag_db_lo", "mag_db_hi", "phase_deg_lo", "phase_deg_hi"):
            assert len(m["bode"][key]) == len(m["bode"]["w"])
        assert len(m["spectral"]["coherence"]) == len(m["spectral"]["w"])


@pytest.mark.parametrize("flags, roles", [(("--input-col", "y"), ("input", "output")),
                                          (("--output-col", "time"), ("time", "output"))])
def test_one_column_in_two_roles_exit_2_one_line(tmp_path, capsys, flags, roles):
    # reference: issue 18, `[columns] input = "y"` was exit 3 (pyarrow: 'Field "y" exists 2 times')
    f = tmp_path / "rec.csv"
    f.write_text(GOOD)
    out = tmp_path / "out"
    code, _, err = _run(capsys, "identify", str(f), "--out", str(out), *flags)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert "rec.csv" in lines[0] and f"the {roles[0]} and {roles[1]} columns are both" in lines[0]
    assert not out.exists()


def test_time_order_error_prints_plain_numbers(tmp_path):
    f = tmp_path / "rec.csv"
    f.write_text(GOOD.replace("\n0.5,", "\n0.3,"))
    with pytest.raises(RecordingError) as exc:
        load_recording(f)
    assert "0.3 after 0.4" in str(exc.value) and "np.float64" not in str(exc.value)

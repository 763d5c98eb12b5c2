"""identification.files: only regular files of bounded size are read; nothing blocks."""

import os

import pytest

from identification.errors import ConfigError, RecordingError
from identification.files import check_regular_file, read_bytes_bounded, read_text_bounded


def test_regular_file_is_read(tmp_path):
    p = tmp_path / "a.toml"
    p.write_bytes("\ufeffname = 'x'\n".encode())
    assert read_text_bounded(p, label="config 'a.toml'") == "name = 'x'\n"  # BOM dropped


def test_fifo_is_refused_without_blocking(tmp_path):
    p = tmp_path / "pipe"
    os.mkfifo(p)
    with pytest.raises(ConfigError, match="FIFO"):
        read_bytes_bounded(p, label="config 'pipe'")


def test_device_directory_dangling_link_and_missing(tmp_path):
    with pytest.raises(ConfigError, match="device"):
        check_regular_file("/dev/zero", label="plant '/dev/zero'")
    with pytest.raises(ConfigError, match="directory"):
        check_regular_file(tmp_path, label="config")
    link = tmp_path / "gone"
    link.symlink_to(tmp_path / "nowhere")
    with pytest.raises(ConfigError, match="dangling"):
        check_regular_file(link, label="config")
    with pytest.raises(RecordingError, match="not found"):
        check_regular_file(tmp_path / "none.csv", label="recording", error=RecordingError)


def test_size_limit(tmp_path):
    p = tmp_path / "big.json"
    p.write_bytes(b"x" * 1001)
    with pytest.raises(ConfigError, match="1,001 bytes"):
        read_bytes_bounded(p, label="gains", max_bytes=1000)


def test_not_utf8(tmp_path):
    p = tmp_path / "bin.toml"
    p.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ConfigError, match="not UTF-8"):
        read_text_bounded(p, label="config")

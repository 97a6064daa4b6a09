"""An output place that passes the permission bits but cannot be written (a read-only mount, a
root user) is refused before any work, with one line (io/atomic.py)."""

from __future__ import annotations

import errno
import tempfile
from pathlib import Path

import pytest

from crossover_twin.errors import OutputError
from crossover_twin.io.atomic import check_output_dir, check_output_file


def _read_only(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*a: object, **k: object) -> tuple[int, str]:
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(tempfile, "mkstemp", refuse)


def test_read_only_mount_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _read_only(monkeypatch)
    with pytest.raises(OutputError, match="--out cannot write .*Read-only file system") as e:
        check_output_dir(tmp_path / "bag", "--out", new=True)
    assert "\n" not in str(e.value)
    with pytest.raises(OutputError, match="--report cannot write .*Read-only file system"):
        check_output_dir(tmp_path, "--report")
    with pytest.raises(OutputError, match="--json cannot write .*Read-only file system"):
        check_output_file(tmp_path / "p.json", "--json")


def test_a_writable_place_passes_and_keeps_no_probe(tmp_path: Path) -> None:
    assert check_output_dir(tmp_path / "new" / "bag", "--out", new=True) == tmp_path / "new" / "bag"
    check_output_dir(tmp_path, "--report")
    assert list(tmp_path.iterdir()) == []

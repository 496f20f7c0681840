"""``pyjam show``: a packing drawn to scale."""

import re

import pytest

from pyjam.cli import main

from cli_helpers import PNG_MAGIC, run_main  # noqa: E402  (tests/ is on sys.path)


def test_show_writes_png(disk_file, tmp_path, capsys):
    path = disk_file
    png = tmp_path / "out.png"
    assert main(["show", str(path), "-o", str(png), "--contacts", "--index", "1", "--dpi", "40"]) == 0
    assert f"wrote {png}" in capsys.readouterr().out
    data = png.read_bytes()
    assert data[:8] == PNG_MAGIC
    assert len(data) > 1000


def test_show_reports_the_file_it_wrote(disk_file, tmp_path):
    """`-o noext` printed "wrote noext" and wrote noext.png (matplotlib adds the suffix)."""
    rc, out, err = run_main(["show", str(disk_file), "-o", str(tmp_path / "noext"), "--dpi", "20"])
    assert rc == 0, err
    assert out.strip() == f"wrote {tmp_path / 'noext.png'}"
    assert (tmp_path / "noext.png").read_bytes()[:8] == PNG_MAGIC and not (tmp_path / "noext").exists()
    rc, out, err = run_main(["show", str(disk_file), "-o", str(tmp_path / "p.svg"), "--dpi", "20"])
    assert rc == 0 and out.strip() == f"wrote {tmp_path / 'p.svg'}" and b"<svg" in (tmp_path / "p.svg").read_bytes()


def test_show_refuses_a_directory_and_an_absurd_dpi(disk_file, tmp_path):
    (tmp_path / "adir").mkdir()
    rc, out, err = run_main(["show", str(disk_file), "-o", str(tmp_path / "adir")])
    assert rc == 2 and "is a directory" in err and sorted(p.name for p in tmp_path.iterdir()) == ["adir"]
    rc, out, err = run_main(["show", str(disk_file), "-o", str(tmp_path / "big.png"), "--dpi", "100000"])
    assert rc == 2 and "--dpi must be between 1 and 1000" in err and "MemoryError" not in err      # was a traceback
    assert not (tmp_path / "big.png").exists()


def test_show_index_has_help(capsys):
    with pytest.raises(SystemExit):
        main(["show", "--help"])
    assert re.search(r"--index INDEX\s+which packing of the file to draw", capsys.readouterr().out)

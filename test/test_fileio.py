"""write_text_atomic: the whole new text or the old file, and nothing of ours left behind."""
import pytest

from biped_planner.fileio import write_text_atomic


def test_replaces_the_file_whole_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "sub" / "summary.json"
    assert write_text_atomic(path, "first") == path
    write_text_atomic(path, "second, longer")
    assert path.read_text() == "second, longer"
    assert sorted(p.name for p in path.parent.iterdir()) == ["summary.json"]


def test_a_failed_write_keeps_the_old_file(tmp_path):
    path = tmp_path / "report.md"
    write_text_atomic(path, "old")
    with pytest.raises(UnicodeEncodeError):
        write_text_atomic(path, "new \udcff")                 # a lone surrogate: not UTF-8
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.md"]

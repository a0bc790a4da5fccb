"""Lint as a test (as ros2/examples run flake8 and pep257): ruff, pinned, with ruff.toml, over
the whole repository, zero findings; and the API modules that must have docstrings (ruff's D1
rules) are exactly the ones docs/architecture.md lists."""
import re
import subprocess
import sys
from pathlib import Path

import tomllib

REPO = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    ruff = Path(sys.prefix) / "bin" / "ruff"
    r = subprocess.run([str(ruff), "check", "--no-cache", "."], cwd=REPO, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr


def test_docstring_rules_cover_the_api_modules_of_the_architecture_page():
    config = tomllib.loads((REPO / "ruff.toml").read_text())
    keys = [k for k, codes in config["lint"]["per-file-ignores"].items() if codes == ["D1"]]
    assert len(keys) == 1 and keys[0].startswith("!{") and keys[0].endswith("}"), keys
    in_ruff = set(keys[0][2:-1].split(","))
    page = (REPO / "docs" / "architecture.md").read_text()
    section = page.split("## API modules", 1)[1].split("\n## ", 1)[0]
    in_docs = set(re.findall(r"^- `([^`]+)`$", section, flags=re.M))
    assert in_ruff == in_docs
    for pattern in in_docs:                              # each names real files
        assert list(REPO.glob(pattern)), pattern

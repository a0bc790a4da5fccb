"""The folder picture of docs/architecture.md holds: import-linter's contracts (.importlinter:
layers top-down, no rclpy in the cores, no import circles) and, independently of that tool,
every module of biped_controller.bags imports without rclpy."""
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import biped_controller.bags

REPO = Path(__file__).resolve().parents[1]


def test_import_contracts_are_kept():
    lint_imports = Path(sys.prefix) / "bin" / "lint-imports"
    r = subprocess.run([str(lint_imports), "--no-cache", str(REPO / ".importlinter")],
                       cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "3 kept, 0 broken" in r.stdout, r.stdout


def test_bags_import_without_rclpy():
    modules = sorted(f"biped_controller.bags.{m.name}"
                     for m in pkgutil.iter_modules(biped_controller.bags.__path__))
    assert {"biped_controller.bags.files", "biped_controller.bags.writer",
            "biped_controller.bags.recover", "biped_controller.bags.replay"} <= set(modules)
    code = ("import importlib, sys\n"
            f"for name in {modules!r}:\n"
            "    importlib.import_module(name)\n"
            "loaded = sorted(m for m in sys.modules if m == 'rclpy' or m.startswith('rclpy.'))\n"
            "print(loaded)\n"
            "sys.exit(1 if loaded else 0)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert r.returncode == 0, f"rclpy imported by biped_controller.bags: {r.stdout}{r.stderr}"

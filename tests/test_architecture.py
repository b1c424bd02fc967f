"""The shape of the code: imports go one direction through the layers of docs/architecture.md."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_imports_go_one_direction():
    proc = subprocess.run([sys.executable, str(ROOT / "docs/figures/architecture.py"), "--check"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "0 problems" in proc.stdout

"""A test that crashes the process must be named in the output (conftest's faulthandler).

pycolmap replaces the fatal-signal handlers when it is imported (glog's), and glog writes into the
crashing test's captured stderr, which is lost: the run ended with only make's "Segmentation fault".
"""

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("pycolmap")

CONFTEST = Path(__file__).with_name("conftest.py")


def test_a_crash_after_pycolmap_prints_the_test_and_its_stack(tmp_path):
    (tmp_path / "conftest.py").write_text(CONFTEST.read_text())
    (tmp_path / "pytest.ini").write_text("[pytest]\n")
    (tmp_path / "test_crashes.py").write_text(
        "import ctypes\n\n\ndef test_reads_address_zero():\n"
        "    import pycolmap  # noqa: F401\n"
        "    ctypes.string_at(0)\n")
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test_crashes.py"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300)
    out = run.stdout + run.stderr
    assert run.returncode != 0
    assert "Fatal Python error: Segmentation fault" in out, out[-2000:]
    assert "test_crashes.py\", line 6 in test_reads_address_zero" in out, out[-2000:]

"""Shared fixtures: deterministic random cameras and an orbit of cameras around a target."""

from __future__ import annotations

import faulthandler
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from satsplat_addon.cameras import Camera, look_at_rotation

REPO = Path(__file__).resolve().parents[1]


@pytest.hookimpl(trylast=True)
def pytest_configure(config):
    """A crash must name its test. Importing pycolmap installs glog's fatal-signal handler in place
    of pytest's faulthandler, and glog writes to the test's captured stderr, which a crash throws
    away: the run ends with a bare "Segmentation fault". So import it now (as a test would) and
    hand the fatal signals back to faulthandler, writing every thread's stack to the terminal."""
    try:
        import pycolmap  # noqa: F401
    except ImportError:
        return
    faulthandler.disable()  # enable() alone keeps the old handlers when it is on already
    faulthandler.enable(file=os.dup(sys.stderr.fileno()), all_threads=True)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Under ``make test-reference`` (SATSPLAT_REQUIRE_REFERENCE=1) a reference test that skips fails:
    the references are installed there, so a skip means the check did not run."""
    outcome = yield
    report = outcome.get_result()
    if report.skipped and os.environ.get("SATSPLAT_REQUIRE_REFERENCE") and item.get_closest_marker("reference"):
        report.outcome = "failed"
        report.longrepr = f"reference test skipped under make test-reference: {report.longrepr}"


def orbit_cameras(n=12, radius=6.0, target=(0.0, 0.0, 0.0), width=320, height=240, f=300.0,
                  elevation_amp=0.3, seed=0, cx=None, cy=None) -> list[Camera]:
    """Cameras on a wavy circle around ``target``, all looking at it (an inspection orbit)."""
    rng = np.random.default_rng(seed)
    target = np.asarray(target, float)
    cams = []
    for i in range(n):
        a = 2 * np.pi * i / n
        el = elevation_amp * np.sin(3 * a)
        C = target + radius * np.array([np.cos(a) * np.cos(el), np.sin(a) * np.cos(el), np.sin(el)])
        C = C + rng.normal(scale=0.01, size=3)
        R = look_at_rotation(C, target, up_reference=[0, 0, 1])
        cams.append(Camera(f, f * 1.01, width / 2 if cx is None else cx, height / 2 if cy is None else cy,
                           width, height, R, -R @ C, f"frame_{i:05d}.png"))
    return cams


@pytest.fixture
def orbit():
    return orbit_cameras()


@pytest.fixture
def addon():
    """The extension registered in a factory-empty Blender session (bpy wheel); unregistered afterwards."""
    bpy = pytest.importorskip("bpy")
    import satsplat_addon

    bpy.ops.wm.read_factory_settings(use_empty=True)
    satsplat_addon.register()
    yield bpy
    satsplat_addon.unregister()

"""*Install torch*: ``<Blender's python> -m pip install --target <add-on folder> torch==2.13.0``.

Modal in the UI (pip runs in a subprocess; the status bar shows its last line; Esc stops it),
blocking in background mode. pip downloads (the manifest's ``network`` permission), so the
button refuses while Blender's online access is off (``bpy.app.online_access``), saying how to
allow it; a ``--no-index`` install from a local folder needs no network. On success the folder goes on sys.path, so the render operators
are enabled without a restart. ``requirement``, ``target`` and ``pip_args`` are hidden
properties for offline mirrors and tests (e.g. ``--no-index --find-links DIR``).
"""

from __future__ import annotations

import shlex
import subprocess
import threading
from collections import deque
from pathlib import Path

import bpy
from bpy.props import StringProperty

from .. import torch_env
from ..errors import SatSplatError
from .jobs import Job, JobOperator
from .prefs import add_torch_path, install_dir, preferences


def _pip_steps(proc: subprocess.Popen, lines: deque):
    """(0, last pip line) while pip runs, then (1, None); a failure raises with pip's last lines."""
    while True:
        try:
            proc.wait(timeout=0.05)
            break
        except subprocess.TimeoutExpired:
            yield 0, (lines[-1] if lines else "pip starting")
    if proc.returncode != 0:
        raise SatSplatError(f"pip failed (exit {proc.returncode}): " + " | ".join(list(lines)[-4:]))
    yield 1, None


class SATSPLAT_OT_install_torch(JobOperator, bpy.types.Operator):
    """Install PyTorch for the renderer into the add-on's own folder with pip (hundreds of MB; Esc stops)"""

    bl_idname = "satsplat.install_torch"
    bl_label = "Install torch"
    bl_options = {"REGISTER", "INTERNAL"}

    requirement: StringProperty(default=torch_env.TORCH_REQUIREMENT, options={"HIDDEN"})
    target: StringProperty(default="", options={"HIDDEN"}, description="Install folder (empty: the add-on's)")
    pip_args: StringProperty(default="", options={"HIDDEN"}, description="Extra pip arguments")

    _proc = None

    def start(self, context) -> Job:
        extra = tuple(shlex.split(self.pip_args))
        if torch_env.downloads(extra) and not bpy.app.online_access:
            raise SatSplatError(torch_env.offline_message(f"Installing {self.requirement}"))
        self._target = Path(self.target) if self.target else install_dir(create=True)
        self._target.mkdir(parents=True, exist_ok=True)
        cmd = torch_env.pip_install_command(self._target, self.requirement, preferences(context).torch_cpu_only,
                                            extra=extra)
        self._lines: deque = deque(maxlen=50)
        try:
            self._proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        except OSError as e:
            raise SatSplatError(f"cannot run pip ({cmd[0]}): {e.strerror}") from None
        threading.Thread(target=self._read, args=(self._proc, self._lines), daemon=True).start()
        print("SatSplat:", " ".join(cmd))
        return Job(_pip_steps(self._proc, self._lines), 1, f"install {self.requirement}")

    @staticmethod
    def _read(proc, lines) -> None:
        for line in proc.stdout:
            if line.strip():
                lines.append(line.strip())

    def step_done(self, context, item) -> None:
        if context.workspace is not None and not bpy.app.background:
            context.workspace.status_text_set(f"SatSplat pip: {item[:160]} (Esc to stop)")

    def abort(self, context) -> None:
        if self._proc is not None and self._proc.poll() is None:
            self._proc.terminate()
            self._proc.wait(timeout=10)

    def finish(self, context, job: Job) -> set:
        add_torch_path(self._target)
        ok = torch_env.torch_available() or not self.requirement.startswith("torch")
        self.report({"INFO"} if ok else {"WARNING"},
                    f"installed {self.requirement} into {self._target}" + ("" if ok else ", but torch is still not importable"))
        return {"FINISHED"}


CLASSES = (SATSPLAT_OT_install_torch,)

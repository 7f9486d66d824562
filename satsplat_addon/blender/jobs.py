"""Long operators: modal with a timer in the UI (one unit of work per tick, Esc cancels),
blocking in ``execute()`` (background mode, where modal operators do not run).

An operator mixing in :class:`JobOperator` implements ``start(context) -> Job`` and may
override ``step_done(context, item)`` (e.g. load the image just rendered), ``abort(context)``
and ``finish(context, job) -> set``. The work itself is a core generator (e.g.
``pipeline.stepwise.render_steps``); what a cancelled job finished stays on disk and is reused.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import bpy

from ..errors import SatSplatError


@dataclass
class Job:
    """``steps`` yields ``(done, item)`` per unit of work (``item`` None: nothing to show);
    ``total`` units; ``label`` for the status bar."""

    steps: Iterator
    total: int
    label: str
    done: int = 0
    items: list = field(default_factory=list)


class JobOperator:
    _job: Job | None = None
    _timer = None
    running = False  # class-wide: a modal run of this operator is under way (its poll says so)

    def step_done(self, context, item) -> None:
        """Called after each unit of work with what the step yielded."""

    def abort(self, context) -> None:
        """Called when the user cancels (Esc) or Blender ends the modal run."""

    def finish(self, context, job: Job) -> set:
        self.report({"INFO"}, f"{job.label}: {job.done} of {job.total} done")
        return {"FINISHED"}

    def _advance(self, context) -> bool:
        """One unit of work; False when there is none left."""
        job = self._job
        try:
            done, item = next(job.steps)
        except StopIteration:
            return False
        job.done = done
        if item is not None:
            job.items.append(item)
            self.step_done(context, item)
        context.window_manager.progress_update(job.done)
        return True

    def execute(self, context):
        wm = context.window_manager
        try:
            self._job = self.start(context)
            wm.progress_begin(0, max(self._job.total, 1))
            try:
                while self._advance(context):
                    pass
            finally:
                wm.progress_end()
            return self.finish(context, self._job)
        except SatSplatError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        try:
            self._job = self.start(context)
        except SatSplatError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        wm = context.window_manager
        wm.progress_begin(0, max(self._job.total, 1))
        type(self).running = True
        self._timer = wm.event_timer_add(0.01, window=context.window)
        wm.modal_handler_add(self)
        self._status(context)
        return {"RUNNING_MODAL"}

    def _status(self, context, text: str | None = None) -> None:
        job = self._job
        if context.workspace is not None:
            context.workspace.status_text_set(
                text if text is not None else f"SatSplat {job.label}: {job.done}/{job.total} (Esc to cancel)")

    def _stop(self, context) -> None:
        type(self).running = False
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)

    def modal(self, context, event):
        if event.type == "ESC":
            self.abort(context)
            self._stop(context)
            job = self._job
            self.report({"WARNING"}, f"{job.label} cancelled after {job.done} of {job.total}; "
                                     "finished work is kept and reused")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            more = self._advance(context)
        except SatSplatError as e:
            self._stop(context)
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        if more:
            self._status(context)
            return {"RUNNING_MODAL"}
        self._stop(context)
        try:
            return self.finish(context, self._job)
        except SatSplatError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}

    def cancel(self, context):
        self.abort(context)
        self._stop(context)

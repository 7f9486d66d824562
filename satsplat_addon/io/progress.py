"""Progress reporting: tqdm in the terminal, or a callback (Blender's window-manager progress).

Long jobs take ``progress: ProgressCallback | None``; the callback receives ``(done, total)``
and may return ``False`` to ask the job to stop (Esc in Blender).
"""

from __future__ import annotations

import sys
from typing import Callable, Iterable, Iterator, TypeVar

from ..errors import SatSplatError

T = TypeVar("T")
ProgressCallback = Callable[[int, int], "bool | None"]


class Cancelled(SatSplatError):
    """The user asked a long job to stop; what was finished is kept (the job resumes)."""


def track(items: Iterable[T], total: int | None = None, desc: str = "", callback: ProgressCallback | None = None,
          disable: bool | None = None) -> Iterator[T]:
    """Iterate ``items`` while reporting progress through ``callback`` or a tqdm bar on stderr."""
    if total is None:
        try:
            total = len(items)  # type: ignore[arg-type]
        except TypeError:
            total = 0
    if callback is not None:
        for i, item in enumerate(items):
            yield item
            if callback(i + 1, total) is False:
                raise Cancelled(f"{desc or 'job'} cancelled after {i + 1} of {total}")
        return
    from tqdm import tqdm

    if disable is None:
        disable = not sys.stderr.isatty()
    yield from tqdm(items, total=total or None, desc=desc, disable=disable, dynamic_ncols=True, leave=False)


def log_lines(desc: str) -> ProgressCallback | None:
    """Without a terminal (a log file, nohup), where tqdm stays quiet: a callback printing a line
    ``desc: done/total`` about every 2 %; None on a terminal. The lines go to stdout, beside the
    command's results: stderr holds only the one line of an error."""
    if sys.stderr.isatty():
        return None
    state = {"next": 0}

    def report(done: int, total: int) -> None:
        if done >= state["next"] or done == total:
            print(f"{desc}: {done}/{total}", flush=True)
            state["next"] = done + max(1, total // 50)

    return report


def cli_progress(desc: str) -> ProgressCallback:
    """A ``(done, total)`` callback for a command: :func:`log_lines` without a terminal, a tqdm bar
    on stderr on one (closed when ``done`` reaches ``total``)."""
    lines = log_lines(desc)
    if lines is not None:
        return lines
    from tqdm import tqdm

    state: dict = {}

    def report(done: int, total: int) -> None:
        bar = state.get("bar")
        if bar is None:
            bar = state["bar"] = tqdm(total=total, desc=desc, dynamic_ncols=True, leave=False)
        bar.total = total
        bar.n = done
        bar.refresh()
        if done >= total:
            bar.close()
            state.pop("bar")

    return report

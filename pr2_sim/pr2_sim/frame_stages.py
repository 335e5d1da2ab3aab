"""The camera's frames in two stages on two threads: one draws frame n + 1 (the renderer,
``Simulator.draw``) while the other builds and sends frame n (back-projection, haze,
messages: ``Simulator.frame`` and what follows it).

The renderer releases the GIL and spreads its rasterisation over the cores, but not all of
a pass keeps them busy, and one thread builds a frame's cloud. Made one after the other,
moving frames of test scene 1 kept 1.5 of the project's two cores busy (2-core Xeon, 7.9
frames/s); in two stages 1.8 (8.8 frames/s), in one sitting of ``bench/bench_sim.py``.

One frame at most waits between the stages, so the drawing stage runs no more than a
frame ahead: a slow build holds the next draw back instead of piling up frames.
"""
from __future__ import annotations

import queue
import threading
from typing import Any, Callable

# How often (s) a waiting stage looks at the stop event.
POLL_S = 0.1


class FrameStages:
    """Runs ``draw()`` over and over on one thread and hands each result that is not None
    to ``build(item)`` on another, until ``stop`` is set; every item drawn is built, the
    last one after ``stop`` too. Each callable handles its own errors: one that raises ends
    its thread."""

    def __init__(self, draw: Callable[[], Any], build: Callable[[Any], None],
                 stop: threading.Event, name: str = "camera"):
        self.draw, self.build, self.stop = draw, build, stop
        self._slot: queue.Queue = queue.Queue(maxsize=1)
        self._drawer = threading.Thread(target=self._drawing, name=f"{name}-draw", daemon=True)
        self._builder = threading.Thread(target=self._building, name=f"{name}-build", daemon=True)

    def start(self) -> "FrameStages":
        self._drawer.start()
        self._builder.start()
        return self

    def join(self, timeout: float | None = None) -> None:
        for thread in (self._drawer, self._builder):
            if thread.is_alive():
                thread.join(timeout)

    def is_alive(self) -> bool:
        return self._drawer.is_alive() or self._builder.is_alive()

    def _drawing(self) -> None:
        while not self.stop.is_set():
            item = self.draw()
            while item is not None:
                try:
                    self._slot.put(item, timeout=POLL_S)
                    item = None
                except queue.Full:  # the last frame is still being built
                    if not self._builder.is_alive():
                        return

    def _building(self) -> None:
        while not (self.stop.is_set() and self._slot.empty() and not self._drawer.is_alive()):
            try:
                item = self._slot.get(timeout=POLL_S)
            except queue.Empty:
                continue
            self.build(item)

"""The simulator camera's two stages (pr2_sim.frame_stages): every frame drawn is built, in
order, and the drawing stage runs at most one frame ahead of the building one."""
import threading
import time

import pytest

from pr2_sim.frame_stages import FrameStages

FRAMES = 12


def test_every_frame_drawn_is_built_in_order_the_last_after_stop():
    stop, built, ahead = threading.Event(), [], []
    drawn = iter(range(1, FRAMES + 1))

    def draw():
        number = next(drawn)
        # Before frame k is drawn, frame k - 1 went into the one slot, so frame k - 2 was
        # taken by the builder: at most frames k - 2 and k - 1 are not built yet.
        ahead.append(number - 1 - len(built))
        if number == FRAMES:
            stop.set()
        return number

    def build(number):
        time.sleep(0.01)  # slower than drawing: the drawer has to wait
        built.append(number)

    stages = FrameStages(draw, build, stop, name="test").start()
    stages.join(timeout=10)
    assert not stages.is_alive()
    assert built == list(range(1, FRAMES + 1))
    assert max(ahead) <= 2


def test_a_draw_that_gives_nothing_is_skipped():
    stop, built = threading.Event(), []
    drawn = iter(range(1, FRAMES + 1))

    def draw():
        number = next(drawn)
        if number == FRAMES:
            stop.set()
        return number if number % 3 else None

    stages = FrameStages(draw, built.append, stop, name="test").start()
    stages.join(timeout=10)
    assert built == [n for n in range(1, FRAMES + 1) if n % 3]


@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
def test_a_builder_that_fails_does_not_leave_the_drawer_waiting():
    stop = threading.Event()

    def build(number):
        raise RuntimeError("no publisher")

    stages = FrameStages(lambda: 1, build, stop, name="test").start()
    deadline = time.monotonic() + 10
    while stages.is_alive() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not stages.is_alive()

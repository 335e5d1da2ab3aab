"""The nodes' allocator setting (ros/process.py keep_freed_memory): freed cloud-sized
blocks are reused, so a frame's large temporaries do not page-fault afresh every time.
Page faults are counted (deterministic), not timed."""
import subprocess
import sys

# Cloud-sized temporaries of varying sizes, freed in a different order than allocated,
# as one frame of the filter makes them; prints page faults per frame.
FRAMES = """
import resource, sys
import numpy as np
if sys.argv[1] == "reuse":
    from pr2_perception.ros.process import configure_process
    applied = configure_process({"RMW_IMPLEMENTATION": "none", "OMP_NUM_THREADS": "1"})
    assert any(a.startswith("malloc:") for a in applied), applied
frames = 40
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(frames):
    cloud = np.ones(9 << 20, np.uint8)
    grid = np.ones(4 << 20, np.uint8)
    del cloud
    lookup = np.ones(12 << 20, np.uint8)
    del grid, lookup
print((resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / frames)
"""
PAGES_PER_FRAME = (9 + 4 + 12) * 256  # 4 KiB pages touched per frame


def faults_per_frame(mode: str) -> float:
    out = subprocess.run([sys.executable, "-c", FRAMES, mode], capture_output=True, text=True,
                         timeout=60, check=True)
    return float(out.stdout.split()[-1])


def test_freed_cloud_sized_blocks_are_reused_without_page_faults():
    default, reused = faults_per_frame("default"), faults_per_frame("reuse")
    assert reused < PAGES_PER_FRAME / 20, reused
    # glibc's own behaviour, for reference: a fifth to a quarter of the pages fault again
    # every frame (1270-1770 of 6400 measured), tens of times what the setting leaves.
    assert default > 10 * reused, (default, reused)


# A started node's heap, settled (ros/process.py settle_heap), then garbage made later.
SETTLE = """
import gc, weakref
import numpy, scipy.spatial, rclpy
from pr2_perception.pipeline import warm_up
warm_up()
from pr2_perception.ros.process import settle_heap
started = len(gc.get_objects())
settle_heap()
watched = len(gc.get_objects())
class Node: pass
a, b = Node(), Node()
a.other, b.other = b, a  # a reference cycle: only the collector frees it
alive = weakref.ref(a)
del a, b
gc.collect()
print(started, watched, alive() is None)
"""


def test_a_settled_heap_leaves_the_collector_only_what_comes_later():
    out = subprocess.run([sys.executable, "-c", SETTLE], capture_output=True, text=True,
                         timeout=120, check=True)
    started, watched, freed = out.stdout.split()
    # Full collections traverse what the collector watches: a few hundred objects after
    # settling instead of the ~100k+ that importing and starting left.
    assert int(started) > 50_000 and int(watched) < int(started) / 100, (started, watched)
    assert freed == "True"  # garbage made after settling is still collected

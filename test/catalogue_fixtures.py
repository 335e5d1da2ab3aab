"""Test helpers shared by several test files (not a test module: pytest does not collect it)."""
import numpy as np
from PIL import Image

from pr2_sim.objects import load_catalogue

CUBE_OBJ = """# a 4 cm cube with texture coordinates
v -0.02 -0.02 0.0
v 0.02 -0.02 0.0
v 0.02 0.02 0.0
v -0.02 0.02 0.0
v -0.02 -0.02 0.04
v 0.02 -0.02 0.04
v 0.02 0.02 0.04
v -0.02 0.02 0.04
vt 0 0
vt 1 0
vt 1 1
vt 0 1
f 1/1 3/3 2/2
f 1/1 4/4 3/3
f 5/1 6/2 7/3
f 5/1 7/3 8/4
f 1/1 2/2 6/3
f 1/1 6/3 5/4
f 2/1 3/2 7/3
f 2/1 7/3 6/4
f 3/1 4/2 8/3
f 3/1 8/3 7/4
f 4/1 1/2 5/3
f 4/1 5/3 8/4
"""


def make_mesh_catalogue(root):
    """A catalogue folder ``root`` holding one user object, ``dice``: a 6 cm cube (an OBJ
    mesh with texture coordinates, scale 1.5) with a red PNG texture; returns it loaded."""
    folder = root / "dice"
    folder.mkdir()
    (folder / "dice.obj").write_text(CUBE_OBJ)
    Image.fromarray(np.full((16, 16, 3), (200, 30, 30), np.uint8)).save(folder / "dice.png")
    (folder / "object.yaml").write_text(
        "mass: 0.05\nvisual:\n  mesh: dice.obj\n  scale: 1.5\n  texture: dice.png\n"
        "collision:\n  type: mesh\n  file: dice.obj\n  scale: 1.5\n")
    return load_catalogue(root)

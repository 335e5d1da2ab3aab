"""Save the RGB view of the three test scenes: ``python -m pr2_sim.render_docs [OUT_DIR]``."""
from __future__ import annotations

import sys
from pathlib import Path

from PIL import Image

from pr2_perception.paths import CHECKOUT

from .simulator import Simulator


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else CHECKOUT / "docs" / "images"
    out.mkdir(parents=True, exist_ok=True)
    for number in (1, 2, 3):
        sim = Simulator(f"test{number}", noise=False)
        path = out / f"scene_test{number}.png"
        Image.fromarray(sim.capture().rgb).save(path, optimize=True)
        sim.close()
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Point the ROS wheels' exported CMake include dirs at this venv's headers.

The wheels were built on a manylinux machine and their CMake target files name
/opt/python/cp311-cp311/... for the Python and NumPy headers; CMake's generate
step rejects a non-existent path. Rewriting is idempotent: files already fixed
contain no foreign prefix and are left untouched.
"""
import re
import sys
import sysconfig
from pathlib import Path

import numpy

FOREIGN = re.compile(r"/opt/python/cp3\d+-cp3\d+/(include/python3\.\d+|lib/python3\.\d+/site-packages/numpy/_core/include)")


def local_path(match: re.Match) -> str:
    if match.group(1).startswith("include"):
        return sysconfig.get_paths()["include"]
    return numpy.get_include()


def main(venv: str) -> int:
    fixed = 0
    for cmake_file in Path(venv, "share").glob("*/cmake/*.cmake"):
        if not cmake_file.is_file():  # a dangling link left by an old install
            continue
        text = cmake_file.read_text()
        if "/opt/python/" in text:
            cmake_file.write_text(FOREIGN.sub(local_path, text))
            fixed += 1
    if fixed:
        print(f"[setup] rewrote foreign include paths in {fixed} CMake files")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))

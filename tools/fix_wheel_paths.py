"""Rewrite the ROS 2 wheels' hard-coded builder paths inside a venv.

The PyPI wheels of ROS 2 Jazzy were built under ``/opt/python/cp3XX-cp3XX``; their
exported CMake files (``share/*/cmake/*.cmake``) name that interpreter's include dir
and numpy's include dir, and CMake's generate step fails on them. This rewrites them
to this interpreter's paths. It only touches files under the given prefix and is
idempotent (a second run changes nothing).

Usage: python fix_wheel_paths.py PREFIX
"""
import re
import sys
import sysconfig
from pathlib import Path

import numpy

BUILDER_PYTHON_INCLUDE = re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+")
BUILDER_NUMPY_INCLUDE = re.compile(
    r"/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/(?:_?core)/include")


def fix(prefix: Path) -> int:
    python_include = sysconfig.get_paths()["include"]
    numpy_include = numpy.get_include()
    changed = 0
    for path in sorted((prefix / "share").glob("*/cmake/*.cmake")):
        text = path.read_text()
        new = BUILDER_NUMPY_INCLUDE.sub(numpy_include, text)
        new = BUILDER_PYTHON_INCLUDE.sub(python_include, new)
        if new != text:
            path.write_text(new)
            changed += 1
    return changed


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    prefix = Path(sys.argv[1]).resolve()
    if not (prefix / "pyvenv.cfg").exists():
        sys.exit(f"fix_wheel_paths: {prefix} is not a venv; refusing to edit files outside one")
    print(f"fix_wheel_paths: rewrote {fix(prefix)} CMake file(s) under {prefix}/share")

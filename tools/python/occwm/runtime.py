"""The C++ runtime from Python: the pybind11 module occwm_runtime, found in the build tree.

    from occwm import runtime
    model = runtime.Model.load("models/roboocc-aligned-small.occwm")
    session = runtime.Session(model, threads=1, max_rollout=6)
    session.observe(frame.labels, (frame.cam_to_world, frame.grid_to_world))
    forecast = session.predict((next.cam_to_world, next.grid_to_world))   # (X, Y, Z) uint8

The module is built by the normal CMake build (bindings/python, needs pybind11-dev) into
<build>/python. It is imported from, in order: the import path (PYTHONPATH=build/python), the
directory in $OCCWM_RUNTIME_PYTHON, then <repo>/build/python beside this source tree.
"""
from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path

_REPO = Path(__file__).resolve().parents[3]


def _load():
    try:
        return importlib.import_module("occwm_runtime")
    except ImportError:
        pass
    tried = []
    for d in (os.environ.get("OCCWM_RUNTIME_PYTHON", ""), str(_REPO / "build" / "python")):
        if not d or not Path(d).is_dir():
            if d:
                tried.append(f"{d} (no such directory)")
            continue
        tried.append(d)
        sys.path.insert(0, d)
        try:
            return importlib.import_module("occwm_runtime")
        except ImportError:
            sys.path.remove(d)
    raise ImportError("occwm_runtime (the C++ runtime's Python binding) not found on the import path "
                      f"nor in {', '.join(tried) or 'any build directory'}: build it "
                      "(cmake --build --preset release; needs pybind11-dev) or set OCCWM_RUNTIME_PYTHON "
                      "to the directory holding it")


_mod = _load()
Model = _mod.Model
Session = _mod.Session
Pose = _mod.Pose
Error = _mod.Error
__version__ = _mod.__version__
module_path = _mod.__file__

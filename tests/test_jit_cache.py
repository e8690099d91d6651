"""as_struct's on-disk cache holds numba types only, so any process can load it.

A NamedTuple class in the cached signature would be pickled into the cache index by its
module; a later process that cannot import that module (a test's, a user script's) would fail
on every ``as_struct`` call (the CI failure this guards against).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

MODULE = """
import numpy as np
from typing import NamedTuple
class {name}(NamedTuple):
    values: np.ndarray
    scale: float
"""

SCRIPT = """
import numpy as np
from hrsm.jit import as_struct
from {module} import {name}
print(type(as_struct({name}(np.zeros(3), 2.0))).__name__)
"""


def _run(folder: Path, module: str, name: str, cache: Path) -> subprocess.CompletedProcess:
    folder.mkdir()
    (folder / f"{module}.py").write_text(MODULE.format(name=name), encoding="utf-8")
    (folder / "main.py").write_text(SCRIPT.format(module=module, name=name), encoding="utf-8")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    return subprocess.run(
        [sys.executable, "main.py"],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_a_struct_cached_from_another_module_does_not_break_the_next_process(
    tmp_path: Path,
) -> None:
    cache = tmp_path / "cache"
    first = _run(tmp_path / "one", "user_params", "UserParams", cache)
    assert first.returncode == 0, first.stderr[-2000:]
    second = _run(tmp_path / "two", "other_params", "OtherParams", cache)
    assert second.returncode == 0, second.stderr[-2000:]
    assert second.stdout.strip() == "KernelStruct"

"""numba, with its on-disk cache in a folder that can be written, for every compiled kernel.

The compiled code is cached on disk (``@njit(cache=True)``). numba writes the cache next to
the module that defines a kernel when its folder is writable, else in the user's cache
folder; when neither is writable (a read-only install in a container without a home),
:func:`numba_cache_dir` picks a writable folder and it is set before anything is compiled.
Every module with a kernel (:mod:`hrsm.geometry`, :mod:`hrsm.contact.kernel`) imports
``njit`` from here, so the choice is made once, before numba reads its configuration.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

__all__ = ["njit", "numba_cache_dir"]


def _writable(folder: Path) -> bool:
    """Whether files can be created in ``folder`` (created if missing)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError:
        return False
    return True


def numba_cache_dir(
    package_dir: Path,
    environ: Mapping[str, str],
    writable: Callable[[Path], bool] = _writable,
) -> Path | None:
    """Where numba should cache the kernel, or None to let numba choose (the usual case).

    None when ``NUMBA_CACHE_DIR`` is set (the user chose) or when the package's
    ``__pycache__`` is writable (numba's in-tree cache). Otherwise the first writable of the
    user cache folder (``$XDG_CACHE_HOME`` or ``~/.cache``, then ``hrsm/numba``) and a
    per-user folder in the temporary directory.

    Args:
        package_dir: The folder of the package (its modules' ``__pycache__`` is tried first).
        environ: The environment (``os.environ``).
        writable: Predicate telling whether a folder can be written (for tests).

    Returns:
        The folder to set as numba's cache directory, or None.
    """
    if environ.get("NUMBA_CACHE_DIR"):
        return None
    if writable(package_dir / "__pycache__"):
        return None
    home = environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    user = Path(home) / "hrsm" / "numba"
    if writable(user):
        return user
    uid = os.getuid() if hasattr(os, "getuid") else 0
    return Path(tempfile.gettempdir()) / f"hrsm-numba-{uid}"


_CACHE_DIR = numba_cache_dir(Path(__file__).resolve().parent, os.environ)
if _CACHE_DIR is not None:
    os.environ["NUMBA_CACHE_DIR"] = str(_CACHE_DIR)  # before numba reads its configuration

import numba  # noqa: E402  (after the cache folder is chosen)
from numba import njit  # noqa: E402

if _CACHE_DIR is not None:
    numba.config.CACHE_DIR = str(_CACHE_DIR)  # numba may have been imported already

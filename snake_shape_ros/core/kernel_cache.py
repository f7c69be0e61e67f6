"""Where numba caches the core's kernels: a folder keyed on a hash of every core source file.

numba's ``cache=True`` checks only the cached function's own source file.  A kernel that
inlines a helper from another module (``joint_input_batch`` calls ``cost_and_gradient``, which
calls ``model.fill_grounded_normal``...) would therefore load from the cache compiled against
the helper's old code after that other file changed, in an editable or ``--symlink-install``
tree, while the Python path ran the new code.  So the cache folder's name is a hash of all the
``.py`` files of ``snake_shape_ros/core``: any edit there starts a fresh cache, and every
kernel is compiled again against the sources it now inlines.

The folder is ``$NUMBA_CACHE_DIR/snake_shape_ros-<hash>`` when that variable is set, else
``$XDG_CACHE_HOME/snake_shape_ros/numba/<hash>`` (``~/.cache`` by default), so that an
install tree need not be writable.  :func:`configure` runs when ``snake_shape_ros.core`` is
imported, before any kernel is decorated.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

CORE_DIR = Path(__file__).resolve().parent


def source_hash(core_dir: Path = CORE_DIR) -> str:
    """SHA-256 (first 16 hex digits) over the names and contents of the core's ``.py`` files."""
    digest = hashlib.sha256()
    for path in sorted(core_dir.glob('*.py')):
        digest.update(path.name.encode())
        digest.update(b'\0')
        digest.update(path.read_bytes())
        digest.update(b'\0')
    return digest.hexdigest()[:16]


def cache_dir(core_dir: Path = CORE_DIR) -> Path:
    """Return the cache folder for the present core sources (see the module docstring)."""
    key = source_hash(core_dir)
    base = os.environ.get('NUMBA_CACHE_DIR')
    if base:
        return Path(base) / f'snake_shape_ros-{key}'
    xdg = os.environ.get('XDG_CACHE_HOME') or str(Path.home() / '.cache')
    return Path(xdg) / 'snake_shape_ros' / 'numba' / key


def configure() -> Path:
    """Point numba's cache at :func:`cache_dir`; return it.

    Sets ``numba.config.CACHE_DIR`` (not the environment, so child processes that import the
    core key their own cache the same way).  numba reads it when a ``cache=True`` kernel is
    decorated, so this must run before the kernel modules are imported.
    """
    from numba.core import config

    folder = cache_dir()
    config.CACHE_DIR = str(folder)
    return folder


def is_warm(folder: Path | None = None) -> bool:
    """Tell whether the cache folder already holds compiled kernels (index files)."""
    folder = cache_dir() if folder is None else folder
    return folder.is_dir() and any(folder.rglob('*.nbi'))

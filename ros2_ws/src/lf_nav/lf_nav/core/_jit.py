"""The core's numba decorators, and the on-disk cache keyed by the core's sources.

Every compiled kernel of the core lives in its equation module, decorated with `kernel`:
``cache=True`` and ``error_model="numpy"`` (a division by zero gives inf/nan as in numpy; the
callers check finiteness). `inline` (numba's IR-level ``inline="always"``) is kept for the few
tiny scalar helpers of the innermost loops (a root of the ray cast, a point-segment distance,
a slope): inlining every helper made the cold compile 33 s instead of 28 s of CPU; inlining
none made the batch step 5-9 % slower in interleaved runs.

Numba stamps a cached kernel with the source of its own file only, so a kernel of
`controller` would keep a stale copy of an edited kernel of `bounds`. The cache directory is
therefore keyed by a hash of all the core's sources (`SOURCE_HASH`): an edit anywhere in the
core starts a fresh cache, and `lf_nav.core.warmup` removes the stale ones. The base directory
is ``NUMBA_CACHE_DIR`` (``scripts/env.sh`` sets ``.venv/numba_cache``), else this package's
``__pycache__``. Kernels elsewhere that call the core's (``lf_sim.model.along_step``) get the
same keying by importing the core first.
"""

from __future__ import annotations

import hashlib
import math
import os
from pathlib import Path

from numba import njit
from numba.core import config

__all__ = ["kernel", "inline", "INF", "SOURCE_HASH", "CACHE_PREFIX", "cache_dir", "source_hash"]

INF = math.inf


def source_hash(folder: Path) -> str:
    """First 16 hex digits of the SHA-256 of the ``*.py`` files of ``folder`` (names and
    contents, in name order)."""
    h = hashlib.sha256()
    for path in sorted(Path(folder).glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


#: `source_hash` of this package (the core).
SOURCE_HASH = source_hash(Path(__file__).resolve().parent)
#: Cache sub-directories are named ``CACHE_PREFIX + SOURCE_HASH``.
CACHE_PREFIX = "lf_core-"


def cache_dir() -> Path:
    """The base of the core's numba caches (``NUMBA_CACHE_DIR`` or ``__pycache__``)."""
    base = os.environ.get("NUMBA_CACHE_DIR") or str(Path(__file__).resolve().parent
                                                    / "__pycache__")
    return Path(base)


# Set once, before any kernel is decorated; numba keeps a value set here (it only re-reads
# its environment when a NUMBA_* variable changes).
if not Path(config.CACHE_DIR or "").name.startswith(CACHE_PREFIX):
    config.CACHE_DIR = str(cache_dir() / (CACHE_PREFIX + SOURCE_HASH))

#: Decorator of a compiled kernel.
kernel = njit(cache=True, error_model="numpy")
#: Decorator of a tiny scalar kernel of an innermost loop, inlined into its callers.
inline = njit(cache=True, inline="always", error_model="numpy")

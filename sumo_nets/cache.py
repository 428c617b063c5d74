"""Content-addressed cache directories for built networks.

One job: decide where a build lives. The directory name is a hash of the
input bytes plus the code version, so changing the net, the line data or the
build code gives a fresh directory and an unchanged input reuses the old one.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path
from typing import Iterable

__all__ = ["cache_root", "content_hash", "entry_dir", "inputs_digest", "module_sources", "publish_entry"]

_PKG_DIR = Path(__file__).resolve().parent


def cache_root(cache_dir: str | os.PathLike | None = None) -> Path:
    """Root of the network cache.

    Parameters
    ----------
    cache_dir : path-like, optional
        Explicit root. Default: ``$EBUS_CACHE`` if set, else
        ``~/.cache/ebus-testbed``.

    Returns
    -------
    Path
        The root; entries live in ``<root>/nets/<name>/<hash>/``.
    """
    if cache_dir is not None:
        return Path(cache_dir).expanduser()
    env = os.environ.get("EBUS_CACHE")
    if env:
        return Path(env).expanduser()
    return Path.home() / ".cache" / "ebus-testbed"


def content_hash(parts: Iterable[bytes]) -> str:
    """SHA-256 over length-prefixed parts (prefix avoids ambiguous joins)."""
    h = hashlib.sha256()
    for part in parts:
        h.update(len(part).to_bytes(8, "little"))
        h.update(part)
    return h.hexdigest()


def module_sources(modules: Iterable[str]) -> list[bytes]:
    """Source bytes of ``sumo_nets`` modules by name (``"matching"``), for cache keys."""
    return [(_PKG_DIR / f"{m}.py").read_bytes() for m in modules]


def inputs_digest(name: str, modules: Iterable[str], code: Iterable[bytes], files: Iterable[Path]) -> str:
    """Cache key of a network built from data files: its name, the source of ``modules``,
    further ``code`` bytes and the bytes of ``files`` (a change in any gives a new key)."""
    return content_hash([name.encode(), *module_sources(modules), *code, *(Path(f).read_bytes() for f in files)])


def entry_dir(name: str, digest: str, cache_dir: str | os.PathLike | None = None) -> Path:
    """Cache directory of one build: ``<root>/nets/<name>/<digest[:16]>``."""
    return cache_root(cache_dir) / "nets" / name / digest[:16]


def publish_entry(tmp: Path, final: Path, marker: str) -> None:
    """Move a finished build ``tmp`` to ``final`` in one rename (readers never see half of it).

    ``final`` counts as complete when it holds ``marker`` (the manifest written last). An
    incomplete ``final`` (an interrupted run) is removed first; if another process published a
    complete ``final`` meanwhile, theirs is kept: the same inputs give the same files.
    """
    if final.exists() and not (final / marker).is_file():
        shutil.rmtree(final)
    try:
        os.replace(tmp, final)
    except OSError:
        if not (final / marker).is_file():  # lost a race only if the winner finished
            raise

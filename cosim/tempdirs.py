"""Temporary folders of a run (FMUs are unpacked into them), named by the process that made
them, so that the folders of a process that was killed or crashed are removed by the next
one: ``exocosim-<pid>-<name>-<random>`` in the system's temporary folder."""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path

PREFIX = "exocosim-"
_OWNED = re.compile(rf"^{PREFIX}(\d+)-")


def make(name: str) -> Path:
    """A new temporary folder for component ``name``; first removes those of dead processes."""
    clean_stale()
    return Path(tempfile.mkdtemp(prefix=f"{PREFIX}{os.getpid()}-{name}-"))


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_stale(root: str | Path | None = None) -> list[Path]:
    """Remove the temporary folders whose process has ended; returns them."""
    root = Path(root or tempfile.gettempdir())
    removed = []
    try:
        entries = list(os.scandir(root))
    except OSError:
        return removed
    for entry in entries:
        m = _OWNED.match(entry.name)
        if m is None or not entry.is_dir(follow_symlinks=False):
            continue
        pid = int(m.group(1))
        if pid != os.getpid() and not _alive(pid):
            shutil.rmtree(entry.path, ignore_errors=True)
            removed.append(Path(entry.path))
    return removed

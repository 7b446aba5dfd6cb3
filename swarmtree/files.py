"""Files written atomically: a crash leaves the old file or the new one, never half of one.

Checkpoints, run folders, the coordinator's state, the game's record, keys and
password files all go through ``write_atomic``; ``read_jsonl`` reads the JSON-lines
logs the service writes (``rounds.jsonl``, ``events.jsonl``).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any


def write_atomic(path: Path, data: bytes, mode: int | None = None) -> None:
    """Write ``data`` to ``path`` atomically: temporary file, fsync, rename, fsync folder.

    Parameters
    ----------
    path
        The file; its folder must exist.
    data
        The whole content.
    mode
        Permission bits the file gets whatever the umask (``0o600`` for a secret).
        The temporary file has them before any byte is written, so a secret is never
        readable by others, even for a moment.  None: the umask's default.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> write_atomic(folder / "a.txt", b"one")
    >>> write_atomic(folder / "a.txt", b"two")
    >>> (folder / "a.txt").read_bytes(), sorted(p.name for p in folder.iterdir())
    (b'two', ['a.txt'])
    """
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        if mode is not None:
            os.fchmod(fd, mode)
        with os.fdopen(fd, "wb") as file:
            file.write(data)
            file.flush()
            os.fsync(file.fileno())
        os.replace(name, path)
    except BaseException:
        Path(name).unlink(missing_ok=True)
        raise
    try:  # make the rename itself durable
        folder = os.open(path.parent, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(folder)
    finally:
        os.close(folder)


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """The JSON objects of ``path``, one a line (blank lines skipped); [] if it is missing."""
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]

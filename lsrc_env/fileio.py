"""Writing files so that nothing is ever left half-written: one module for every output.

- :func:`atomic_write` fills a temporary file beside the destination and renames it over
  the destination only when the writer succeeded (flushed and fsync'ed): readers see the old
  file or the new one, never a torn one.
- :func:`staged_outputs` does the same for several files of one command: every output is
  written to its temporary path first, and they are renamed together at the end, so a
  failure while writing any of them (the second of an ``.npz`` + ``.png`` pair, say) leaves
  every destination as it was.
- :func:`check_distinct` refuses an output path that is also one of the command's inputs
  (``lsrc map --log X.npz --out X.npz`` would destroy its own input).

Temporary files carry the mode ``open()`` would give (``mkstemp`` makes them owner-only).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

__all__ = ["atomic_write", "atomic_write_text", "check_distinct", "default_file_mode",
           "staged_outputs"]


def default_file_mode() -> int:
    """The mode ``open()`` would give a new file under the current umask (mkstemp's is 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _temp_beside(dest: Path) -> Path:
    # The destination's suffix last, for writers that pick the format by it (matplotlib) or
    # append one when it is missing (np.savez, stable-baselines3).
    fd, tmp = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.name}.",
                               suffix=f".tmp{dest.suffix}")
    os.close(fd)
    return Path(tmp)


def atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], None]) -> Path:
    """Write a file atomically: ``write(fh)`` fills a temp file beside ``path``, then rename.

    On any error the temp file is removed and an existing file at ``path`` is left untouched.
    Missing parent folders are created.

    Returns:
        The destination path.
    """
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    with staged_outputs(dest) as (tmp,), open(tmp, "wb") as fh:
        write(fh)
        fh.flush()
        os.fsync(fh.fileno())
    return dest


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically, creating missing parent folders."""
    return atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))


@contextmanager
def staged_outputs(*destinations: str | os.PathLike) -> Iterator[tuple[Path, ...]]:
    """Temporary files beside ``destinations``, renamed onto them only if the block succeeds.

    On any failure inside the block (also after some outputs are complete) every temporary
    file is removed and existing files at the destinations are left untouched.

    Yields:
        One temporary path per destination, in the same folder (so each rename is atomic).

    Raises:
        ValueError: the same destination given twice.
    """
    dests = [Path(d) for d in destinations]
    check_distinct(dests, ())
    staged: list[Path] = []
    try:
        for dest in dests:
            staged.append(_temp_beside(dest))
        yield tuple(staged)
        mode = default_file_mode()
        for tmp in staged:
            os.chmod(tmp, mode)
        for tmp, dest in zip(staged, dests):
            os.replace(tmp, dest)
    finally:
        for tmp in staged:
            tmp.unlink(missing_ok=True)


def check_distinct(outputs: Iterable[str | os.PathLike], inputs: Iterable[str | os.PathLike]
                   ) -> None:
    """Raise ValueError if an output is given twice or is also an input (same file).

    Args:
        outputs: the paths a command will write. inputs: the paths it reads.
    """
    seen: dict[str, Path] = {}
    for p in outputs:
        key = os.path.realpath(p)
        if key in seen:
            raise ValueError(f"output {os.fspath(p)!r} is given twice")
        seen[key] = Path(p)
    for p in inputs:
        key = os.path.realpath(p)
        if key in seen:
            raise ValueError(f"output {os.fspath(seen[key])!r} is also an input; choose "
                             f"another output path")

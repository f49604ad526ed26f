"""Error types shared by the readers of files (traces, logs, maps)."""

from __future__ import annotations

import os


class FileFormatError(ValueError):
    """A file that cannot be read; the message names the file, the line and the problem.

    Attributes:
        path: the file.
        line: 1-based line number, or None when the problem is not on one line.
        problem: what is wrong, in words.
    """

    def __init__(self, path: str | os.PathLike, line: int | None, problem: str):
        where = f"{path}" if line is None else f"{path}, line {line}"
        super().__init__(f"{where}: {problem}")
        self.path = str(path)
        self.line = line
        self.problem = problem

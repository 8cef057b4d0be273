"""The one user-facing error type.

Anything the user can fix (a bad bag, a missing topic, a wrong flag) is raised as
`SteerfuseError`; the CLI prints its message on one line and exits non-zero, without a
traceback. Everything else is a bug and keeps its traceback.
"""

from __future__ import annotations


class SteerfuseError(Exception):
    """An error caused by the user's input, reported as one line."""

    exit_code = 2

    def __init__(
        self,
        message: str,
        *,
        file: str | None = None,
        topic: str | None = None,
        time_ns: int | None = None,
    ) -> None:
        self.file = file
        self.topic = topic
        self.time_ns = time_ns
        where = []
        if file is not None:
            where.append(str(file))
        if topic is not None:
            where.append(f"topic {topic}")
        if time_ns is not None:
            where.append(f"t={time_ns / 1e9:.6f}s")
        self.bare_message = message
        super().__init__(f"{': '.join(where)}: {message}" if where else message)

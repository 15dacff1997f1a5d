"""Reading a user's text file (a config, a CSV recording) with one clear message per failure."""

from __future__ import annotations

from pathlib import Path

from .errors import StrongarmError

__all__ = ["read_text"]


#: The largest text file read (a config, a recording): past it the file is refused unread.
MAX_TEXT_BYTES = 512 * 2**20


def read_text(path, field: str, kind: str, error: type[StrongarmError]) -> str:
    """The UTF-8 text of ``path`` (a leading byte-order mark dropped); a missing file, a folder,
    an unreadable file or bytes that are not UTF-8 raise ``error`` naming ``field`` and saying
    which ``kind`` of file was expected ("config file", "CSV file")."""
    p = Path(path)
    try:
        if p.exists() and not p.is_dir() and not p.is_file():  # a device or a pipe (/dev/zero never ends)
            raise error(f"{p} is not a regular file", field)
        with p.open("rb") as fh:
            data = fh.read(MAX_TEXT_BYTES + 1)
        if len(data) > MAX_TEXT_BYTES:
            raise error(f"{p} is larger than the {MAX_TEXT_BYTES // 2**20} MiB a {kind} may have", field)
    except FileNotFoundError:
        raise error(f"{kind} not found: {p}", field) from None
    except IsADirectoryError:
        raise error(f"{p} is a folder, not a {kind}", field) from None
    except OSError as e:
        raise error(f"cannot read {p}: {e.strerror}", field) from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise error(f"{p} is not UTF-8 text (byte {e.start})", field) from None

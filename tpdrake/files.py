"""File input and output: atomic writes and strict ``.npz`` reading.

Nothing half-written is ever left under a final name, and an ``.npz`` is read
as arrays only, never pickles.
"""

import os
import tempfile
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it over ``path``.

    Missing parent folders are created. On any exception the temporary file
    is removed and ``path`` is left as it was. The file gets the ordinary
    permissions of a new file (``0666`` less the umask).
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(
        dir=target.parent, prefix=f".{target.name}.", suffix=f".tmp{target.suffix}"
    )
    os.close(fd)
    temporary = Path(name)
    try:
        yield temporary
        os.chmod(temporary, 0o666 & ~_umask())
        os.replace(temporary, target)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; return the path."""
    with atomic_path(path) as temporary:
        temporary.write_text(text, encoding="utf-8")
    return Path(path)


def save_npz_atomic(path: str | os.PathLike, **arrays: np.ndarray) -> None:
    """Write arrays to an .npz atomically (temporary file beside it, then a rename)."""
    with atomic_path(path) as temporary, open(temporary, "wb") as stream:
        np.savez(stream, **arrays)  # type: ignore[arg-type]  # numpy's stub: allow_pickle


def read_npz(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """All arrays of an ``.npz`` file, loaded with ``allow_pickle=False``.

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        Not an ``.npz`` archive (a ``.npy``, text, an empty, truncated or corrupt file,
        pickled objects).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    with open(path, "rb") as stream:
        signature = stream.read(4)
    if signature and signature != b"PK\x03\x04" and not signature.startswith(b"\x93NUM"):
        # (numpy would call text "pickled data" and suggest loading it unsafely)
        raise ValueError("not a readable .npz file (no zip signature: text or another format)")
    try:
        loaded = np.load(path, allow_pickle=False)
        if not isinstance(loaded, np.lib.npyio.NpzFile):  # a .npy: one bare array
            raise ValueError("it holds a single .npy array, not an .npz archive")
        with loaded as data:
            return {name: data[name] for name in data.files}
    # (EOFError: an empty file; BadZipFile: a truncated or corrupt archive)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
        raise ValueError(f"not a readable .npz file ({error})") from None

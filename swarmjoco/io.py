"""Output files: the one atomic writer (`atomic_output`), the checks made before writing, and
the one reader of a file that results/ may keep gzip-compressed (`read_stored`).

Nothing a command wrote earlier is destroyed by accident: an output that exists is refused
(naming it) unless `force` (a command's --force), and a file output must carry the extension
of what is written into it; the errors name the parameters (`out`, `force`: swarmjoco.errors).
Replacements go through a temporary file and a rename, so a crash never leaves half a file
behind and never destroys the file already there.

A finished run's log and large tables are kept in results/ compressed, `NAME.gz` in place of
`NAME` (docs/repository.md); `stored`, `read_stored` and `open_stored_text` find and read
either form, the plain file first.
"""

from __future__ import annotations

import contextlib
import gzip
import json
import os
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any

from swarmjoco.errors import Param, ParameterError


class OutputError(ParameterError):
    """An output that may not be written (exists without `force`, wrong extension, ...)."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path beside `path`; on success it replaces `path`, else it is removed.

    So an error never leaves half a file, and never destroys the file already at `path`. The
    new file gets the mode an ordinary open() would give it (0666 less the umask). `suffix` ends
    the temporary name (ffmpeg picks its container from it).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write `data` to `path` through a temporary file in the same folder and a rename."""
    with atomic_output(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def write_json(path: Path, obj: Any) -> None:
    atomic_write_text(Path(path), json.dumps(obj, indent=1, allow_nan=False) + "\n")


COMPRESSED_SUFFIX = ".gz"  # a file results/ keeps compressed: NAME.gz (docs/repository.md)


def compressed(path: str | os.PathLike) -> Path:
    """The name of `path`'s gzip-compressed form: `path` with ".gz" appended."""
    path = Path(path)
    return path.with_name(path.name + COMPRESSED_SUFFIX)


def stored(path: str | os.PathLike) -> Path | None:
    """The file that holds `path`'s contents: `path` itself, else its compressed form
    `path.gz`, else None."""
    for candidate in (Path(path), compressed(path)):
        if candidate.is_file():
            return candidate
    return None


def read_stored(path: str | os.PathLike) -> bytes:
    """The bytes of `path`, read from `path.gz` (decompressed) where only that is there; a
    FileNotFoundError names `path` where neither is."""
    found = stored(path)
    if found is None:
        raise FileNotFoundError(2, "No such file or directory", str(path))
    return gzip.decompress(found.read_bytes()) if found != Path(path) else found.read_bytes()


def open_stored_text(path: str | os.PathLike) -> IO[str]:
    """`path` (or `path.gz`, decompressed) opened for reading text as the csv module wants it
    (newline=""); a FileNotFoundError names `path` where neither is."""
    found = stored(path)
    if found is None:
        raise FileNotFoundError(2, "No such file or directory", str(path))
    if found != Path(path):
        return gzip.open(found, "rt", newline="")
    return open(found, newline="")


def os_error_line(exc: OSError) -> str:
    """One line for an OSError: the path and the cause ("out/x.png: read-only file system")."""
    cause = (exc.strerror or str(exc) or type(exc).__name__).strip()
    cause = cause[:1].lower() + cause[1:]
    paths = [str(p) for p in (exc.filename, exc.filename2) if p is not None]
    return f"{' -> '.join(paths)}: {cause}" if paths else cause


def _nearest_existing(path: Path) -> Path:
    path = Path(os.path.abspath(path))
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def check_writable_folder(folder: str | os.PathLike, param: str = "out") -> Path:
    """Check, without creating anything, that `folder` is or can be made a writable folder;
    `param`: the parameter that gave it, which an error names."""
    folder, out = Path(folder), Param(param)
    if folder.exists() and not folder.is_dir():
        raise OutputError(out, f" {folder}: exists and is not a folder")
    base = _nearest_existing(folder)
    if not base.is_dir():
        raise OutputError(out, f" {folder}: {base} is a file, not a folder")
    # Probe by creating (and at once removing) a folder: permission bits alone miss a read-only
    # file system, and root passes every access() test.
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".swarmjoco-probe-", dir=base))
    except OSError as exc:
        where = "" if base == Path(os.path.abspath(folder)) else f" (in {base})"
        raise OutputError(
            out, f" {folder}: cannot write{where}: {os_error_line(exc).split(': ')[-1]}"
        ) from None
    return folder


def check_output_file(
    path: str | os.PathLike, suffix: str, force: bool = False, param: str = "out"
) -> Path:
    """Check an output file before any work: its extension, that it is not a folder, and that it
    does not exist yet (unless `force`). Creates nothing.

    Args:
      path: the file to be written.
      suffix: its required extension, e.g. ".mp4" (compared case-insensitively).
      force: allow replacing an existing file (atomically, once the new one is complete).
      param: the parameter that gave `path`, which an error names.
    """
    path, out = Path(path), Param(param)
    if path.is_dir():
        raise OutputError(out, f" {path} is a folder: give a file name ending in {suffix}")
    if path.suffix.lower() != suffix:
        raise OutputError(
            out,
            f" {path}: the file name must end in {suffix} (this command writes {suffix} data)",
        )
    if path.exists() and not force:
        raise OutputError(out, f" {path} exists: pass ", Param("force", True), " to replace it")
    check_writable_folder(path.parent if str(path.parent) else Path("."), param)
    return path


def check_output_folder(
    folder: str | os.PathLike, names: Iterable[str], force: bool = False, param: str = "out"
) -> Path:
    """Check an output folder before any work: that it is (or can be made) a writable folder and
    that none of the files `names` to be written into it exists (unless `force`). Creates
    nothing: a command that fails before writing leaves no empty folder behind.
    """
    folder, out = Path(folder), Param(param)
    check_writable_folder(folder, param)
    existing = [n for n in names if (folder / n).exists()]
    if existing and not force:
        listed = ", ".join(existing)
        raise OutputError(
            out, f" {folder} already holds {listed}: pass ", Param("force", True),
            f" to replace {'it' if len(existing) == 1 else 'them'}, or choose another ", out,
        )  # fmt: skip
    return folder

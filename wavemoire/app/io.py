"""Atomic file output: write to a temporary file beside the target, then rename, so nothing half-written remains."""

from __future__ import annotations

import contextlib
import os
import tempfile
import threading
from pathlib import Path

COMMIT = threading.Lock()
"""Held while a finished output is renamed into place: a stopped run (:mod:`wavemoire.app.signals`) waits for it,
so an output is the old one or the new one, whole."""

PENDING: set[Path] = set()
"""Temporary files and staging folders being written now: what a stopped run removes before it exits."""

WRITTEN: list[Path] = []
"""Outputs renamed into place by this process (what a stopped run says it wrote)."""


@contextlib.contextmanager
def _pending(path: Path):
    PENDING.add(path)
    try:
        yield
    finally:
        PENDING.discard(path)


def usual_mode(directory: bool = False) -> int:
    """The permissions a new file (or folder) gets under the process's umask (``mkstemp``/``mkdtemp`` make 0600 and
    0700 ones)."""
    umask = os.umask(0)
    os.umask(umask)
    return (0o777 if directory else 0o666) & ~umask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path in the target's directory; on success it replaces ``path``, on error it is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix or ".tmp", dir=path.parent)
    os.close(fd)
    try:
        with _pending(Path(tmp)):
            yield Path(tmp)
            os.chmod(tmp, usual_mode())  # mkstemp makes the file 0600; give the result the usual permissions
            with COMMIT:
                os.replace(tmp, path)
                WRITTEN.append(path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def check_writable(start: str | os.PathLike, what: str = "--out") -> None:
    """Refuse, with a ``ValueError`` naming ``what``, a place where nothing can be written: the deepest existing
    folder at or above ``start`` is probed with a temporary file (permissions alone miss read-only mounts).
    Nothing is left behind."""
    parent = Path(start).absolute()
    while not parent.exists():
        parent = parent.parent
    try:
        if not parent.is_dir():
            raise OSError(f"{str(parent)!r} is not a directory")
        fd, probe = tempfile.mkstemp(dir=parent, prefix=".wavemoire-probe-")
        os.close(fd)
        os.remove(probe)
    except OSError as err:
        raise ValueError(f"{what} cannot be written under {str(parent)!r}: {err}") from None


def save_figure(fig, path: str | os.PathLike, **kwargs) -> Path:
    """``fig.savefig`` atomically (format from the suffix of ``path``)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", **kwargs)
    return path


def save_text(text: str, path: str | os.PathLike) -> Path:
    """Write ``text`` atomically."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return path


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's: alive
        return True
    return True


def _remove_stale(parent: Path, name: str) -> None:
    """Remove ``parent/.{name}.staging-{pid}-*`` folders whose process no longer runs (a killed run's, SIGKILL leaving
    no chance to clean up); a live process's staging folder is its own."""
    import shutil

    prefix = f".{name}.staging-"
    for path in parent.glob(prefix + "*"):
        pid = path.name[len(prefix):].split("-")[0]
        if pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(path, ignore_errors=True)


def write_folder(out: str | os.PathLike, writers: dict) -> list[Path]:
    """Write the files ``{name: writer(path)}`` into the folder ``out`` atomically: they are written into a staging
    folder beside it first (nothing in ``out`` changes until every writer has finished); a new folder is then renamed
    into place whole, and in an existing folder each file is renamed over its old version. An error or an interrupt
    leaves ``out`` as it was and removes the staging folder; a staging folder left by a killed run (its process gone)
    is removed by the next."""
    import shutil

    out = Path(out)
    fresh = not out.exists()
    parent = out.parent if fresh else out
    parent.mkdir(parents=True, exist_ok=True)
    _remove_stale(parent, out.name)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.staging-{os.getpid()}-", dir=parent))
    try:
        with _pending(staging):
            for name, writer in writers.items():
                writer(staging / name)
                os.chmod(staging / name, usual_mode())
            with COMMIT:  # a stop waits for the renames: the folder holds the old files or the new ones
                if fresh:
                    os.chmod(staging, usual_mode(directory=True))  # mkdtemp makes it 0700
                    os.rename(staging, out)
                else:
                    for name in writers:
                        os.replace(staging / name, out / name)
                WRITTEN.append(out)
    finally:
        if staging.exists():
            shutil.rmtree(staging)
    return [out / name for name in writers]


def _non_finite(value, where: str = ""):
    """The first key path (``a.b[2]``) in a JSON-ready value holding NaN or an infinity, and the number."""
    import math

    if isinstance(value, float) and not math.isfinite(value):
        return where or "the value", value
    if isinstance(value, dict):
        for k, v in value.items():
            found = _non_finite(v, f"{where}.{k}" if where else str(k))
            if found:
                return found
    if isinstance(value, list | tuple):
        for i, v in enumerate(value):
            found = _non_finite(v, f"{where}[{i}]")
            if found:
                return found
    return None


def _nulled(value):
    import math

    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _nulled(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_nulled(v) for v in value]
    return value


def json_text(info: dict, name: str = "summary.json", *, failed_as_null: bool = False) -> str:
    """``info`` as JSON (indented, a newline at the end), never with NaN or an infinity (not JSON): refused where it
    holds one (never a result to report; the ``ValueError`` names the key, and since the files of a folder are
    written together, :func:`write_folder`, nothing is written), or with ``failed_as_null`` written as ``null`` (a
    sweep's or an optimisation's case that failed, its result code beside it: one bad case does not end a run)."""
    import json

    if failed_as_null:
        info = _nulled(info)
    found = _non_finite(info)
    if found:
        raise ValueError(f"{name}: {found[0]} is {found[1]!r}, not a finite number; the scene's values lead to a "
                         f"result without meaning (nothing was written)")
    return json.dumps(info, indent=2, allow_nan=False) + "\n"


def npz_writer(arrays: dict, name: str, *, failed_as_mask: bool = False):
    """A writer of ``arrays`` as an ``.npz`` file (for :func:`write_folder`), never with NaN or an infinity, like
    :func:`json_text`: refused naming the array (a result without meaning), or with ``failed_as_mask`` written as 0
    beside a boolean ``{array}_failed`` mask (a sweep's or an optimisation's case that failed)."""
    import numpy as np

    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    for key, value in list(arrays.items()):
        if value.dtype.kind not in "fc" or np.all(np.isfinite(value)):
            continue
        bad = ~np.isfinite(value)
        if not failed_as_mask:
            raise ValueError(f"{name}: {key} holds {int(bad.sum())} values that are not finite numbers; the scene's "
                             f"values lead to a result without meaning (nothing was written)")
        arrays[key] = np.where(bad, 0, value)
        arrays[f"{key}_failed"] = bad

    def write(path):
        with open(path, "wb") as fh:
            np.savez(fh, **arrays)

    return write

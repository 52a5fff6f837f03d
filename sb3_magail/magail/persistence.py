"""What a MAGAIL zip holds beyond SB3's: the in-memory demonstration set, as ``demonstrations.npz``.

:meth:`sb3_magail.MAGAIL.save` writes it with :func:`add_demonstrations` after SB3's ``save``, and
:meth:`sb3_magail.MAGAIL.load` reads it back with :func:`read_demonstrations` (the format of
:func:`~sb3_magail.data.save_demonstrations`, nothing pickled).
"""

from __future__ import annotations

import os
import tempfile
import warnings
import zipfile
from pathlib import Path
from typing import Any

#: the zip entry that holds a model's in-memory demonstration set (see ``MAGAIL.save``)
DEMONSTRATIONS_ENTRY = "demonstrations.npz"


def add_demonstrations(path, demos) -> None:
    """Append the set to the zip SB3's ``save`` just wrote (a path, ``.zip`` added as SB3 does, or a file object)."""
    from sb3_magail.data import save_demonstrations

    if isinstance(path, (str, os.PathLike)):
        target: Any = Path(path)
        if target.suffix == "":
            target = target.with_name(target.name + ".zip")
    elif all(getattr(path, name, lambda: False)() for name in ("readable", "seekable")):
        target = path
        target.seek(0)
    else:
        warnings.warn(
            "MAGAIL.save: the file object is not readable and seekable, so the in-memory demonstrations could not be "
            "added to it; pass demonstrations= to MAGAIL.load",
            UserWarning,
            stacklevel=3,
        )
        return
    with tempfile.TemporaryDirectory() as tmp:
        written = save_demonstrations(Path(tmp) / DEMONSTRATIONS_ENTRY, demos)
        with zipfile.ZipFile(target, "a") as archive:
            archive.write(written, DEMONSTRATIONS_ENTRY)


def read_demonstrations(path):
    """The demonstration set saved in a MAGAIL zip, or ``None`` when it holds none."""
    from sb3_magail.data import load_demonstrations

    if isinstance(path, (str, os.PathLike)):
        source: Any = Path(path)
        if not source.exists():
            source = source.with_name(source.name + ".zip")
    else:
        source = path
        source.seek(0)
    with zipfile.ZipFile(source) as archive:
        if DEMONSTRATIONS_ENTRY not in archive.namelist():
            return None
        with tempfile.TemporaryDirectory() as tmp:
            target = Path(tmp) / DEMONSTRATIONS_ENTRY
            target.write_bytes(archive.read(DEMONSTRATIONS_ENTRY))
            return load_demonstrations(target)


__all__ = ["DEMONSTRATIONS_ENTRY", "add_demonstrations", "read_demonstrations"]

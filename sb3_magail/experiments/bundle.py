"""Which bundled files a cell reads, and their fingerprints: the demonstration set and, for a trained expert, its
checkpoint (``sb3_magail/data/bundled/``, ``sb3_magail/experts/checkpoints/``).

A (task, expert)'s cells record the SHA-256 prefixes of these files (``expert_files`` in their configuration)
whenever one of them differs from :data:`FIRST_BUNDLE`, the files every grid record before 2026-12-25 was run on.
So those records keep their configuration hashes, while a rerun of their directory after a rebundle is refused by
name (``expert_files: None -> {...}``) instead of mixing two experts' cells.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

#: the package directory the fingerprints' names are relative to
PACKAGE_DIR = Path(__file__).resolve().parents[1]
#: SHA-256 prefixes (16 hex digits) of the bundled files every grid record before 2026-12-25 was run on
FIRST_BUNDLE = {
    "data/bundled/coop-comm-mack.npz": "629edcf4e7d56435",
    "data/bundled/coop-comm.npz": "6e24b1adcb9c96a0",
    "data/bundled/coop-nav-mack.npz": "514a1c3e56598889",
    "data/bundled/coop-nav.npz": "3137219e634518fe",
    "data/bundled/keep-away.npz": "a63a8836dc99648a",
    "data/bundled/multiwalker-easy.npz": "e69ac800f5903a83",
    "data/bundled/predator-prey.npz": "631436f76bc27d32",
    "experts/checkpoints/coop-comm-mack.zip": "55c311c93fc2913f",
    "experts/checkpoints/coop-nav-mack.zip": "4ffb33ed7730dc6e",
    "experts/checkpoints/keep-away.zip": "e1f2dbe5bcc8b9ba",
    "experts/checkpoints/multiwalker-easy.npz": "4c00b3151f4cc4e1",
    "experts/checkpoints/multiwalker-easy.zip": "84b22accf051cc0f",
    "experts/checkpoints/predator-prey.zip": "0b5ad4a0b3caa223",
}
#: how the report names the first bundle's files
FIRST_BUNDLE_LABEL = "the first bundle (2026-12-15)"


def file_digest(path: str | Path) -> str:
    """The first 16 hex digits of a file's SHA-256."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def package_name(path: str | Path) -> str:
    """A package file's name below ``sb3_magail/`` (the keys of :data:`FIRST_BUNDLE`)."""
    return Path(path).resolve().relative_to(PACKAGE_DIR).as_posix()


def expert_keyword(task: str, expert: str) -> str | None:
    """``expert=`` of :func:`~sb3_magail.experts.make_expert` and :func:`~sb3_magail.data.load_demonstrations`:
    ``None`` for the task's default expert, else the protocol's kind (``"mack"`` on the cooperative tasks)."""
    from sb3_magail.experts import expert_spec

    return None if expert == expert_spec(task).kind else expert


def bundle_files(task: str, expert: str | None = None) -> dict[str, str]:
    """The digests of a task's bundled demonstration set of ``expert`` (an :func:`expert_keyword`) and, for a
    trained expert, of its checkpoint and normalization statistics, by :func:`package_name`; missing files are
    left out."""
    from sb3_magail.data.io import bundled_path
    from sb3_magail.experts import expert_spec

    spec = expert_spec(task, expert)
    paths = [bundled_path(task, expert)]
    if spec.checkpoint is not None:
        paths += [spec.checkpoint, spec.checkpoint.with_suffix(".npz")]
    return {package_name(path): file_digest(path) for path in paths if path.exists()}


def unless_first_bundle(files: dict[str, str]) -> dict[str, str] | None:
    """``files``, or ``None`` when every one is the first bundle's (:data:`FIRST_BUNDLE`): what a cell records."""
    return None if all(FIRST_BUNDLE.get(name) == digest for name, digest in files.items()) else files


__all__ = [
    "FIRST_BUNDLE",
    "FIRST_BUNDLE_LABEL",
    "bundle_files",
    "expert_keyword",
    "file_digest",
    "package_name",
    "unless_first_bundle",
]

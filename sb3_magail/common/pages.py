"""Generated sections of markdown pages: the one splicer.

A generated section stands between two marker lines, ``<!-- NAME: begin -->`` and ``<!-- NAME: end -->``; text
after ``begin`` inside the first marker is a comment (``<!-- NAME: begin (kept by hand) -->``). The markers written
before this module existed are read too: ``<!-- NAME:begin -->`` / ``<!-- NAME:end -->`` (no space) and the
reproduction pages' ``<!-- reproduce: DIR -->`` / ``<!-- end reproduce: DIR -->`` (section ``"reproduce DIR"``).

- :func:`replace_section` writes one section into a page, keeping the rest of the page;
- :func:`keep_marked_sections` is for a page that is regenerated whole: the sections other writers keep in it
  survive.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

#: the name prefix of a results directory's section (``reproduce --doc``): ``"reproduce DIR"``
REPRODUCE = "reproduce "


def markers(name: str) -> tuple[str, str]:
    """The begin and end marker lines written for section ``name``."""
    return f"<!-- {name}: begin -->", f"<!-- {name}: end -->"


def _section_pattern(name: str | None = None) -> re.Pattern[str]:
    """A whole marked section (markers included) on lines of their own; ``name=None``: any section."""
    named = re.escape(name) if name is not None else r"(?P<name>[\w-]+)"
    back = re.escape(name) if name is not None else r"(?P=name)"
    current = rf"^<!-- ?{named}: ?begin\b[^\n]*?-->$.*?^<!-- ?{back}: ?end\b[^\n]*?-->$"
    if name is None or not name.startswith(REPRODUCE):
        return re.compile(current, re.M | re.S)
    folder = re.escape(name[len(REPRODUCE) :])
    legacy = rf"^<!-- reproduce: {folder} -->$.*?^<!-- end reproduce: {folder} -->$"
    return re.compile(f"{current}|{legacy}", re.M | re.S)


def splice(text: str, name: str, body: str) -> str:
    """``text`` with section ``name`` holding ``body``: replaced in place where the section exists (in either
    marker syntax; it is rewritten in the current one), else appended after a blank line."""
    begin, end = markers(name)
    block = f"{begin}\n{body.strip(chr(10))}\n{end}"
    match = _section_pattern(name).search(text)
    if match:
        return text[: match.start()] + block + text[match.end() :]
    return (text.rstrip("\n") + "\n\n" if text.strip() else "") + block + "\n"


def section(text: str, name: str) -> str | None:
    """The body of section ``name`` in ``text`` (without its markers), or ``None`` when there is none."""
    match = _section_pattern(name).search(text)
    if match is None:
        return None
    lines = match.group(0).split("\n")
    return "\n".join(lines[1:-1])


def replace_section(page: str | os.PathLike, name: str, body: str) -> Path:
    """Write ``body`` as section ``name`` of the markdown file ``page`` (created if missing); the rest is kept."""
    page = Path(page)
    text = page.read_text() if page.exists() else ""
    page.parent.mkdir(parents=True, exist_ok=True)
    page.write_text(splice(text, name, body))
    return page


def keep_marked_sections(path: str | os.PathLike, text: str) -> str:
    """``text`` with the marked sections of the existing file ``path`` appended, in their order.

    A table command regenerates its own part of a page; sections written elsewhere (``docs/experts.md``'s
    multiwalker and MACK-expert sections) must survive ``--overwrite``. A section whose name already occurs in
    ``text`` is left to ``text``.
    """
    if not os.path.exists(path):
        return text
    old = Path(path).read_text()
    kept = [m.group(0) for m in _section_pattern().finditer(old) if f"<!-- {m.group('name')}" not in text]
    if not kept:
        return text
    return text.rstrip("\n") + "\n\n" + "\n\n".join(kept) + "\n"


__all__ = ["REPRODUCE", "keep_marked_sections", "markers", "replace_section", "section", "splice"]

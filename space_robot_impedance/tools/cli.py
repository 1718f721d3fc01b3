"""What every command-line tool shares: its help shows each option's default, and what it
may replace with ``--overwrite``."""

from __future__ import annotations

import argparse
from pathlib import Path

#: the first bytes of each kind of file a tool writes: --overwrite replaces only those
SIGNATURES = {
    ".gif": (b"GIF87a", b"GIF89a"),
    ".png": (b"\x89PNG\r\n\x1a\n",),
    ".mp4": (b"ftyp",),  # at offset 4
}


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """Adds ``(default: X)`` to an option's help unless the help already speaks of its
    default, or there is none to show (None, False, an empty string)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        shown = action.default not in (None, False, "", argparse.SUPPRESS)
        if "default" in text or not shown or not action.option_strings:
            return text
        return f"{text} (default: %(default)s)"


def tool_parser(prog: str, doc: str | None) -> argparse.ArgumentParser:
    """The parser of the tool ``prog``, described by the first line of its docstring."""
    return argparse.ArgumentParser(
        prog=prog,
        description=(doc or "").strip().splitlines()[0] if doc else None,
        formatter_class=DefaultsHelpFormatter,
    )


def refusal_to_replace(path: str | Path) -> str | None:
    """Why ``--overwrite`` must not replace the existing ``path``, or None when it may: it is
    a folder, or not a file of the kind its suffix names (a tool writes only GIF, PNG and MP4
    files; their first bytes say what a file is, whatever its name)."""
    path = Path(path)
    if path.is_dir():
        return "it is a folder"
    signatures = SIGNATURES.get(path.suffix.lower())
    if signatures is None:
        return f"a {path.suffix or 'suffix-less'} file is nothing this tool writes"
    with path.open("rb") as handle:
        head = handle.read(12)
    start = head[4:] if path.suffix.lower() == ".mp4" else head
    if not any(start.startswith(signature) for signature in signatures):
        return f"it is no {path.suffix[1:].upper()} file (its first bytes say otherwise)"
    return None

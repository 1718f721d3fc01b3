"""What every command-line tool's parser shares: its help shows each option's default."""

from __future__ import annotations

import argparse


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

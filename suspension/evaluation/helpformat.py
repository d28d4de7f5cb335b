"""The ``--help`` layout of every ``suspension-eval`` subcommand.

Defaults are appended to a flag's help only where they say something: not when
the help already names its default (``(default: 3 on paper, 20 on field)``
would otherwise be followed by ``(default: None)``), and not for a default of
``None`` or ``False`` (an unset option, an unset switch). Prose paragraphs are
wrapped to the terminal; a paragraph of several lines (the examples, the
controller list) is kept as written.
"""

from __future__ import annotations

import argparse
import textwrap


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults shown where informative; prose wrapped, examples kept line by line."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text or action.default is None or action.default is False:
            return text
        return super()._get_help_string(action) or text

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        out = []
        for para in text.split("\n\n"):
            if "\n" in para:
                out.append("\n".join(indent + line for line in para.splitlines()))
            else:
                out.append(textwrap.fill(para, width, initial_indent=indent, subsequent_indent=indent))
        return "\n\n".join(out)

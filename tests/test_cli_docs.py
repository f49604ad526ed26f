"""The command line's records: the table of docs/cli.md lists every ``lsrc`` command once
with the options it really has, and no help text carries reST markup."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from lsrc_env.cli import build_parser

CLI_PAGE = Path(__file__).resolve().parents[1] / "docs" / "cli.md"
#: reST/Sphinx markup that reads as noise in a terminal.
MARKUP = re.compile(r"``|:(class|func|meth|mod|attr|data|ref|doc):`|\*\*|^\.\. ", re.M)


def commands(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()
             ) -> dict[str, argparse.ArgumentParser]:
    """``{"bench planners": parser, ...}``: every leaf command (one that takes options)."""
    out = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, child in action.choices.items():
                out.update(commands(child, (*prefix, name)))
    if not out and prefix:
        out[" ".join(prefix)] = parser
    return out


def doc_rows() -> dict[str, str]:
    """``{command: the synopsis in the first cell}`` of the "## Commands" table of
    docs/cli.md."""
    text = CLI_PAGE.read_text(encoding="utf-8")
    section = text.split("\n## Commands\n", 1)[1].split("\n## ", 1)[0]
    rows: dict[str, list[str]] = {}
    for line in section.splitlines():
        m = re.match(r"\| `lsrc ([a-z][a-z -]*?)(?: [\[-].*)?` \|", line)
        if m:
            synopsis = re.match(r"\| `([^`]*)`", line).group(1)
            rows.setdefault(m.group(1).strip(), []).append(synopsis)
    assert all(len(v) == 1 for v in rows.values()), {k: v for k, v in rows.items() if len(v) > 1}
    return {k: v[0] for k, v in rows.items()}


def options(parser: argparse.ArgumentParser) -> set[str]:
    return {o for a in parser._actions for o in a.option_strings
            if o.startswith("--") and o != "--help"}


def test_doc_table_lists_every_command_once():
    assert set(doc_rows()) == set(commands(build_parser()))


@pytest.mark.parametrize("command", sorted(commands(build_parser())))
def test_doc_row_has_the_commands_options_as_they_are(command):
    parser = commands(build_parser())[command]
    row = doc_rows()[command]
    assert set(re.findall(r"--[a-z0-9][a-z0-9-]*", row)) == options(parser), row
    # Required options are written bare, the others inside brackets.
    bare = row
    while "[" in bare:
        bare = re.sub(r"\[[^\[\]]*\]", "", bare)
    required = {o for a in parser._actions if a.required for o in a.option_strings
                if o.startswith("--")}
    assert set(re.findall(r"--[a-z0-9][a-z0-9-]*", bare)) == required, row


def test_no_help_text_carries_rest_markup():
    top = build_parser()
    helps = {"lsrc": top.format_help()}
    for action in top._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps["bench"] = action.choices["bench"].format_help()
    helps.update({name: p.format_help() for name, p in commands(top).items()})
    assert len(helps) >= 12
    for name, text in helps.items():
        assert not MARKUP.search(text), (name, MARKUP.search(text).group(0))

"""``--out ''`` is refused, naming ``--out``, by every command that has the option (one
argparse type, cli/common.py ``out_option``): before, ``redyn export fmu --out ''`` fell
back to the default file name and ``redyn simulate --out ''`` wrote into the current
folder (``Path('') == Path('.')``)."""

from __future__ import annotations

import argparse

import pytest

from redyn.cli.app import build_parser, main


def _commands_with_out(parser, prefix=()):
    """(words of the subcommand, its parser) for every (sub)command with an --out option."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for word, sub in action.choices.items():
                yield from _commands_with_out(sub, prefix + (word,))
        elif "--out" in action.option_strings:
            yield prefix, action


COMMANDS = sorted({words for words, _ in _commands_with_out(build_parser())})


def test_every_out_option_uses_the_one_check():
    found = list(_commands_with_out(build_parser()))
    assert len(found) >= 15 and ("export", "fmu") in COMMANDS
    assert all(action.type.__name__ == "out_option" for _, action in found)


@pytest.mark.parametrize("words", COMMANDS, ids=" ".join)
@pytest.mark.parametrize("empty", ["", "  "])
def test_empty_out_is_refused(words, empty, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as e:
        main(list(words) + ["--out", empty])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "argument --out: needs a file or folder name" in err, err
    assert "Traceback" not in err and not any(tmp_path.iterdir())

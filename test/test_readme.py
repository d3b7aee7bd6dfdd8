"""README's command table: one example per verb of `eps-sim`, each a command line the CLI accepts,
naming files that exist; the quick ones run."""
from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from eps_sim.cli import build_parser
from helpers import run_python_m

REPO = Path(__file__).resolve().parents[1]
ROW = re.compile(r"^\| `([a-z][a-z0-9 ]*)` \| `(eps-sim [^`]+)` \|$")


def command_table() -> dict[str, str]:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Commands\n", 1)[1].split("\n## ", 1)[0]
    return {m.group(1): m.group(2) for line in section.splitlines() if (m := ROW.match(line))}


def verbs() -> set[str]:
    parser = build_parser()
    (sub,) = [a for a in parser._actions if a.dest == "command"]     # argparse keeps subparsers here
    out = set()
    for name, command in sub.choices.items():
        nested = [a for a in command._actions if getattr(a, "choices", None) and isinstance(a.choices, dict)]
        out |= {f"{name} {n}" for a in nested for n in a.choices} if nested else {name}
    return out


def test_the_table_has_one_example_of_every_verb():
    assert set(command_table()) == verbs()


@pytest.mark.parametrize("verb", sorted(command_table()))
def test_each_example_parses_and_names_existing_files(verb):
    argv = shlex.split(command_table()[verb])[1:]
    assert " ".join(argv[:len(verb.split())]) == verb
    args = build_parser().parse_args(argv)                 # argparse exits (a failure here) on a bad line
    assert callable(args.func)
    for word in argv:
        if word.startswith("config/"):
            assert (REPO / word).is_file(), word


@pytest.mark.parametrize("verb", ["batch", "stability"])
def test_the_quick_examples_run(verb, tmp_path):
    argv = shlex.split(command_table()[verb])[1:]
    argv[argv.index("--out") + 1] = str(tmp_path / "out")
    proc = run_python_m("eps_sim.cli", *argv, *(["--no-plots"] if verb == "stability" else []),
                        cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert any((tmp_path / "out").iterdir())

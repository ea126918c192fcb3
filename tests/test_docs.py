"""The documentation as a reader copies it: every Python block of docs/api.md runs as it is (on
tiny settings), and the README's list of the commands that take --team is the parser's."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from swarmjoco import api
from swarmjoco.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent
API_MD = ROOT / "docs" / "api.md"
TINY_CYCLES = 20


def python_blocks(path: Path) -> list[tuple[int, str]]:
    """(line number, code) of every ```python block of a Markdown file."""
    blocks, lines = [], path.read_text().splitlines()
    start = None
    for i, line in enumerate(lines):
        if start is None and line.strip() == "```python":
            start = i + 1
        elif start is not None and line.strip() == "```":
            blocks.append((start + 1, "\n".join(lines[start:i])))
            start = None
    assert start is None, f"{path.name}: a ```python block opened at line {start} is not closed"
    return blocks


class TinyEvaluator(api.Evaluator):
    """The docs' calls as written, on settings that take seconds: 2 trials of TINY_CYCLES
    cycles, one repetition of validation and postevaluation, this process only."""

    def __init__(self, seed: int = 0, trials: int = 12, config=None, workers: int = 1, **kw):
        config = {**(config or {}), "cycles": TINY_CYCLES}
        kw.pop("scheduler", None)
        super().__init__(seed, trials=2, config=config, workers=1, **kw)

    def validate(self, candidates, repeats: int = 4, cycles: int = 0) -> list[dict]:
        return super().validate(candidates, repeats=1, cycles=TINY_CYCLES)

    def postevaluate(self, candidates, repeats: int = 100, **options):
        return super().postevaluate(candidates, repeats=1, **{**options, "cycles": TINY_CYCLES})


BLOCKS = python_blocks(API_MD)


def test_api_md_has_its_blocks():
    assert len(BLOCKS) >= 4  # the first example, DEAP, cma and the project's optimisers


@pytest.mark.parametrize("line, code", BLOCKS, ids=[f"api.md:{n}" for n, _ in BLOCKS])
def test_every_python_block_of_api_md_runs_as_written(line, code, monkeypatch, capsys):
    # a block defines everything it uses: run alone, in a fresh namespace, as a script
    monkeypatch.setattr(api, "Evaluator", TinyEvaluator)
    compiled = compile(code, f"{API_MD.name}:{line}", "exec")
    exec(compiled, {"__name__": "__main__"})  # noqa: S102 - the documentation's own code


def _takes(parser: argparse.ArgumentParser, flag: str) -> bool:
    return any(flag in a.option_strings for a in parser._actions)


def _commands_with(flag: str) -> set[str]:
    """The top-level commands of which the command itself or a subcommand takes `flag`."""
    out = set()
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for name, parser in sub.choices.items():
        nested = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        parsers = [parser, *(p for a in nested for p in a.choices.values())]
        if any(_takes(p, flag) for p in parsers):
            out.add(name)
    return out


def test_the_readme_names_every_command_that_takes_team():
    readme = (ROOT / "README.md").read_text()
    found = re.search(r"\(`--team`, default `IR,IR,AL`\) on ([^;]+);", readme)
    assert found, "the README's sentence on --team moved: update this test"
    named = set(re.findall(r"`(\w+)`", found.group(1)))
    assert named == _commands_with("--team")


LINK = re.compile(r"\]\(([^)\s]+)\)")


def test_every_link_of_the_docs_to_a_file_of_the_repository_resolves():
    # a figure or file the docs link to is in the tree (docs/repository.md: what results/ keeps)
    broken = []
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for n, line in enumerate(page.read_text().splitlines(), 1):
            for target in LINK.findall(line):
                if "://" in target or target.startswith(("#", "mailto:")):
                    continue
                path = (page.parent / target.split("#")[0]).resolve()
                if not path.exists():
                    broken.append(f"{page.relative_to(ROOT)}:{n}: {target}")
    assert not broken, "links to files not in the tree:\n" + "\n".join(broken)

"""The manual's generated reference pages match the code they are generated from."""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import re
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

REPO = Path(__file__).resolve().parents[1]


def _generator() -> ModuleType:
    path = REPO / "scripts" / "generate_cli_docs.py"
    spec = importlib.util.spec_from_file_location("generate_cli_docs", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_cli_reference_is_what_the_parsers_give() -> None:
    """docs/reference/cli.md is scripts/generate_cli_docs.py's output for today's parsers."""
    generated = _generator().cli_markdown()
    assert (REPO / "docs" / "reference" / "cli.md").read_text() == generated, (
        "docs/reference/cli.md is stale: run python3 scripts/generate_cli_docs.py"
    )
    out = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "generate_cli_docs.py"), "--check"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert out.returncode == 0, out.stderr


def test_every_option_of_every_command_is_in_the_cli_reference() -> None:
    """Each option string of each (sub)command's parser appears in its own section."""
    gen = _generator()
    text = (REPO / "docs" / "reference" / "cli.md").read_text()
    for name, module in gen.commands().items():
        parser = importlib.import_module(module).build_parser()
        stack = [(name, parser)]
        while stack:
            title, p = stack.pop()
            section = text.split(f"`{title}`\n", 1)[1].split("\n#", 1)[0]
            for action in p._actions:
                if isinstance(action, argparse._HelpAction):
                    continue
                for flag in action.option_strings:
                    assert f"`{flag}`" in section, f"{title}: {flag} missing from cli.md"
            sub = gen._subparsers(p)
            if sub is not None:
                stack.extend((f"{title} {n}", sp) for n, sp in sub.choices.items())


def test_the_check_fails_on_a_stale_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """--check exits 1 when the file differs (here: one option renamed in a copy)."""
    gen = _generator()
    stale = tmp_path / "cli.md"
    stale.write_text(gen.cli_markdown().replace("| `--debug` |", "| `--debugging` |", 1))
    monkeypatch.setattr(gen, "DOC", stale)
    assert gen.main(["--check"]) == 1
    assert gen.main([]) == 0
    assert stale.read_text() == gen.cli_markdown()
    assert gen.main(["--check"]) == 0


LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
HEADING = re.compile(r"^#{1,6} (.+?)\s*$", re.M)


def _slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to dashes."""
    text = re.sub(r"[`*_]|<[^>]+>", "", heading).strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = path.read_text(encoding="utf-8")
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    found = {_slug(h) for h in HEADING.findall(text)}
    return found | set(re.findall(r'<a id="([^"]+)"', text))


def _pages() -> list[Path]:
    return [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md"))]


def test_every_link_in_the_manual_points_at_something_that_exists() -> None:
    """Relative links in README.md and docs/ name files that exist, and headings in them."""
    broken = []
    for page in _pages():
        text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)
        for target in LINK.findall(text):
            if re.match(r"[a-z]+:", target):
                continue  # http(s), mailto
            path, _, anchor = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            if not dest.exists():
                broken.append(f"{page.relative_to(REPO)}: {target} (no such file)")
            elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
                broken.append(f"{page.relative_to(REPO)}: {target} (no such heading)")
    assert not broken, "\n".join(broken)


def test_every_study_names_its_commit_and_command() -> None:
    """docs/studies/YYYY-MM-DD-name.md, each saying the commit it was measured on and how."""
    studies = sorted((REPO / "docs" / "studies").glob("*.md"))
    assert studies
    for study in studies:
        assert re.fullmatch(r"\d{4}-\d{2}-\d{2}-[a-z0-9-]+\.md", study.name), study.name
        head = study.read_text(encoding="utf-8")[:3000]
        assert re.search(r"commit `[0-9a-f]{7,40}`", head), f"{study.name}: no commit"
        assert re.search(r"(?i)reproduce|## Commands", head), f"{study.name}: no command"


def test_no_machine_or_session_remarks_outside_the_studies() -> None:
    """The README, the guides and the reference carry facts, not a lab notebook."""
    notebook = re.compile(
        r"(?i)\b(2|two)[- ](cores?|vcpus?)\b|load average|this session|this machine"
        r"|\d+ (tests )?passed|shared with other|other helpers"
    )
    pages = [REPO / "README.md", *(REPO / "docs" / "guides").glob("*.md")]
    pages += (REPO / "docs" / "reference").glob("*.md")
    found = [
        f"{p.relative_to(REPO)}:{n}: {line.strip()}"
        for p in pages
        for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
        if notebook.search(line)
    ]
    assert not found, "\n".join(found)

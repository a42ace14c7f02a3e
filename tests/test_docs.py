"""The documentation stays true to the code and to itself:

- docs/config.md is exactly what `python -m slamcore.config.reference` prints, and every key
  has a description;
- every relative link in README.md, CONTRIBUTING.md and docs/**/*.md points at a file of the
  checkout, and a `#anchor` at a heading of that file (GitHub's slugs);
- every place in the code that cites a documentation heading, spelled as the path of the page
  then the heading in double quotes (docs/design.md "Design notes"), cites one that exists,
  and no code names the README in any other spelling;
- docs/cli.md has a section for every command and names every option.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import typer.main

from slamcore.config.reference import all_keys, config_markdown

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
DOC_FILES = sorted([ROOT / "README.md", ROOT / "CONTRIBUTING.md", *DOCS.rglob("*.md")])
CODE_DIRS = ("slamcore", "cli", "benchmarks", "tests", "scripts", ".ci")
CODE_SUFFIXES = {".py", ".sh", ".toml", ".cpp", ""}

_FENCE = re.compile(r"^\s*(```|~~~)")
_HEADING = re.compile(r"^(#{1,6})\s+(.+?)\s*#*\s*$")
_CODE_SPAN = re.compile(r"`+[^`\n]*`+")
_LINK = re.compile(r"\[(?:[^\[\]]|\[[^\]]*\])*\]\(([^)\s]+)\)")
#: A citation: the page's path, then the heading in double quotes (it may wrap over lines).
_CITATION = re.compile(r"\b((?:docs/[\w./-]+|README|CONTRIBUTING)\.md)[,:]?\s+\"([^\"]+)\"")
_DOC_PATH = re.compile(r"\bdocs/[\w./-]+\.md\b")
_OLD_README = re.compile(r"\bREADME\b(?!\.md)")


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: the text of links kept, lower-case, punctuation other
    than '-' and '_' dropped, spaces to '-'."""
    text = re.sub(r"\[((?:[^\[\]]|\[[^\]]*\])*)\]\([^)]*\)", r"\1", heading)
    text = re.sub(r"[^\w\- ]", "", text.strip().lower())
    return text.replace(" ", "-")


def _prose_lines(path: Path) -> list[tuple[int, str]]:
    """(line number, text) of the lines outside fenced code blocks."""
    out, fenced = [], False
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if _FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            out.append((number, line))
    return out


def anchors(path: Path) -> set[str]:
    """The anchors of a Markdown file's headings (repeats get -1, -2, ... as on GitHub)."""
    seen: dict[str, int] = {}
    found = set()
    for _number, line in _prose_lines(path):
        m = _HEADING.match(line)
        if not m:
            continue
        base = slug(m.group(2))
        n = seen.get(base, 0)
        seen[base] = n + 1
        found.add(base if n == 0 else f"{base}-{n}")
    return found


def broken_links(path: Path) -> list[str]:
    """`file:line: target (why)` for each relative link of `path` that points nowhere."""
    problems = []
    for number, line in _prose_lines(path):
        for target in _LINK.findall(_CODE_SPAN.sub("", line)):
            if re.match(r"^[a-z]+:", target):  # https:, mailto:
                continue
            file_part, _, anchor = target.partition("#")
            dest = (path.parent / file_part).resolve() if file_part else path
            where = f"{path.relative_to(ROOT)}:{number}: {target}"
            if ROOT.resolve() not in (dest, *dest.parents):
                problems.append(f"{where} (outside the checkout)")
            elif not dest.exists():
                problems.append(f"{where} (no such file)")
            elif anchor and (dest.suffix != ".md" or anchor not in anchors(dest)):
                problems.append(f"{where} (no heading with this anchor)")
    return problems


def _code_files() -> list[Path]:
    files = []
    for folder in CODE_DIRS:
        for path in sorted((ROOT / folder).rglob("*")):
            if (path.is_file() and path.suffix in CODE_SUFFIXES and "__pycache__" not in path.parts
                    and path.resolve() != Path(__file__).resolve()):
                files.append(path)
    return files


def citations(text: str) -> list[tuple[str, str]]:
    """(page path, heading) of every citation in a source text; a heading that wraps over
    lines is joined with single spaces, comment markers (`#`, `#:`) dropped."""
    out = []
    for page, heading in _CITATION.findall(text):
        joined = re.sub(r"\s*\n\s*(?:#:?\s*)?", " ", heading).strip()
        out.append((page, joined))
    return out


def test_config_md_is_what_the_generator_writes() -> None:
    path = DOCS / "config.md"
    assert path.exists(), "docs/config.md is missing: python -m slamcore.config.reference --write"
    assert path.read_text(encoding="utf-8") == config_markdown(), (
        "docs/config.md is stale: run `python -m slamcore.config.reference --write`")


def test_every_config_key_has_a_description() -> None:
    missing = [k.dotted for k in all_keys() if not k.description]
    assert missing == [], ("give these keys a `#:` comment (or one beside the field) in "
                           f"slamcore/config/sections.py: {missing}")


@pytest.mark.parametrize("path", DOC_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_points_at_a_file_and_heading(path: Path) -> None:
    assert path.exists(), path
    assert broken_links(path) == []


def test_code_cites_only_headings_that_exist() -> None:
    dangling, named_wrongly, missing_pages = [], [], []
    for path in _code_files():
        text = path.read_text(encoding="utf-8", errors="replace")
        rel = path.relative_to(ROOT)
        for page, heading in citations(text):
            target = ROOT / page
            if not target.exists() or slug(heading) not in anchors(target):
                dangling.append(f'{rel}: {page} "{heading}"')
        missing_pages += [f"{rel}: {p}" for p in _DOC_PATH.findall(text) if not (ROOT / p).exists()]
        named_wrongly += [f"{rel}:{text.count(chr(10), 0, m.start()) + 1}"
                          for m in _OLD_README.finditer(text)]
    assert dangling == [], "these citations name a heading that does not exist"
    assert missing_pages == [], "these documentation pages do not exist"
    assert named_wrongly == [], ('cite the README as README.md "Heading" (or the docs page that '
                                 "holds the text now)")


def test_the_citation_parser_reads_wrapped_headings_and_finds_dangling_ones() -> None:
    text = ('# see docs/design.md "Why the presets are set\n#     so", and README.md "Quick '
            'start"\n""" docs/design.md "No such heading" """')
    found = citations(text)
    assert found == [("docs/design.md", "Why the presets are set so"),
                     ("README.md", "Quick start"), ("docs/design.md", "No such heading")]
    assert slug(found[0][1]) in anchors(DOCS / "design.md")
    assert slug(found[2][1]) not in anchors(DOCS / "design.md")


def test_slugs_follow_github() -> None:
    assert slug("Ctrl-C, resume and --force") == "ctrl-c-resume-and---force"
    assert slug("`coslam`, Co-SLAM's protocol") == "coslam-co-slams-protocol"
    assert slug("Table 7.1 (reproduced)") == "table-71-reproduced"
    assert slug("The [store](x.md) itself") == "the-store-itself"


def test_cli_md_names_every_command_and_option() -> None:
    from cli.app import app

    text = (DOCS / "cli.md").read_text(encoding="utf-8")
    group = typer.main.get_command(app)  # typer's own (vendored) click objects
    missing = [opt for p in group.params if p.param_type_name == "option"
               for opt in p.opts if opt.startswith("--") and opt not in text]
    for name, command in group.commands.items():  # type: ignore[attr-defined]
        head = f"### slam {name}\n"
        assert head in text, f"docs/cli.md has no section {head.strip()!r}"
        section = text.split(head, 1)[1].split("\n### ", 1)[0]
        for param in command.params:
            if param.param_type_name == "option":
                missing += [f"slam {name} {opt}" for opt in (*param.opts, *param.secondary_opts)
                            if opt.startswith("--") and opt != "--help" and opt not in section]
    assert missing == [], "document these options in docs/cli.md"

"""The README and docs/ are a closed set of pages: every relative Markdown link and
image resolves to a file inside the repository (and a ``#fragment`` to a heading of
the page it names), nothing links outside the repository, and the README stays a
short front door (150-260 lines).

The checker is tried on pages written to a temporary folder first, so a broken link,
a missing anchor and an outside link are each shown to fail it.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README_LINES = (150, 260)

FENCE = re.compile(r'^\s*(```|~~~)')
CODE_SPAN = re.compile(r'`+[^`]*`+')
INLINE_LINK = re.compile(r'!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]*)>?(?:\s+"[^"]*")?\s*\)')
REFERENCE_DEF = re.compile(r'^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$')
HEADING = re.compile(r'^\s{0,3}(#{1,6})\s+(.*?)\s*#*\s*$')
SCHEME = re.compile(r'^[A-Za-z][A-Za-z0-9+.-]*:')


def prose_lines(text: str):
    """(line number, line) outside fenced code blocks."""
    fenced = False
    for number, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            yield number, line


def slug(heading: str) -> str:
    """The anchor GitHub gives a heading: markup dropped, lower case, punctuation
    removed, spaces as hyphens."""
    text = re.sub(r'!?\[([^\]]*)\]\([^)]*\)', r'\1', heading)     # a link keeps its text
    text = text.replace('`', '').replace('*', '')
    text = re.sub(r'[^\w\- ]', '', text.strip().lower())
    return text.replace(' ', '-')


def anchors(page: Path) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    for _, line in prose_lines(page.read_text(encoding='utf-8')):
        m = HEADING.match(line)
        if not m:
            continue
        base = slug(m.group(2))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f'{base}-{n}')
    return out


def links(page: Path):
    """(line number, target) of every inline link, image and reference definition."""
    for number, line in prose_lines(page.read_text(encoding='utf-8')):
        m = REFERENCE_DEF.match(line)
        if m:
            yield number, m.group(1)
            continue
        for m in INLINE_LINK.finditer(CODE_SPAN.sub('', line)):
            yield number, m.group(1)


def problems(page: Path, root: Path) -> list[str]:
    """What is wrong with the links of one page, one line each."""
    out = []
    root = root.resolve()
    for number, target in links(page):
        where = f'{page.relative_to(root)}:{number}: {target!r}'
        if not target:
            out.append(f'{where}: empty link')
            continue
        if SCHEME.match(target) or target.startswith('//'):
            out.append(f'{where}: links outside the repository')
            continue
        if target.startswith('/'):
            out.append(f'{where}: absolute path; link relative to the page')
            continue
        path_part, _, fragment = target.partition('#')
        dest = (page.parent / path_part).resolve() if path_part else page.resolve()
        if dest != root and root not in dest.parents:
            out.append(f'{where}: points outside the repository')
            continue
        if not dest.exists():
            out.append(f'{where}: no such file')
            continue
        if fragment:
            if dest.suffix != '.md' or dest.is_dir():
                out.append(f'{where}: an anchor into a file that is not Markdown')
            elif fragment not in anchors(dest):
                out.append(f'{where}: no heading #{fragment} in {dest.relative_to(root)}')
    if '../shared' in page.read_text(encoding='utf-8'):
        out.append(f'{page.relative_to(root)}: mentions ../shared, which is not in the repository')
    return out


def pages(root: Path) -> list[Path]:
    return [root / 'README.md'] + sorted((root / 'docs').glob('*.md'))


# ---------------------------------------------------------------- the checker itself
def test_checker_finds_broken_links(tmp_path):
    (tmp_path / 'docs').mkdir()
    (tmp_path / 'docs' / 'a.md').write_text('# Page A\n\n## Energy over the wire\n\ntext\n')
    (tmp_path / 'README.md').write_text(
        '# Front\n\n'
        '[good](docs/a.md) [good anchor](docs/a.md#energy-over-the-wire) [self](#front)\n'
        '[missing file](docs/b.md)\n'
        '[missing anchor](docs/a.md#nowhere)\n'
        '[outside](https://example.org/x)\n'
        '[escape](../elsewhere/README.md)\n'
        '![missing image](docs/img/none.png)\n'
        '`[in code](nowhere.md)` is not a link\n'
        '```\n[in a fence](nowhere.md)\n```\n'
        '[ref]: ../shared/thesis/x.txt\n')
    found = problems(tmp_path / 'README.md', tmp_path)
    assert len(found) == 7, found
    for needle in ('docs/b.md', '#nowhere', 'example.org', 'elsewhere', 'none.png', '../shared/thesis'):
        assert any(needle in p for p in found), (needle, found)
    assert not any('energy-over-the-wire' in p or "'#front'" in p for p in found)
    assert not problems(tmp_path / 'docs' / 'a.md', tmp_path)


def test_slugs_follow_github():
    assert slug('3-D transport') == '3-d-transport'
    assert slug('Reading `summary.json`') == 'reading-summaryjson'
    assert slug('To change X, edit Y') == 'to-change-x-edit-y'
    assert slug('Deviations from the thesis, and why') == 'deviations-from-the-thesis-and-why'


# ---------------------------------------------------------------- the repository's pages
@pytest.mark.parametrize('page', pages(ROOT), ids=lambda p: str(p.relative_to(ROOT)))
def test_links_resolve_inside_the_repository(page):
    assert page.exists(), page
    assert not problems(page, ROOT)


def test_docs_pages_are_linked_from_readme():
    linked = {(ROOT / t.partition('#')[0]).resolve() for _, t in links(ROOT / 'README.md')}
    unlinked = [p.name for p in sorted((ROOT / 'docs').glob('*.md')) if p.resolve() not in linked]
    assert not unlinked, f'docs pages the README does not link: {unlinked}'


def test_readme_is_a_short_front_door():
    n = len((ROOT / 'README.md').read_text(encoding='utf-8').splitlines())
    assert README_LINES[0] <= n <= README_LINES[1], f'README.md has {n} lines, want {README_LINES}'

"""The README and docs/: every relative link and image resolves, and the README stays short."""

from pathlib import Path
import re

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
PAGES = [REPO_ROOT / 'README.md'] + sorted((REPO_ROOT / 'docs').glob('*.md'))
# [text](target) and ![alt](target), the target up to whitespace or ')'.
LINK = re.compile(r'!?\[[^\]]*\]\(([^)\s]+)\)')
FENCE = re.compile(r'^(```|~~~).*?^\1', re.MULTILINE | re.DOTALL)


def links(page):
    """Return the link targets of a page, outside code blocks."""
    return LINK.findall(FENCE.sub('', page.read_text(encoding='utf-8')))


def anchors(page):
    """Return the anchors of a page's headings, as GitHub makes them."""
    found = set()
    for line in FENCE.sub('', page.read_text(encoding='utf-8')).splitlines():
        heading = re.match(r'#{1,6} (.*)', line)
        if heading:
            slug = re.sub(r'[^\w\- ]', '', heading.group(1).strip().lower()).replace(' ', '-')
            found.add(slug)
    return found


def test_the_pages_exist():
    names = {p.relative_to(REPO_ROOT).as_posix() for p in PAGES}
    assert {'README.md', 'docs/interfaces.md', 'docs/sessions.md', 'docs/paper.md',
            'docs/benchmarks.md', 'docs/development.md', 'docs/architecture.md'} <= names


@pytest.mark.parametrize('page', PAGES, ids=lambda p: p.relative_to(REPO_ROOT).as_posix())
def test_every_relative_link_and_image_resolves(page):
    broken = []
    for target in links(page):
        if re.match(r'[a-z][a-z0-9+.-]*:', target):     # https:, mailto:, ...
            continue
        path, _, anchor = target.partition('#')
        file = (page.parent / path).resolve() if path else page
        if not file.exists():
            broken.append(f'{target}: no such file')
        elif anchor and file.suffix == '.md' and anchor not in anchors(file):
            broken.append(f'{target}: no heading #{anchor}')
    assert not broken, f'{page.name}: {broken}'


def test_anchor_rule_is_githubs():
    # Worked out by hand from GitHub's rule: lower case, punctuation dropped, spaces to '-'.
    page = REPO_ROOT / 'README.md'
    assert 'the-papers-studies-stickslip' in anchors(page)
    assert 'install-the-venv-route-and-the-ros-route' in anchors(page)


def test_readme_is_at_most_15_kb():
    assert (REPO_ROOT / 'README.md').stat().st_size <= 15 * 1024


def test_readme_keeps_the_two_commands_and_links_every_docs_page():
    text = (REPO_ROOT / 'README.md').read_text(encoding='utf-8')
    assert 'make run ' in text and 'make test ' in text
    linked = {Path(t.partition('#')[0]).name for t in links(REPO_ROOT / 'README.md')}
    pages = {'interfaces.md', 'sessions.md', 'paper.md', 'benchmarks.md', 'development.md',
             'architecture.md'}
    assert pages <= linked, f'docs pages the README does not link: {pages - linked}'

"""The README's and docs' relative links resolve to files inside the repository (a clone has no ../shared),
and their #anchors to headings of the linked page."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", *sorted((REPO / "doc").glob("*.md"))]
#: Inline links and images ``[text](target "title")`` and reference definitions ``[label]: target``.
_INLINE = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_REFERENCE = re.compile(r"^\s{0,3}\[[^\]]+\]:\s+<?(\S+?)>?(?:\s+\"[^\"]*\")?\s*$", re.MULTILINE)
_FENCE = re.compile(r"^(```|~~~).*?^\1", re.MULTILINE | re.DOTALL)
_CODE_SPAN = re.compile(r"(`+).+?\1", re.DOTALL)


def _prose(text: str) -> str:
    """``text`` without fenced code blocks and code spans, where brackets are not links."""
    return _CODE_SPAN.sub("", _FENCE.sub("", text))


def links(page: Path) -> list[str]:
    prose = _prose(page.read_text())
    return _INLINE.findall(prose) + _REFERENCE.findall(prose)


def anchors(page: Path) -> set[str]:
    """GitHub's heading anchors of a Markdown page: lower case, punctuation dropped, spaces as ``-``."""
    found: set[str] = set()
    for heading in re.findall(r"^#{1,6}\s+(.+?)\s*#*\s*$", _FENCE.sub("", page.read_text()), re.MULTILINE):
        slug = re.sub(r"[^\w\- ]", "", heading.replace("`", "").lower()).replace(" ", "-")
        candidate, n = slug, 0
        while candidate in found:
            n += 1
            candidate = f"{slug}-{n}"
        found.add(candidate)
    return found


def _relative(target: str) -> bool:
    return not re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target) and not target.startswith("#")


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(REPO)) for p in PAGES])
def test_relative_links_stay_in_the_repository_and_resolve(page):
    bad = []
    for target in links(page):
        if not _relative(target):
            if target.startswith("#") and target[1:] not in anchors(page):
                bad.append(f"{target}: no such heading in {page.name}")
            continue
        path_part, _, anchor = target.partition("#")
        resolved = (page.parent / path_part).resolve()
        if resolved != REPO and REPO not in resolved.parents:
            bad.append(f"{target}: leaves the repository ({resolved})")
        elif not resolved.exists():
            bad.append(f"{target}: no such file")
        elif anchor and resolved.suffix == ".md" and anchor not in anchors(resolved):
            bad.append(f"{target}: no heading #{anchor} in {resolved.relative_to(REPO)}")
    assert not bad, f"{page.relative_to(REPO)}: " + "; ".join(bad)


def test_the_model_document_is_in_the_repository_and_linked():
    assert (REPO / "doc" / "model.md").is_file()
    assert "doc/model.md" in links(REPO / "README.md")
    assert "model.md" in links(REPO / "doc" / "ros.md")


def test_the_link_finder_sees_what_leaves_and_skips_code():
    """Guard against a vacuous test: a ../ link is found, code is not."""
    text = "see [the model](../shared/MODEL.md#x) and `[a](b)`\n```\n[c](d)\n```\n[ref]: ../out.md\n"
    prose = _prose(text)
    assert _INLINE.findall(prose) == ["../shared/MODEL.md#x"] and _REFERENCE.findall(prose) == ["../out.md"]
    assert "radio-model-at-one-time-step" in anchors(REPO / "doc" / "model.md")

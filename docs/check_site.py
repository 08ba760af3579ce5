"""Link and image check of built HTML (the site, a `blh-rs paper` report): every internal
link points at an existing file and, with a #fragment, at an existing id there; every
image is present. External links (http, https, mailto) are not fetched.

Usage: python docs/check_site.py DIR [DIR ...]   (exit 1 listing what is broken)
"""

from __future__ import annotations

import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit


class _Page(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.links: list[str] = []
        self.images: list[str] = []
        self.ids: set[str] = set()

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("id", "name"):
            if a.get(key):
                self.ids.add(a[key])
        if tag == "a" and a.get("href"):
            self.links.append(a["href"])
        if tag in ("img", "source") and a.get("src"):
            self.images.append(a["src"])
        if tag == "link" and a.get("rel") == "stylesheet" and a.get("href"):
            self.links.append(a["href"])


def _parse(path: Path) -> _Page:
    page = _Page()
    page.feed(path.read_text(errors="replace"))
    return page


def check(root: Path) -> list[str]:
    # the theme's Jinja templates copied into _static are not pages
    pages = {p.resolve(): _parse(p) for p in root.rglob("*.html") if "_static" not in p.parts}
    if not pages:
        return [f"{root}: no HTML pages"]
    problems = []
    for path, page in pages.items():
        for kind, refs in (("link", page.links), ("image", page.images)):
            for ref in refs:
                url = urlsplit(ref)
                if url.scheme or url.netloc or ref.startswith(("mailto:", "javascript:", "data:")):
                    continue
                target = path if not url.path else (path.parent / unquote(url.path)).resolve()
                if target.is_dir():
                    target = target / "index.html"
                if not target.exists():
                    problems.append(f"{path.relative_to(root.resolve())}: broken {kind} {ref}")
                elif kind == "link" and url.fragment and target.suffix == ".html":
                    ids = pages[target].ids if target in pages else _parse(target).ids
                    if unquote(url.fragment) not in ids:
                        problems.append(
                            f"{path.relative_to(root.resolve())}: no #{url.fragment} in {url.path or 'itself'}"
                        )
    return problems


def main(argv: list[str]) -> int:
    problems = [p for d in argv for p in check(Path(d))]
    n_pages = sum(1 for d in argv for p in Path(d).rglob("*.html") if "_static" not in p.parts)
    print("\n".join(problems) if problems else f"{n_pages} pages: every internal link and image resolves")
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))

"""Reading report HTML in tests: visible text, every URL-bearing attribute and CSS url()."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from html.parser import HTMLParser

URL_ATTRS = {
    "src",
    "href",
    "srcset",
    "action",
    "formaction",
    "data",
    "poster",
    "background",
    "xlink:href",
    "ping",
}
CSS_URL = re.compile(r"url\(\s*(['\"]?)(.*?)\1\s*\)|@import\s+(['\"])(.*?)\3", re.I | re.S)
SKIP_TEXT = {"style", "script", "code"}


@dataclass
class Parsed:
    tags: list[str] = field(default_factory=list)
    urls: list[tuple[str, str, str]] = field(default_factory=list)  # (tag, attr, value)
    css: list[str] = field(default_factory=list)
    text: list[str] = field(default_factory=list)  # visible text outside code and quotes
    quoted: list[str] = field(default_factory=list)  # text inside <q data-quote> and <code>
    meta: list[dict[str, str]] = field(default_factory=list)
    attrs: list[tuple[str, dict[str, str]]] = field(default_factory=list)


class _Parser(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.out = Parsed()
        self.stack: list[tuple[str, bool]] = []

    def _quoting(self) -> bool:
        return any(q for _, q in self.stack)

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: v or "" for k, v in attrs}
        self.out.tags.append(tag)
        self.out.attrs.append((tag, a))
        for k, v in a.items():
            if k in URL_ATTRS:
                self.out.urls.append((tag, k, v))
            if k == "style":
                self.out.css.append(v)
        if tag == "meta":
            self.out.meta.append(a)
        if tag not in ("meta", "img", "br", "link", "input", "hr"):
            quote = tag in SKIP_TEXT or (tag == "q" and "data-quote" in a)
            self.stack.append((tag, quote))

    def handle_endtag(self, tag: str) -> None:
        for i in range(len(self.stack) - 1, -1, -1):
            if self.stack[i][0] == tag:
                del self.stack[i:]
                break

    def handle_data(self, data: str) -> None:
        top = self.stack[-1][0] if self.stack else ""
        if top == "style":
            self.out.css.append(data)
        elif self._quoting():
            self.out.quoted.append(data)
        else:
            self.out.text.append(data)


def parse(html: str) -> Parsed:
    p = _Parser()
    p.feed(html)
    p.close()
    return p.out


def css_urls(css: str) -> list[str]:
    return [m.group(2) if m.group(2) is not None else m.group(4) for m in CSS_URL.finditer(css)]


def visible_text(html: str) -> str:
    return " ".join(" ".join(parse(html).text).split())

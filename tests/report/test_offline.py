"""A report is one self-contained file: nothing in it can make the browser fetch anything."""

from __future__ import annotations

import re

from abfcert.report import MAX_REPORT_BYTES
from tests.report.htmltext import css_urls, parse

ALLOWED = re.compile(r"^(data:image/png;base64,[A-Za-z0-9+/=]+|#[A-Za-z0-9_-]+)$")


def test_no_external_url_in_src_href_or_css(all_reports):
    for name, r in all_reports.items():
        p = parse(r.html)
        assert p.urls, name  # the figures are there, as data URIs
        for tag, attr, value in p.urls:
            assert ALLOWED.match(value), f"{name}: <{tag} {attr}={value[:80]!r}>"
        for css in p.css:
            assert css_urls(css) == [], f"{name}: url() or @import in CSS"
        assert "url(" not in "".join(p.css).lower()


def test_no_scripts_frames_links_or_refresh(all_reports):
    for name, r in all_reports.items():
        p = parse(r.html)
        assert not set(p.tags) & {"script", "iframe", "object", "embed", "link", "base", "form"}, (
            name
        )
        assert not any(m.get("http-equiv", "").lower() == "refresh" for m in p.meta), name
        assert not any(k.startswith("on") for _, a in p.attrs for k in a), f"{name}: event handler"


def test_content_security_policy_forbids_fetches(all_reports):
    for name, r in all_reports.items():
        csp = [
            m["content"]
            for m in parse(r.html).meta
            if m.get("http-equiv", "").lower() == "content-security-policy"
        ]
        assert csp and "default-src 'none'" in csp[0] and "img-src data:" in csp[0], name


def test_size_and_info(all_reports):
    for name, r in all_reports.items():
        assert r.info.size_bytes == len(r.html.encode()) < MAX_REPORT_BYTES, name
        assert r.info.path.is_file()

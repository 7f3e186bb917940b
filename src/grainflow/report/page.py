"""The HTML page of a report: one file, its style, plotly.js and every figure inside it."""

from __future__ import annotations

from collections.abc import Sequence
from html import escape

__all__ = ["STYLE", "page"]

STYLE = """
body { font: 15px/1.45 system-ui, sans-serif; color: #222; margin: 0 auto; max-width: 1180px;
       padding: 0 24px 48px; }
h1 { font-size: 1.6em; margin: 24px 0 4px; }
h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; padding-bottom: 3px; margin-top: 32px; }
h3 { font-size: 1.05em; margin: 18px 0 6px; }
nav a { margin-right: 14px; }
table { border-collapse: collapse; font-size: 0.92em; margin: 8px 0; }
th, td { border: 1px solid #ddd; padding: 3px 9px; text-align: right; }
td:first-child, th:first-child { text-align: left; }
thead th { background: #f3f3f3; }
pre { background: #f7f7f7; border: 1px solid #e3e3e3; padding: 8px 10px; overflow-x: auto;
      font-size: 0.85em; }
figure { margin: 14px 0; }
figure img { max-width: 100%; border: 1px solid #eee; }
figcaption, .note { color: #666; font-size: 0.9em; }
.meta { color: #555; margin: 0 0 8px; }
.view { border: 1px solid #e3e3e3; margin: 10px 0; }
"""


def _section(anchor: str, title: str, body: str) -> str:
    return f'<section id="{anchor}"><h2>{escape(title)}</h2>{body}</section>'


def page(title: str, meta: Sequence[str], parts: Sequence[tuple[str, str, str]],
         plotly_js: str) -> str:
    """The whole page: ``title``, lines of ``meta`` under it, the sections ``parts``
    (``(anchor, heading, html)``) with a table of contents, and plotly.js inlined once."""
    links = " ".join(f'<a href="#{a}">{escape(h)}</a>' for a, h, _ in parts)
    body = "".join(_section(a, h, html) for a, h, html in parts)
    lines = "".join(f'<p class="meta">{escape(m)}</p>' for m in meta)
    # "</script" inside the inlined library would end its element early
    script = plotly_js.replace("</script", "<\\/script")
    return (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        f"<title>{escape(title)}</title>"
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
        f"<style>{STYLE}</style><script>{script}</script></head>\n<body>"
        f"<h1>{escape(title)}</h1>{lines}<nav>{links}</nav>{body}</body></html>\n"
    )

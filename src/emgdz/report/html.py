"""``report.html``: the markdown report as one self-contained page (PNG figures inlined)."""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path


def to_html(markdown_text: str, run_path=None) -> str:
    """A self-contained HTML page of the report: PNG figures inlined as data URIs (the PDF
    links stay relative). Uses ``markdown-it-py`` (a dependency of the CLI's ``rich``).

    Parameters
    ----------
    markdown_text : str
        The report's markdown; its first line (less leading ``#``) is the page title.
    run_path : path-like, optional
        The run directory the ``figures/*.png`` references are relative to; ``None``
        (default) inlines nothing. A reference whose file is missing stays a link.

    Returns
    -------
    str
        The HTML page.
    """
    from markdown_it import MarkdownIt  # lazy: markdown_it (importing this module does not load it)

    md = MarkdownIt("commonmark", {"html": True}).enable("table")
    body = md.render(markdown_text)
    if run_path is not None:
        def inline(m: re.Match) -> str:
            p = Path(run_path) / html.unescape(m.group(1))
            if not p.is_file():
                return m.group(0)
            data = base64.b64encode(p.read_bytes()).decode()
            return f'src="data:image/png;base64,{data}"'

        body = re.sub(r'src="(figures/[^"]+\.png)"', inline, body)
    title = markdown_text.splitlines()[0].lstrip("# ").strip() if markdown_text else "report"
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{_CSS}</style></head>\n<body>\n"
            f"{body}</body></html>\n")


_CSS = ("body{font-family:system-ui,sans-serif;max-width:60rem;margin:2rem auto;"
        "padding:0 1rem;line-height:1.45;color:#222}table{border-collapse:collapse;"
        "margin:1rem 0;font-size:.85rem}th,td{border:1px solid #ccc;padding:.2rem .45rem;"
        "text-align:left}th{background:#f3f3f3}img{max-width:100%}code{background:#f5f5f5;"
        "padding:0 .2rem}em{color:#444}")


__all__ = ["to_html"]

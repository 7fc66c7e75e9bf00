"""A tiny document model written out as Markdown and as self-contained HTML.

The report is built once as a list of blocks and rendered twice, so that
``report.md`` and ``report.html`` always say the same thing. Text may use
two inline marks, ```code``` and ``*emphasis*``; everything else is escaped.
The HTML embeds every figure as a base64 PNG, so the one file can be mailed.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Document"]

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; max-width: 1180px;
       margin: 2em auto; padding: 0 1em; color: #222; line-height: 1.45; }
h1 { border-bottom: 2px solid #1f5fa8; padding-bottom: .2em; }
h2 { margin-top: 1.8em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.92em; }
th, td { border: 1px solid #bbb; padding: .3em .6em; text-align: left; vertical-align: top; }
th { background: #eef3fa; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
code { background: #f3f3f3; padding: 0 .2em; border-radius: 3px; }
pre { background: #f6f6f6; padding: .6em; overflow-x: auto; font-size: 0.85em; }
figure { margin: 1.2em 0; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #444; }
.ok { color: #1d7a36; font-weight: 600; }
.failed { color: #c0162c; font-weight: 600; }
.skipped { color: #9a6a00; font-weight: 600; }
"""

_STATUS_WORDS = ("ok", "failed", "skipped")


def _inline_html(text):
    out = html.escape(text, quote=False)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    out = re.sub(r"(?<![\w*])\*([^*\s][^*]*)\*(?![\w*])", r"<em>\1</em>", out)
    return out


def _cell_md(text):
    return str(text).replace("|", "\\|").replace("\n", " ")


@dataclass
class Document:
    """Blocks of a report, in order; render with :meth:`markdown` and :meth:`html`.

    Examples
    --------
    >>> doc = Document("Report")
    >>> doc.paragraph("Status: `ok`.")
    >>> doc.table(["a", "b"], [["1", "2"]], numeric=(1,))
    >>> print(doc.markdown())
    # Report
    <BLANKLINE>
    Status: `ok`.
    <BLANKLINE>
    | a | b |
    |---|---:|
    | 1 | 2 |
    <BLANKLINE>
    >>> "<code>ok</code>" in doc.html()
    True
    """

    title: str
    blocks: list = field(default_factory=list)

    def heading(self, text, level=2, status=None):
        """A heading; ``status`` (ok, failed, skipped) is appended in its colour."""
        self.blocks.append(("heading", text, level, status))

    def paragraph(self, text):
        self.blocks.append(("paragraph", text))

    def bullets(self, items):
        self.blocks.append(("bullets", list(items)))

    def table(self, header, rows, numeric=()):
        """A table; columns whose index is in ``numeric`` are right-aligned."""
        self.blocks.append(("table", list(header), [list(r) for r in rows], tuple(numeric)))

    def figure(self, path, caption, relative_to):
        """A figure file (PNG) with a caption; Markdown links it relative to ``relative_to``."""
        self.blocks.append(("figure", Path(path), caption, Path(relative_to)))

    def preformatted(self, text):
        self.blocks.append(("pre", text))

    # ------------------------------------------------------------------ Markdown
    def markdown(self):
        """The document as GitHub-flavoured Markdown."""
        out = [f"# {self.title}", ""]
        for block in self.blocks:
            kind = block[0]
            if kind == "heading":
                _, text, level, status = block
                suffix = f" — {status}" if status else ""
                out += [f"{'#' * level} {text}{suffix}", ""]
            elif kind == "paragraph":
                out += [block[1], ""]
            elif kind == "bullets":
                out += [f"- {item}" for item in block[1]] + [""]
            elif kind == "table":
                _, header, rows, numeric = block
                out.append("| " + " | ".join(_cell_md(h) for h in header) + " |")
                out.append("|" + "|".join("---:" if i in numeric else "---"
                                          for i in range(len(header))) + "|")
                out += ["| " + " | ".join(_cell_md(c) for c in row) + " |" for row in rows]
                out.append("")
            elif kind == "figure":
                _, path, caption, base = block
                try:
                    link = path.relative_to(base).as_posix()
                except ValueError:
                    link = path.as_posix()
                out += [f"![{path.name}]({link})", "", f"*{caption}*", ""]
            elif kind == "pre":
                out += ["```", block[1].rstrip("\n"), "```", ""]
        return "\n".join(out)

    # ------------------------------------------------------------------ HTML
    def html(self):
        """The document as one self-contained HTML page (figures embedded)."""
        out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
               f"<title>{html.escape(self.title)}</title>", f"<style>{_CSS}</style>",
               "</head>", "<body>", f"<h1>{_inline_html(self.title)}</h1>"]
        for block in self.blocks:
            kind = block[0]
            if kind == "heading":
                _, text, level, status = block
                tag = f"h{min(max(level, 1), 6)}"
                mark = ""
                if status:
                    css = status if status in _STATUS_WORDS else ""
                    mark = f' — <span class="{css}">{html.escape(status)}</span>'
                out.append(f"<{tag}>{_inline_html(text)}{mark}</{tag}>")
            elif kind == "paragraph":
                out.append(f"<p>{_inline_html(block[1])}</p>")
            elif kind == "bullets":
                out.append("<ul>" + "".join(f"<li>{_inline_html(i)}</li>" for i in block[1])
                           + "</ul>")
            elif kind == "table":
                _, header, rows, numeric = block
                out.append("<table><thead><tr>" + "".join(
                    f"<th>{_inline_html(str(h))}</th>" for h in header) + "</tr></thead><tbody>")
                for row in rows:
                    cells = "".join(
                        f'<td class="num">{_inline_html(str(c))}</td>' if i in numeric
                        else f"<td>{_inline_html(str(c))}</td>" for i, c in enumerate(row))
                    out.append(f"<tr>{cells}</tr>")
                out.append("</tbody></table>")
            elif kind == "figure":
                _, path, caption, _ = block
                data = base64.b64encode(path.read_bytes()).decode("ascii")
                mime = "image/gif" if path.suffix.lower() == ".gif" else "image/png"
                alt = html.escape(caption)
                out.append(f'<figure><img src="data:{mime};base64,{data}" alt="{alt}">'
                           f"<figcaption>{_inline_html(caption)}</figcaption></figure>")
            elif kind == "pre":
                out.append(f"<pre>{html.escape(block[1])}</pre>")
        out += ["</body>", "</html>", ""]
        return "\n".join(out)

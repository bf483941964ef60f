"""Rendering of the study report: sections of paragraphs, tables and images, as Markdown and as HTML."""

from __future__ import annotations

import html
from dataclasses import dataclass, field
from typing import Any


@dataclass
class Section:
    """One heading of the report: paragraphs, tables (headers, rows) and images."""

    title: str
    text: list[str] = field(default_factory=list)
    tables: list[tuple[list[str], list[list[Any]]]] = field(default_factory=list)
    images: list[str] = field(default_factory=list)


def cell(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) < 10 else f"{value:.1f}"
    if isinstance(value, list | tuple):
        return ", ".join(map(str, value)) or "-"
    if isinstance(value, dict):
        return ", ".join(f"{k} {cell(v)}" for k, v in value.items()) or "-"
    return str(value)


def markdown(title: str, sections: list[Section]) -> str:
    out = [f"# {title}", ""]
    for s in sections:
        out += [f"## {s.title}", "", *(x for t in s.text for x in (t, ""))]
        for headers, rows in s.tables:
            out += ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
            out += ["| " + " | ".join(cell(v).replace("|", "/") for v in row) + " |" for row in rows]
            out.append("")
        out += [f"![{i}]({i})" for i in s.images]
    return "\n".join(out) + "\n"


def html_page(title: str, sections: list[Section]) -> str:
    def esc(x: Any) -> str:
        return html.escape(cell(x))

    body = []
    for s in sections:
        body.append(f"<h2>{html.escape(s.title)}</h2>" + "".join(f"<p>{html.escape(t).replace('**', '')}</p>"
                                                                  for t in s.text))
        for headers, rows in s.tables:
            body.append("<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in headers) + "</tr>" + "".join(
                "<tr>" + "".join(f"<td>{esc(v)}</td>" for v in row) + "</tr>" for row in rows) + "</table>")
        body += [f'<figure><img src="{html.escape(i)}" alt="{html.escape(i)}"></figure>' for i in s.images]
    return ("<!doctype html><html><head><meta charset='utf-8'><title>" + html.escape(title) + "</title><style>"
            "body{font-family:sans-serif;max-width:1400px}table{border-collapse:collapse;margin:8px 0}"
            "td,th{border:1px solid #999;padding:3px 8px;vertical-align:top}img{max-width:100%}</style></head>"
            f"<body><h1>{html.escape(title)}</h1>{''.join(body)}</body></html>\n")

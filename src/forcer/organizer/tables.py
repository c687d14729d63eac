"""One table structure, rendered to both Markdown and HTML (the report writes both from the
same data; experiments save their tables as data in tables.json). In HTML a table sits in a
wrapper that scrolls sideways when the table is wider than the page."""

from __future__ import annotations

import html
from dataclasses import dataclass, field

from forcer.errors import ForcerError

__all__ = ["Cell", "Table", "format_cell"]


@dataclass(frozen=True)
class Cell:
    """A cell with more than its text: ``link``, the anchor of a section of the page it links
    to ("" for none); ``css``, a class for its HTML cell (a verdict's colour)."""

    text: str
    link: str = ""
    css: str = ""


def format_cell(value) -> str:
    """Numbers to 4 significant figures (without an exponent from 10^4 to 10^6), None as a
    dash, everything else as text."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        text = f"{value:.4g}"
        return f"{float(text):.0f}" if "e+" in text and abs(value) < 1e6 else text
    if isinstance(value, Cell):
        return value.text
    return str(value)


@dataclass
class Table:
    """A table: a title, column headings, rows of cells, and notes printed under it."""

    title: str
    columns: list[str]
    rows: list[list] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        for row in self.rows:
            if len(row) != len(self.columns):
                raise ForcerError(
                    f"table {self.title!r}: a row has {len(row)} cells for "
                    f"{len(self.columns)} columns"
                )

    def add(self, *cells) -> None:
        if len(cells) != len(self.columns):
            raise ForcerError(
                f"table {self.title!r}: {len(cells)} cells for {len(self.columns)} columns"
            )
        self.rows.append(list(cells))

    def as_dict(self) -> dict:
        return {
            "title": self.title,
            "columns": self.columns,
            "rows": self.rows,
            "notes": self.notes,
        }

    @classmethod
    def from_dict(cls, data: dict) -> Table:
        return cls(
            data["title"],
            list(data["columns"]),
            [list(r) for r in data["rows"]],
            list(data.get("notes", [])),
        )

    def to_markdown(self) -> str:
        def cell(value) -> str:
            text = format_cell(value).replace("|", "\\|")
            return f"[{text}](#{value.link})" if isinstance(value, Cell) and value.link else text

        lines = [
            f"**{self.title}**",
            "",
            "| " + " | ".join(map(cell, self.columns)) + " |",
            "|" + "---|" * len(self.columns),
        ]
        lines += ["| " + " | ".join(map(cell, row)) + " |" for row in self.rows]
        if self.notes:
            lines += [""] + self.notes
        return "\n".join(lines)

    def to_html(self, css: str = "") -> str:
        """The table in its scrolling wrapper (``css``: a class for the table), notes under it."""

        def cell(value) -> str:
            text = html.escape(format_cell(value))
            if not isinstance(value, Cell):
                return f"<td>{text}</td>"
            if value.link:
                text = f'<a href="#{html.escape(value.link)}">{text}</a>'
            return f'<td class="{value.css}">{text}</td>' if value.css else f"<td>{text}</td>"

        head = "".join(f"<th>{html.escape(format_cell(c))}</th>" for c in self.columns)
        body = "".join("<tr>" + "".join(map(cell, row)) + "</tr>" for row in self.rows)
        notes = "".join(f"<p class='note'>{html.escape(n)}</p>" for n in self.notes)
        css = f' class="{css}"' if css else ""
        return (
            f'<div class="table-wrap"><table{css}><caption>{html.escape(self.title)}'
            f"</caption><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>"
            f"{notes}"
        )

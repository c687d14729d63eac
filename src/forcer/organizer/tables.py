"""One table structure, rendered to both Markdown and HTML (the report writes both from the
same data; experiments save their tables as data in tables.json)."""

from __future__ import annotations

import html
from dataclasses import dataclass, field

from forcer.errors import ForcerError

__all__ = ["Table", "format_cell"]


def format_cell(value) -> str:
    """Numbers to 4 significant figures, None as a dash, everything else as text."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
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
                raise ForcerError(f"table {self.title!r}: a row has {len(row)} cells for "
                                 f"{len(self.columns)} columns")

    def add(self, *cells) -> None:
        if len(cells) != len(self.columns):
            raise ForcerError(f"table {self.title!r}: {len(cells)} cells for "
                             f"{len(self.columns)} columns")
        self.rows.append(list(cells))

    def as_dict(self) -> dict:
        return {"title": self.title, "columns": self.columns, "rows": self.rows,
                "notes": self.notes}

    @classmethod
    def from_dict(cls, data: dict) -> "Table":
        return cls(data["title"], list(data["columns"]), [list(r) for r in data["rows"]],
                   list(data.get("notes", [])))

    def to_markdown(self) -> str:
        def cell(value) -> str:
            return format_cell(value).replace("|", "\\|")

        lines = [f"**{self.title}**", "", "| " + " | ".join(map(cell, self.columns)) + " |",
                 "|" + "---|" * len(self.columns)]
        lines += ["| " + " | ".join(map(cell, row)) + " |" for row in self.rows]
        if self.notes:
            lines += [""] + self.notes
        return "\n".join(lines)

    def to_html(self) -> str:
        head = "".join(f"<th>{html.escape(format_cell(c))}</th>" for c in self.columns)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(format_cell(v))}</td>" for v in row)
                       + "</tr>" for row in self.rows)
        notes = "".join(f"<p class='note'>{html.escape(n)}</p>" for n in self.notes)
        return (f"<table><caption>{html.escape(self.title)}</caption><thead><tr>{head}</tr>"
                f"</thead><tbody>{body}</tbody></table>{notes}")

"""Tables for the terminal: :func:`print_table` prints a rich table whole, or in a narrower layout that
never cuts a number when the console is too narrow (narrower columns, then no borders, then one block
of ``header: value`` per row)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text


def print_table(out: Console, table: Table) -> None:
    """Print a rich table so that no word of a cell (a number, a name) is ever cut, whatever the console width.

    The table as it is when rich's own layout at this width keeps every word of
    the body whole and cuts no header short (a wide terminal or a pipe: the output
    rich has always given, where a long header word of a folding column may still
    go on over two lines); else the same table with column
    widths chosen so that only headers and cells of several words wrap, between
    words; else the same in a compact style (no borders but a line under the
    headers, columns two spaces apart, then one); else one block per row
    (:func:`_print_rows`).
    """
    try:
        widths, _, _ = _column_widths(out, table)
        needs = _needs_as_is(out, table)
    except AttributeError:  # a rich without the measures used here: its own layout
        out.print(table)
        return
    if all(w >= n for w, n in zip(widths, needs)):
        out.print(table)
        return
    for candidate in (table, _compact_copy(table, 2), _compact_copy(table, 1)):
        if _fit_columns(out, candidate):
            out.print(candidate)
            return
    _print_rows(out, table)


def _column_widths(out: Console, table: Table) -> tuple[list[int], list[int], list[int]]:
    """For each column of a table (padding included): the width rich gives it on this console, the least width
    at which no word of its cells is cut, and its width when nothing wraps."""
    options = out.options.update_width(max(out.width - table._extra_width, 1))
    widths = table._calculate_column_widths(out, options)
    wide = out.options.update_width(1 << 20)
    measures = [table._measure_column(out, wide, column) for column in table.columns]
    return widths, [m.minimum for m in measures], [m.maximum for m in measures]


def _needs_as_is(out: Console, table: Table) -> list[int]:
    """For each column (padding included): the least width at which rich's layout loses nothing: no word of a body
    cell is cut, and no header word either unless the column folds (the rest of the word then goes on below)."""
    from rich.measure import Measurement

    wide = out.options.update_width(1 << 20)
    needs = []
    for k, column in enumerate(table.columns):
        cells = list(column.cells)
        if table.show_header and column.overflow != "fold":
            cells.append(column.header)
        needs.append(max((Measurement.get(out, wide, cell).minimum for cell in cells), default=0) + table._get_padding_width(k))
    return needs


def _fit_columns(out: Console, table: Table) -> bool:
    """Fix the width of every column so that the table fits the console and no word is cut; False when it cannot."""
    if any(column.width is not None for column in table.columns):
        return False
    _, needs, maxima = _column_widths(out, table)
    spare = out.width - table._extra_width - sum(needs)
    if spare < 0:
        return False
    widths = list(needs)
    for k in sorted(range(len(widths)), key=lambda k: maxima[k] - needs[k]):  # whole columns first, the narrowest need first
        extra = min(spare, maxima[k] - needs[k])
        widths[k] += extra
        spare -= extra
    for k, column in enumerate(table.columns):
        column.width = max(widths[k] - table._get_padding_width(k), 1)
    return True


def _compact_copy(table: Table, gap: int) -> Table:
    """The same table without its borders: a line under the headers, columns ``gap`` (1 or 2) spaces apart."""
    from rich import box
    from rich.table import Table

    copy = Table(title=table.title, show_header=table.show_header, box=box.SIMPLE_HEAD if table.box else None,
                 show_edge=False, pad_edge=False, padding=(0, 0, 0, gap - 1) if table.box else (0, 1))
    for column in table.columns:
        copy.add_column(column.header, justify=column.justify, style=column.style, header_style=column.header_style,
                        overflow=column.overflow, no_wrap=column.no_wrap)
    for row in zip(*(list(column.cells) for column in table.columns)):
        copy.add_row(*row)
    return copy


def _print_rows(out: Console, table: Table) -> None:
    """A table as one block per row, for a console too narrow for any table of it.

    A block starts with the row's first cell (after its header) and goes on with
    ``header: value`` for the other cells, as many on a line as the width holds,
    the next lines indented: ``# 1  q1 (deg): 11.3099  q2 (deg): -90.6125 ...``.
    """
    from rich.text import Text

    def text(cell: Any) -> Text:
        return cell.copy() if isinstance(cell, Text) else Text(str(cell))

    if table.title:
        out.print(text(table.title), style="italic")
    headers = [text(column.header).plain if table.show_header else "" for column in table.columns]
    width = out.width
    for r, row in enumerate(zip(*(list(column.cells) for column in table.columns)), 1):
        if table.show_header:
            line = (Text(f"{headers[0]} ") if headers[0] else Text()) + text(row[0])
            pairs = [Text(f"{label}: ") + text(cell) for label, cell in zip(headers[1:], row[1:]) if text(cell).plain.strip()]
        else:
            line = Text(f"row {r}:")
            pairs = [text(cell) for cell in row]
        indent = " " * (line.cell_len + 2 if line.cell_len + 2 <= width // 3 else 2)
        for pair in pairs:
            if line.cell_len + 2 + pair.cell_len <= width:
                line = line + Text("  ") + pair
            else:
                out.print(line)
                line = Text(indent) + pair
        out.print(line)

"""Text and Markdown tables of the benchmarks (shared by their scripts)."""

__all__ = ['text_table', 'markdown_table']


def text_table(header, rows):
    """Return a fixed-width text table."""
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    line = '  '.join(f'{{:{w}s}}' for w in widths)
    return '\n'.join([line.format(*header), line.format(*['-' * w for w in widths])]
                     + [line.format(*r) for r in rows])


def markdown_table(header, rows):
    """Return a Markdown table."""
    out = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    out += ['| ' + ' | '.join(str(x) for x in r) + ' |' for r in rows]
    return '\n'.join(out)

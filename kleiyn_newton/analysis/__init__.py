"""The paper's analyses, each a command that rewrites its figure and table in docs/ (docs/results.md)."""


def format_or_dash(value, spec: str = ".3f") -> str:
    """A table cell: the value in ``spec``, or "-" where there is none (no episode climbed, fell, ...)."""
    return "-" if value is None else format(value, spec)

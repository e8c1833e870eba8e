"""The paper's analyses, each a command that rewrites its figure and table in docs/ (docs/results.md)."""

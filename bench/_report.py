"""The benches' one way to finish: print the report's lines and write them to a results file."""

from __future__ import annotations

from pathlib import Path


def report(lines: list[str], out: str | Path | None) -> str:
    """Print ``lines`` (one per line) and, unless ``out`` is None, write them to ``out`` (its folder
    made if needed); returns the text."""
    text = "\n".join(lines)
    print(text)
    if out is not None:
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + "\n")
    return text

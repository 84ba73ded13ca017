"""A flat feature vector declared as named fields: (name, width, meaning) in order gives every field's offset,
the total width and the table the docs show, so the kernel, the learner's dimensions and the docs cannot disagree."""

from __future__ import annotations


class VectorLayout:
    """Ordered named fields of a flat vector."""

    def __init__(self, fields: tuple[tuple[str, int, str], ...]):
        names = [name for name, _, _ in fields]
        if len(set(names)) != len(names):
            raise ValueError(f"field names repeat in {names}")
        self.fields = tuple(fields)
        self._offsets = {}
        offset = 0
        for name, width, _ in self.fields:
            self._offsets[name] = offset
            offset += width
        self.dim = offset

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _, _ in self.fields)

    def offset(self, name: str) -> int:
        return self._offsets[name]

    def width(self, name: str) -> int:
        return next(width for n, width, _ in self.fields if n == name)

    def slice(self, name: str) -> slice:
        start = self._offsets[name]
        return slice(start, start + self.width(name))

    def starts_with(self, other: VectorLayout) -> bool:
        return self.fields[: len(other.fields)] == other.fields

    def markdown_table(self) -> str:
        """| index | field | meaning | rows, one per field."""
        rows = ["| index | field | meaning |", "|---|---|---|"]
        for name, width, meaning in self.fields:
            start = self._offsets[name]
            index = str(start) if width == 1 else f"{start}-{start + width - 1}"
            rows.append(f"| {index} | `{name}` | {meaning} |")
        return "\n".join(rows)

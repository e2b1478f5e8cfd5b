"""Where a rule's settings are read: its own sub-table of the NMPC's settings (``[holding]``,
``[turn]``, ...), or the flat key of the same meaning at the top level (an alias, e.g.
``hold_after_s`` for ``[holding] after_s``).  Giving both is refused, naming the file and key."""

from __future__ import annotations

from typing import Any

from ....settings.toml_reader import TableReader


class RuleKeys:
    """A :class:`TableReader`-like view of one rule's settings.

    Parameters
    ----------
    r : TableReader
        The NMPC's settings table.
    table : str
        The rule's sub-table name.
    aliases : dict
        Sub-table key -> flat top-level key of the same meaning.
    """

    def __init__(self, r: TableReader, table: str, aliases: dict[str, str]):
        self.r, self.aliases = r, aliases
        self.sub = r.table(table)

    def _where(self, key: str) -> tuple[TableReader, str]:
        flat = self.aliases[key]
        if self.sub is not None and self.sub.has(key):
            if self.r.has(flat):
                raise self.sub.error(key, f"given twice: as {self.sub.key(key)} and as its alias {flat}; keep one")
            return self.sub, key
        return self.r, flat

    def number(self, key: str, default: float, **bounds: Any) -> float:
        reader, name = self._where(key)
        return reader.number(name, default, **bounds)

    def integer(self, key: str, default: int, **bounds: Any) -> int:
        reader, name = self._where(key)
        return reader.integer(name, default, **bounds)

    def boolean(self, key: str, default: bool) -> bool:
        reader, name = self._where(key)
        return reader.boolean(name, default)

    def finish(self) -> None:
        """Unknown keys of the sub-table are refused (the flat ones by the NMPC's own check)."""
        if self.sub is not None:
            self.sub.finish()

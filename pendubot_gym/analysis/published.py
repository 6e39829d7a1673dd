"""A published number beside ours: the row of the reproduction table.

Each row: paper, where (equation, table, figure), quantity, published value,
ours, difference, and whether it agrees to the printed precision. The rows come
from :func:`pendubot_gym.analysis.balance.block_spong_rows`,
:func:`pendubot_gym.analysis.throw.zero_dynamics_rows` and
:func:`pendubot_gym.analysis.pivot.cyclic_variable_rows`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

__all__ = ["Row"]


@dataclass
class Row:
    """One published number. ``known_wrong``: why the print is known not to
    reproduce (ERRATA.md); such a row passes when ours indeed differs."""

    paper: str
    where: str
    quantity: str
    published: float
    ours: float
    decimals: int
    known_wrong: str = ""

    @property
    def difference(self) -> float:
        return self.ours - self.published

    @property
    def ok(self) -> bool:
        # Agreement to the printed precision: ours rounds to the printed value
        # (a half-unit of the last digit, with a little slack for float rounding).
        return abs(self.difference) <= 0.5 * 10.0**-self.decimals * (1 + 1e-9) + 1e-12

    @property
    def as_expected(self) -> bool:
        """Reproduced, or (for a known misprint) not reproduced."""
        return self.ok != bool(self.known_wrong)

    def as_dict(self) -> dict:
        return {
            **asdict(self),
            "difference": self.difference,
            "ok": self.ok,
            "as_expected": self.as_expected,
        }

"""The published numbers the package reproduces, recomputed from the models.

Each row: paper, where (equation, table, figure), quantity, published value,
ours, difference, and whether it agrees to the printed precision.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from pendubot_gym.control.balance import balance_gain
from pendubot_gym.models import pendubot as pb

__all__ = ["BLOCK_SPONG", "Row", "block_spong_rows", "reproduction_table"]

BLOCK_SPONG = "Block & Spong 1995"

#: The printed linear models of Block & Spong ("Balancing control"), in the
#: paper's state order [q1, dq1, q2, dq2], and the LQRD gains (Ts = 5 ms).
PUBLISHED = {
    "top": {
        "A": [[0, 1, 0, 0], [51.9265, 0, -13.9704, 0], [0, 0, 0, 1], [-52.8402, 0, 68.4210, 0]],
        "B": [0, 15.9549, 0, -29.3596],
        "K": [-32.68, -7.14, -32.76, -4.88],
    },
    "mid": {
        "A": [[0, 1, 0, 0], [-51.9265, 0, 13.9704, 0], [0, 0, 0, 1], [51.0128, 0, 40.4801, 0]],
        "B": [0, 15.9549, 0, -2.5502],
        "K": [10.96, 1.44, 19.28, 2.81],
    },
}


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


def block_spong_rows() -> list[Row]:
    """A, B (4 decimals) and K (2 decimals) for Top and Mid, per-inch parameter set."""
    params = pb.PendubotParams.preset("block_spong_inch")
    P = pb.PAPER_ORDER
    names = ["q1", "dq1", "q2", "dq2"]
    rows: list[Row] = []
    for pose, q1 in (("top", np.pi / 2), ("mid", -np.pi / 2)):
        x_eq, u_eq = pb.equilibrium(params, q1)
        A, B = pb.linearize(params, x_eq, u_eq)
        A, B = A[np.ix_(P, P)], B[P, 0]
        K = balance_gain(params, q1, dt=0.005)[P]
        pub = PUBLISHED[pose]
        for i in range(4):
            for j in range(4):
                if pub["A"][i][j] not in (0, 1):
                    rows.append(
                        Row(
                            BLOCK_SPONG,
                            f"linear model {pose.title()}",
                            f"A[{names[i]}', {names[j]}]",
                            pub["A"][i][j],
                            float(A[i, j]),
                            4,
                        )
                    )
        for i in (1, 3):
            rows.append(
                Row(
                    BLOCK_SPONG,
                    f"linear model {pose.title()}",
                    f"B[{names[i]}']",
                    pub["B"][i],
                    float(B[i]),
                    4,
                )
            )
        for i in range(4):
            rows.append(
                Row(
                    BLOCK_SPONG,
                    "LQRD, Ts = 5 ms",
                    f"K_{pose}[{names[i]}]",
                    pub["K"][i],
                    float(K[i]),
                    2,
                )
            )
    return rows


def reproduction_table() -> list[Row]:
    """Every reproduced number of every paper."""
    from pendubot_gym.analysis.cyclic import cyclic_variable_rows
    from pendubot_gym.analysis.zero_dynamics import zero_dynamics_rows

    return block_spong_rows() + zero_dynamics_rows() + cyclic_variable_rows()

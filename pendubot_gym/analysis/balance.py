"""The numbers of Block & Spong's balancing control, recomputed from the model: the
linear models A, B of the top and mid positions and their LQRD gains K."""

from __future__ import annotations

import numpy as np

from pendubot_gym.analysis.published import Row
from pendubot_gym.control.balance import balance_gain
from pendubot_gym.models import pendubot as pb

__all__ = ["BLOCK_SPONG", "PUBLISHED", "block_spong_rows"]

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

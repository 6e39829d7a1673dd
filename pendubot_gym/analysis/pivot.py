"""The numbers of Grizzle, Moog & Chevallereau (IV-B to IV-D), recomputed from the chain models.

Rows for :mod:`pendubot_gym.reproduce`; the conventions under which they
reproduce, and the two printed values that do not, are in ``docs/ERRATA.md``.
"""

from __future__ import annotations

from pendubot_gym.analysis.published import Row
from pendubot_gym.models import chains
from pendubot_gym.models.flight import LIFTOFF, flight_time, liftoff_state

__all__ = ["GRIZZLE", "decoupling_coefficient", "cyclic_variable_rows"]

GRIZZLE = "Grizzle et al."


def decoupling_coefficient(params: chains.ChainParams, q) -> float:
    """The left side of (22), ``d2V/dq0^2 d01/d00 - d2V/dq1 dq0`` at ``q`` (N m/rad).

    ``M_11`` of (20) at an equilibrium (sigma = 0, dq = 0); the decoupling matrix
    is invertible near the equilibrium iff it is non-zero.
    """
    H = chains.potential_hessian(params, q)
    D = chains.mass_matrix(params, q)
    return float(H[0, 0] * D[0, 1] / D[0, 0] - H[1, 0])


def cyclic_variable_rows() -> list[Row]:
    """p1^e (IV-B), q^e and d00(q^e) (IV-C), the flight times of D.5 and D.6, and the two
    printed values that do not reproduce: d00(q^e) of IV-B and (22) of IV-C."""
    b = chains.PRESETS["spring_two_link"]
    c = chains.PRESETS["three_link"]
    f = chains.PRESETS["flip_two_link"]
    qb = chains.SPRING_TWO_LINK_EQUILIBRIUM
    qc, _ = chains.three_link_equilibrium(c)
    rows = [
        Row(GRIZZLE, "IV-B, B.3", "p1^e", -0.4068, float(chains.p1_closed_form(b, qb)), 4),
        Row(
            GRIZZLE,
            "IV-B, B.3",
            "d00(q^e)",
            5.0,
            float(chains.d00(b, qb)),
            0,
            known_wrong="d00(q^e) of IV-B: 'about 5' does not match the model whose p1^e "
            "is -0.4068 (ERRATA item 2)",
        ),
    ]
    for i, value in enumerate((1.0472, 1.4522, -1.4522)):
        rows.append(Row(GRIZZLE, "IV-C, C.2", f"q^e[{i}]", value, float(qc[i]), 4))
    rows.append(Row(GRIZZLE, "IV-C, C.2", "d00(q^e)", 14.5, float(chains.d00(c, qc)), 1))
    rows.append(
        Row(
            GRIZZLE,
            "IV-C, (22)",
            "M11(q^e)",
            -2.35,
            decoupling_coefficient(c, qc),
            2,
            known_wrong="(22) of IV-C evaluates to -11.73 at q^e; the printed -2.35 is "
            "that divided by K = 5 (ERRATA item 3)",
        )
    )
    for case, value in (("D5", 0.5173), ("D6", 0.7062)):
        x = liftoff_state(f, *LIFTOFF[case])
        rows.append(
            Row(GRIZZLE, f"IV-D, {case[0]}.{case[1]}", "T (s)", value, flight_time(f, x), 4)
        )
    return rows

"""The class docstring of every registered env has Gymnasium's sections, and its action and
observation tables agree with the env's spaces (row for row, bound for bound); its
References cite the source paper."""

from __future__ import annotations

import inspect
import math
import re

import gymnasium as gym
import numpy as np
import pytest

import pendubot_gym

#: The sections of Gymnasium's classic_control docstrings, in their order.
SECTIONS = (
    "Description",
    "Action Space",
    "Observation Space",
    "Rewards",
    "Starting State",
    "Episode End",
    "Arguments",
    "Version History",
    "References",
)

#: (env id, kwargs): the variant whose spaces the docstring's tables document. The throw's
#: table has both action rows (``release="agent"``); the two tasks of the three links share
#: one observation space, so both are checked against the same table.
CASES = [
    ("PendubotSwingUp-v0", {}),
    ("PendubotThrow-v0", {"release": "agent"}),
    ("SpringAcrobotBalance-v0", {}),
    ("ThreeLinkBalance-v0", {"task": "balance"}),
    ("ThreeLinkBalance-v0", {"task": "knee_bends"}),
    ("TwoLinkFlip-v0", {}),
]

#: The source paper of each env: its first author and its title.
PAPERS = {
    "PendubotSwingUp-v0": ("Block", "Mechanical Design and Control of the Pendubot"),
    "PendubotThrow-v0": (
        "Shoji",
        "Throwing Motion Control of the Pendubot and Instability Analysis of the Zero Dynamics",
    ),
    "SpringAcrobotBalance-v0": (
        "Grizzle",
        "Nonlinear Control of Mechanical Systems with an Unactuated Cyclic Variable",
    ),
    "ThreeLinkBalance-v0": (
        "Grizzle",
        "Nonlinear Control of Mechanical Systems with an Unactuated Cyclic Variable",
    ),
    "TwoLinkFlip-v0": (
        "Grizzle",
        "Nonlinear Control of Mechanical Systems with an Unactuated Cyclic Variable",
    ),
}


# --- a number as the tables write it ---------------------------------------------------

_TOKEN = re.compile(r"\s*(?:(\d+(?:\.\d*)?(?:[eE][-+]?\d+)?|\.\d+)|(pi|inf)\b|([-+*/()]))")


def _tokens(text: str) -> list[str]:
    out, pos, text = [], 0, text.strip()
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            raise ValueError(f"cannot read {text!r} at {text[pos:]!r}")
        out.append(next(g for g in m.groups() if g is not None))
        pos = m.end()
    return out


def parse_number(text: str) -> float:
    """``-1``, ``100``, ``0.3``, ``8 pi``, ``-0.12 pi``, ``pi/2``, ``2 * pi``, ``-inf``: the
    value of a table cell. A number followed by ``pi``, ``inf`` or a parenthesis multiplies
    it (``8 pi``); two numbers side by side are an error; backticks are ignored."""
    toks = _tokens(text.replace("`", ""))
    if not toks:
        raise ValueError("empty number")
    pos = 0

    def peek() -> str | None:
        return toks[pos] if pos < len(toks) else None

    def take() -> str:
        nonlocal pos
        pos += 1
        return toks[pos - 1]

    def factor() -> float:
        tok = take() if peek() is not None else None
        if tok in ("-", "+"):
            value = factor()
            return -value if tok == "-" else value
        if tok == "(":
            value = expr()
            if take() != ")":
                raise ValueError(f"unbalanced parentheses in {text!r}")
            return value
        if tok == "pi":
            return math.pi
        if tok == "inf":
            return math.inf
        if tok is not None and tok[0] in "0123456789.":
            return float(tok)
        raise ValueError(f"cannot read {text!r}")

    def term() -> float:
        value = factor()
        while True:
            tok = peek()
            if tok in ("*", "/"):
                take()
                rhs = factor()
                value = value * rhs if tok == "*" else value / rhs
            elif tok in ("pi", "inf", "("):
                value *= factor()  # "8 pi", "(1 + 1) pi"
            else:
                return value

    def expr() -> float:
        value = term()
        while peek() in ("+", "-"):
            value = value + term() if take() == "+" else value - term()
        return value

    value = expr()
    if pos != len(toks):
        raise ValueError(f"cannot read {text!r}: trailing {toks[pos:]}")
    return value


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("-1", -1.0),
        ("100", 100.0),
        ("0.3", 0.3),
        ("8 pi", 8 * math.pi),
        ("-16 pi", -16 * math.pi),
        ("-0.12 pi", -0.12 * math.pi),
        ("pi/2", math.pi / 2),
        ("-pi / 4", -math.pi / 4),
        ("2 * pi", 2 * math.pi),
        ("`-2 pi`", -2 * math.pi),
        ("1e-3", 1e-3),
        ("inf", math.inf),
        ("-inf", -math.inf),
        ("(1 + 1) pi", 2 * math.pi),
    ],
)
def test_parse_number(text, value):
    assert parse_number(text) == pytest.approx(value)


@pytest.mark.parametrize("text", ["", "pie", "8 pi)", "2 +", "1..2", "2 3", "x", "-"])
def test_parse_number_rejects_what_is_not_a_number(text):
    with pytest.raises(ValueError):
        parse_number(text)


# --- the docstring -----------------------------------------------------------------------


def sections(doc: str) -> list[tuple[str, str]]:
    """``(heading, body)`` of every ``## heading`` of a docstring, in order."""
    parts = re.split(r"^## +(.+?) *$", inspect.cleandoc(doc), flags=re.M)
    return list(zip(parts[1::2], parts[2::2], strict=True))


def table(body: str, header: tuple[str, ...]) -> list[list[str]]:
    """The data rows of the one markdown table of ``body``, whose header is ``header``."""
    blocks, block = [], []
    for line in body.splitlines() + [""]:
        if line.strip().startswith("|"):
            block.append(line.strip())
        elif block:
            blocks.append(block)
            block = []
    assert len(blocks) == 1, f"expected one table, found {len(blocks)}"
    rows = [[cell.strip() for cell in line.strip("|").split("|")] for line in blocks[0]]
    assert tuple(rows[0]) == header, f"table header {rows[0]}, expected {list(header)}"
    assert all(re.fullmatch(r":?-+:?", cell) for cell in rows[1]), f"not a separator: {rows[1]}"
    for row in rows[2:]:
        assert len(row) == len(header), f"row {row} has {len(row)} cells, not {len(header)}"
    return rows[2:]


def check_rows(rows: list[list[str]], box: gym.spaces.Box, what: str) -> None:
    """One row per dimension of ``box`` (flattened), numbered 0..n-1, with Min and Max
    equal to its bounds; an infinite bound only where the space has one."""
    low, high = box.low.ravel().astype(np.float64), box.high.ravel().astype(np.float64)
    assert len(rows) == low.size, f"{what}: {len(rows)} rows for {low.size} dimensions"
    for i, (num, name, lo, hi) in enumerate(rows):
        assert num == str(i), f"{what}: row {i} is numbered {num!r}"
        assert name.strip("` "), f"{what}: row {i} does not say what it is"
        for cell, bound, side in ((lo, low[i], "Min"), (hi, high[i], "Max")):
            value = parse_number(cell)
            assert math.isinf(value) == math.isinf(bound), (
                f"{what} row {i} ({name}): {side} {cell!r}, the space has {bound}"
            )
            assert np.isclose(value, bound, rtol=1e-6, atol=0.0), (
                f"{what} row {i} ({name}): {side} {cell!r} = {value}, the space has {bound}"
            )


def env_doc(env_id: str, kwargs: dict) -> tuple[list[tuple[str, str]], gym.Env]:
    env = gym.make(env_id, **kwargs)
    doc = type(env.unwrapped).__doc__
    assert doc, f"{type(env.unwrapped).__name__} has no docstring"
    return sections(doc), env


def section(secs: list[tuple[str, str]], name: str) -> str:
    bodies = [body for heading, body in secs if heading == name]
    assert len(bodies) == 1, f"section {name!r} appears {len(bodies)} times"
    return bodies[0]


def test_every_registered_env_is_checked():
    assert {env_id for env_id, _ in CASES} == set(pendubot_gym.ENV_IDS)
    assert set(PAPERS) == set(pendubot_gym.ENV_IDS)


@pytest.mark.parametrize(("env_id", "kwargs"), CASES)
def test_sections_in_gymnasiums_order(env_id, kwargs):
    secs, env = env_doc(env_id, kwargs)
    env.close()
    headings = [heading for heading, _ in secs]
    for name in SECTIONS:
        assert headings.count(name) == 1, f"{env_id}: section {name!r} x{headings.count(name)}"
    order = [headings.index(name) for name in SECTIONS]
    assert order == sorted(order), f"{env_id}: sections in the order {headings}"
    for heading, body in secs:
        assert body.strip(), f"{env_id}: section {heading!r} is empty"
    assert "v0: first release" in section(secs, "Version History")


@pytest.mark.parametrize(("env_id", "kwargs"), CASES)
def test_observation_table_is_the_observation_space(env_id, kwargs):
    secs, env = env_doc(env_id, kwargs)
    rows = table(section(secs, "Observation Space"), ("Num", "Observation", "Min", "Max"))
    check_rows(rows, env.observation_space, f"{env_id} observation")
    env.close()


@pytest.mark.parametrize(("env_id", "kwargs"), CASES)
def test_action_table_is_the_action_space(env_id, kwargs):
    secs, env = env_doc(env_id, kwargs)
    rows = table(section(secs, "Action Space"), ("Num", "Action", "Min", "Max"))
    check_rows(rows, env.action_space, f"{env_id} action")
    env.close()


def test_throw_paper_release_has_the_first_action_row_only():
    secs, env = env_doc("PendubotThrow-v0", {"release": "paper"})
    rows = table(section(secs, "Action Space"), ("Num", "Action", "Min", "Max"))
    assert env.action_space.shape == (1,)
    check_rows(rows[:1], env.action_space, "PendubotThrow-v0 (release='paper') action")
    assert "agent" in rows[1][1], "the release row must say it exists with release='agent'"
    env.close()


@pytest.mark.parametrize("env_id", sorted(PAPERS))
def test_references_cite_the_paper(env_id):
    secs, env = env_doc(env_id, {})
    env.close()
    refs = " ".join(section(secs, "References").split())
    author, title = PAPERS[env_id]
    assert author in refs, f"{env_id}: References do not name {author}"
    assert title.lower() in refs.lower(), f"{env_id}: References do not give {title!r}"

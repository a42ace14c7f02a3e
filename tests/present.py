"""`present(x)`: a value the test knows is there (a ground truth, a gradient), narrowed from
`T | None` for the type checker; a None fails the test at that line."""

from __future__ import annotations

from typing import TypeVar

T = TypeVar("T")


def present(value: T | None) -> T:
    assert value is not None, "expected a value, got None"
    return value

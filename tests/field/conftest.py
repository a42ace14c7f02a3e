"""Shared fixtures: the compiled kernel is built (or loaded from the disk cache) once per session."""

from __future__ import annotations

from types import ModuleType

import pytest

from slamcore.config.sections import Backend
from slamcore.field.backend_cpp import load_extension


@pytest.fixture(scope="session")
def cpp_extension() -> ModuleType:
    """The compiled encoding kernels; skips the test when no compiler can build them here."""
    try:
        return load_extension()
    except Exception as exc:  # pragma: no cover - only without a working toolchain
        pytest.skip(f"C++ kernel does not build here: {exc}")


def available_backends() -> list[Backend]:
    """Non-reference backends that can run on CPU tensors here."""
    try:
        load_extension()
    except Exception:
        return []
    return ["cpp"]

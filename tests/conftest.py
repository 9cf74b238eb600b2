"""Fixtures for every test: the "cosim" logger's level is restored after each test (several
tests quiet it for a long run; a later test that checks a warning must still see it)."""

from __future__ import annotations

import logging

import pytest


@pytest.fixture(autouse=True)
def _restore_cosim_log_level():
    logger = logging.getLogger("cosim")
    level = logger.level
    yield
    logger.setLevel(level)

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def root():
    return ROOT


def write_study(path: Path, body: str) -> Path:
    path.write_text(body)
    return path

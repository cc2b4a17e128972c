import os
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def scenario(rel: str) -> str:
    return str(ROOT / "scenarios" / rel)


@pytest.fixture(scope="session")
def skein_bin() -> str:
    """The skein CLI the distributed tests launch: $SKEIN_BIN, else the release build of this
    checkout. Missing is a failure, not a skip: CI must run these tests."""
    cands = [os.environ.get("SKEIN_BIN")]
    if os.environ.get("CARGO_TARGET_DIR"):
        cands.append(os.path.join(os.environ["CARGO_TARGET_DIR"], "release", "skein"))
    cands += [str(ROOT / "target" / "release" / "skein"), shutil.which("skein")]
    for c in cands:
        if c and os.path.exists(c):
            return c
    pytest.fail("no skein binary: build it with `cargo build --release` or set SKEIN_BIN")

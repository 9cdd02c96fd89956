"""Browser test fixtures: Debian's chromium via Playwright, and real servers from a ScenePool.

Tests that pick the target boat need it near and in view; the pool reuses a server while that holds
and otherwise starts a new world (the boat 15 m ahead, ~4 s). The closed-loop test runs the sim
``USVDASH_BROWSER_SIM_SPEED`` times faster than the wall clock (default 2).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from tests.browser.server import CHROMIUM, CHROMIUM_ARGS, SIM_SPEED, ScenePool, Server


@pytest.fixture(scope="package")
def scene_pool(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ScenePool]:
    pool = ScenePool(tmp_path_factory.mktemp("scene"))
    yield pool
    pool.drop()


@pytest.fixture()
def settled(scene_pool: ScenePool) -> Server:
    """A server at wall-clock speed, disarmed, no e-stop, no target; the boat may be anywhere."""
    return scene_pool.get(need_boat=False)


@pytest.fixture()
def boat_server(scene_pool: ScenePool) -> Server:
    """A settled server whose target boat is near (<= NEAR_M) and in the middle of the view."""
    return scene_pool.get(need_boat=True)


@pytest.fixture()
def fast_server(scene_pool: ScenePool) -> Server:
    """A new world whose sim clock runs SIM_SPEED times faster, for the 60 s closed-loop check."""
    return scene_pool.get(need_boat=True, sim_speed=SIM_SPEED)


@pytest.fixture(scope="package")  # closes its event loop before other folders run
def browser() -> Iterator[Any]:
    if not CHROMIUM.exists():
        pytest.skip(f"Debian's chromium not found at {CHROMIUM} (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield b
        b.close()

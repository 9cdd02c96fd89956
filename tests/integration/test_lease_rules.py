"""Only the lease holder steers: a second operator's commands change nothing; e-stop stays open."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from .conftest import OPERATOR, OPERATOR2, LiveServer
from .test_api import Heartbeat, _select_truth_target, _wait_for


@contextmanager
def armed_by_the_holder(server: LiveServer) -> Iterator[tuple[Any, Any]]:
    """The first operator holds the lease, tracks the target and is armed; the second one watches."""
    with server.client(OPERATOR) as op, server.client(OPERATOR2) as op2:
        assert op.post("/api/lease").status_code == 200
        link = Heartbeat(server, OPERATOR)
        try:
            _select_truth_target(op)
            assert _wait_for(lambda: op.get("/api/status").json()["track_state"] == "tracking", 10)
            assert op.post("/api/arm").status_code == 200
            yield op, op2
        finally:
            link.close()
            op.post("/api/disarm")
            op.delete("/api/lease")
            time.sleep(0.05)


def test_a_non_holder_cannot_change_what_the_holder_steers_but_can_stop_it(live_server: LiveServer) -> None:
    with armed_by_the_holder(live_server) as (op, op2):
        before = op.get("/api/status").json()
        env_before = op.get("/api/sim/environment").json()
        refused = {
            "target": op2.post("/api/target", json={"x0": 0.1, "y0": 0.1, "x1": 0.3, "y1": 0.3}),
            "clear": op2.delete("/api/target"),
            "selection": op2.put("/api/selection", json={"tracker": "csrt", "controller": "pid"}),
            "environment": op2.put("/api/sim/environment", json={"sea_state": "rough"}),
            "reset": op2.post("/api/sim/reset", json={}),
            "arm": op2.post("/api/arm"),
        }
        for what, r in refused.items():
            assert r.status_code == 403, (what, r.status_code, r.text)
            assert "lease" in r.json()["detail"], (what, r.text)
        after = op.get("/api/status").json()
        assert (after["tracker"], after["controller"]) == (before["tracker"], before["controller"])
        assert after["target_selected"] and after["armed"] and after["t_s"] >= before["t_s"]
        # not restarted: the world's clock runs on from where it was
        assert _wait_for(lambda: op.get("/api/status").json()["t_s"] > before["t_s"], 5)
        assert op.get("/api/sim/environment").json() == env_before
        # stopping is never refused
        assert op2.post("/api/estop").status_code == 200
        status = op.get("/api/status").json()
        assert status["estop"] is True and status["thrust"] == {"left_n": 0.0, "right_n": 0.0}
        assert op.post("/api/reset", json={"confirm": True}).status_code == 200
        assert op2.post("/api/disarm").status_code == 200


def test_only_the_holder_resets_the_estop_or_disarms_its_armed_boat(live_server: LiveServer) -> None:
    """Issue 27 item 3: a second operator's reset (latched or not) and disarm get 403 and change nothing."""
    with armed_by_the_holder(live_server) as (op, op2):
        no_latch = op2.post("/api/reset", json={"confirm": True})
        assert no_latch.status_code == 403 and "lease" in no_latch.json()["detail"], no_latch.text
        disarm = op2.post("/api/disarm")
        assert disarm.status_code == 403 and "disarm" in disarm.json()["detail"], disarm.text
        assert op.get("/api/status").json()["armed"] is True
        assert op2.post("/api/estop").status_code == 200  # stopping stays open to everyone
        latched = op2.post("/api/reset", json={"confirm": True})
        assert latched.status_code == 403 and "reset the e-stop" in latched.json()["detail"], latched.text
        assert op.get("/api/status").json()["estop"] is True
        assert op.post("/api/reset", json={"confirm": True}).status_code == 200
        status = op.get("/api/status").json()
        assert status["estop"] is False and status["armed"] is False
        assert op2.post("/api/disarm").status_code == 200  # not armed: nothing to refuse

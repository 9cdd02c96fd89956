"""PUT /api/keep_in on a real server: only the lease holder changes the area, a bad polygon is a
422 naming the position at fault, and the area set is enforced (the reason on the status)."""

from __future__ import annotations

import time

from .conftest import OPERATOR, OPERATOR2, VIEWER, LiveServer
from .test_api import Heartbeat, _select_truth_target, _wait_for

SQUARE = {"type": "Polygon", "coordinates": [[[-50, -50], [80, -50], [80, 50], [-50, 50], [-50, -50]]]}


def test_only_the_lease_holder_changes_the_keep_in_area(live_server: LiveServer) -> None:
    server = live_server
    with server.client(OPERATOR) as op, server.client(OPERATOR2) as op2, server.client(VIEWER) as viewer:
        r = op.put("/api/keep_in", json={"area": SQUARE})
        assert r.status_code == 403 and "lease" in r.json()["detail"], r.text  # nobody holds it yet
        assert op.post("/api/lease").status_code == 200
        try:
            for who in (op2, viewer):
                r = who.put("/api/keep_in", json={"area": SQUARE})
                assert r.status_code == 403, r.text
            assert op.get("/api/status").json()["keep_in"] is None  # nothing changed
            r = op.put("/api/keep_in", json={"area": SQUARE, "max_distance_m": 60.0})
            assert r.status_code == 200, r.text
            keep_in = r.json()["keep_in"]
            assert keep_in["rings_m"] == [[list(p) for p in SQUARE["coordinates"][0]]]
            assert keep_in["max_distance_m"] == 60.0 and keep_in["start_m"] is not None
            assert any("keep-in area set by" in text for _, text in op.get("/api/status").json()["events"])
            assert op2.get("/api/status").json()["keep_in"] == keep_in  # everyone sees it
            assert op2.put("/api/keep_in", json={}).status_code == 403  # clearing needs the lease too
            r = op.put("/api/keep_in", json={})
            assert r.status_code == 200 and r.json()["keep_in"] is None
        finally:
            op.delete("/api/lease")


def test_a_malformed_polygon_gets_a_422_naming_the_field(live_server: LiveServer) -> None:
    server = live_server
    with server.client(OPERATOR) as op:
        assert op.post("/api/lease").status_code == 200
        try:
            cases = {
                "open ring": ({"area": {"type": "Polygon", "coordinates": [[[0, 0], [9, 0], [9, 9], [0, 9]]]}},
                              "area.coordinates[0]: a ring must be closed"),
                "bad position": ({"area": {"type": "Polygon", "coordinates": [[[0, 0], [9, 0], [9], [0, 0]]]}},
                                 "area.coordinates[0][2]: a position must be [x_m, y_m]"),
                "not a polygon": ({"area": {"type": "Point", "coordinates": [1, 2]}}, "area.type: must be 'Polygon'"),
                "not an object": ({"area": "square"}, "area: "),
                "bad distance": ({"max_distance_m": -1}, "max_distance_m: "),
                "unknown field": ({"polygon": SQUARE}, "polygon: "),
            }
            for what, (body, start) in cases.items():
                r = op.put("/api/keep_in", json=body)
                assert r.status_code == 422, (what, r.text)
                detail = r.json()["detail"]
                assert detail.startswith(start) and "\n" not in detail, (what, detail)
            assert op.get("/api/status").json()["keep_in"] is None
        finally:
            op.delete("/api/lease")


def test_the_area_set_holds_the_boat_with_the_reason_on_the_status(live_server: LiveServer) -> None:
    server = live_server
    with server.client(OPERATOR) as op:
        assert op.post("/api/lease").status_code == 200
        link = Heartbeat(server, OPERATOR)
        try:
            _select_truth_target(op)
            assert _wait_for(lambda: op.get("/api/status").json()["track_state"] == "tracking", 10)
            # a 3 m square round the boat: once under way it would leave at once
            x, y = (op.get("/api/sim/truth").json()["usv"][k] for k in ("x_m", "y_m"))
            ring = [[x - 1.5, y - 1.5], [x + 1.5, y - 1.5], [x + 1.5, y + 1.5], [x - 1.5, y + 1.5], [x - 1.5, y - 1.5]]
            area = {"type": "Polygon", "coordinates": [ring]}
            assert op.put("/api/keep_in", json={"area": area, "margin_m": 0.5}).status_code == 200
            assert op.post("/api/arm").status_code == 200
            status = _wait_for(lambda: (s := op.get("/api/status").json())["reason"].startswith("keep-in: ") and s, 15)
            assert status, op.get("/api/status").json()
            assert status["mode"] == "hold" and status["armed"]
            # coasting to a stop, then held because the target (15 m ahead) is outside the square
            status = _wait_for(lambda: "target is outside" in (s := op.get("/api/status").json())["reason"] and s, 15)
            assert status, op.get("/api/status").json()["reason"]
            assert status["thrust"] == {"left_n": 0.0, "right_n": 0.0} and status["mode"] == "hold"
            there = op.get("/api/sim/truth").json()["usv"]
            assert abs(there["x_m"] - x) < 1.5 and abs(there["y_m"] - y) < 1.5, (there, x, y)  # it stopped inside
            assert op.put("/api/keep_in", json={}).status_code == 200
            assert _wait_for(lambda: not op.get("/api/status").json()["reason"].startswith("keep-in"), 5)
        finally:
            link.close()
            op.post("/api/disarm")
            op.delete("/api/lease")
            time.sleep(0.05)

"""The control lease: explicit take-over, holder-only heartbeats, link age and open links."""

from __future__ import annotations

import pytest

from usvdash.control.supervisor import SupervisorError
from usvdash.control.supervisor.lease import Lease


def test_acquire_counts_as_heartbeat_and_link_age_grows() -> None:
    lease = Lease()
    assert lease.holder is None and lease.link_age_s(10.0) is None
    assert lease.acquire("op1", take_over=False, now_s=10.0) is None
    assert lease.holder == "op1"
    assert lease.link_age_s(10.3) == pytest.approx(0.3)
    assert lease.acquire("op1", take_over=False, now_s=11.0) is None  # again: a heartbeat
    assert lease.link_age_s(11.0) == 0.0


def test_taking_over_must_be_explicit() -> None:
    lease = Lease()
    lease.acquire("op1", take_over=False, now_s=0.0)
    with pytest.raises(SupervisorError, match="held by 'op1'; send take_over") as exc:
        lease.acquire("op2", take_over=False, now_s=1.0)
    assert exc.value.reason == "lease_held"
    assert lease.holder == "op1"
    with pytest.raises(SupervisorError, match="take_over"):
        lease.acquire("op2", take_over=1, now_s=1.0)  # type: ignore[arg-type]  # strict bool
    assert lease.acquire("op2", take_over=True, now_s=1.0) == "op1"
    assert lease.holder == "op2"


def test_only_the_holders_heartbeats_count() -> None:
    lease = Lease()
    assert lease.heartbeat("op1", 0.0) is False  # nobody holds it
    lease.acquire("op1", take_over=False, now_s=0.0)
    assert lease.heartbeat("op2", 0.4) is False
    assert lease.link_age_s(0.6) == pytest.approx(0.6)
    assert lease.heartbeat("op1", 0.6) is True
    assert lease.link_age_s(0.6) == 0.0


def test_release_by_non_holder_changes_nothing_and_drop_releases_anyone() -> None:
    lease = Lease()
    lease.acquire("op1", take_over=False, now_s=0.0)
    assert lease.release("op2") is False and lease.holder == "op1"
    assert lease.release("op1") is True and lease.holder is None
    assert lease.release("op1") is False
    lease.acquire("op3", take_over=False, now_s=0.0)
    assert lease.drop() == "op3"
    assert lease.holder is None and lease.link_age_s(1.0) is None


def test_links_are_counted_per_client() -> None:
    lease = Lease()
    lease.acquire("op1", take_over=False, now_s=0.0)
    assert not lease.holder_link_open  # never opened
    assert lease.link_opened("op1") == 1
    assert lease.link_opened("op1") == 2  # a second tab
    lease.link_opened("op2")
    assert lease.holder_link_open
    assert lease.link_closed("op1") == 1 and lease.holder_link_open
    assert lease.link_closed("op1") == 0 and not lease.holder_link_open
    assert lease.link_closed("op1") == 0  # never below zero
    assert lease.links("op2") == 1 and lease.links("nobody") == 0


def test_require_names_client_action_and_holder() -> None:
    lease = Lease()
    with pytest.raises(SupervisorError, match="cannot change the target: client 'op2'.*nobody"):
        lease.require("op2", "change the target")
    lease.acquire("op1", take_over=False, now_s=0.0)
    with pytest.raises(SupervisorError, match="does not hold the control lease \\('op1' holds it\\)") as exc:
        lease.require("op2", "restart the world")
    assert exc.value.reason == "no_lease"
    lease.require("op1", "restart the world")


@pytest.mark.parametrize("bad", ["", None, 3])
def test_client_id_is_validated(bad: object) -> None:
    with pytest.raises(ValueError, match="client_id must be a non-empty string"):
        Lease().acquire(bad, take_over=False, now_s=0.0)  # type: ignore[arg-type]

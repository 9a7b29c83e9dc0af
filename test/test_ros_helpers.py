# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""The ROS tests' isolation (test/ros_helpers.py): a domain id stays claimed while any node
process of its test lives, even one that outlived the test."""
from __future__ import annotations

import fcntl
import subprocess
import sys

import pytest

from ros_helpers import LOCK_DIR, claim_domain_id


def _locked(domain_id: int) -> bool:
    """True if another holder has the id's lock (tried without blocking, released at once)."""
    with open(LOCK_DIR / f"{domain_id}.lock", "a+") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return True
        fcntl.flock(handle, fcntl.LOCK_UN)
        return False


def test_a_node_process_that_outlives_its_test_keeps_the_domain_claimed():
    claim = claim_domain_id()
    child = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"],
                             stdin=subprocess.PIPE, pass_fds=(claim.fileno(),))
    try:
        claim.release()  # the test ends; its node (the child) lives on
        assert _locked(claim.domain_id), "a later test could share a graph with the orphan"
    finally:
        child.stdin.close()
        child.wait(timeout=30)
    assert not _locked(claim.domain_id)  # free once the last holder is gone


def test_a_released_claim_is_free_for_the_next_test():
    claim = claim_domain_id()
    assert _locked(claim.domain_id)
    claim.release()
    claim.release()  # idempotent
    assert not _locked(claim.domain_id)
    with pytest.raises(ValueError):
        claim.fileno()  # released: no descriptor to hand on

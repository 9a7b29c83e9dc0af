# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""Release tooling: tools/override_pins.py (make test-noble) and the matplotlib-compat box plot."""
from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from quad_mpc_ros.plotting import labelled_boxplot, pyplot

REPO = Path(__file__).resolve().parent.parent


def _override_pins():
    spec = importlib.util.spec_from_file_location("override_pins",
                                                  REPO / "tools" / "override_pins.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_override_pins_substitutes_constrained_pins_and_keeps_the_rest(tmp_path):
    req = tmp_path / "requirements.txt"
    req.write_text("# comment\nnumpy==2.4.6\nPyYAML==6.0.4  # trailing\nosqp==1.1.3\n")
    test_req = tmp_path / "requirements-test.txt"
    test_req.write_text("pytest==9.2.0\n")
    constraints = tmp_path / "constraints.txt"
    constraints.write_text("# Noble\nnumpy==1.26.4\npyyaml==6.0.1\ncontourpy==1.0.7\n")
    tool = _override_pins()
    assert tool.combine(constraints, [req, test_req]) == [
        "numpy==1.26.4", "pyyaml==6.0.1", "osqp==1.1.3", "pytest==9.2.0", "contourpy==1.0.7"]
    out = subprocess.run([sys.executable, str(REPO / "tools" / "override_pins.py"),
                          str(constraints), str(req)], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["numpy==1.26.4", "pyyaml==6.0.1", "osqp==1.1.3",
                                  "contourpy==1.0.7"]


def test_noble_constraints_cover_noble_versions_and_differ_from_the_defaults():
    tool = _override_pins()
    noble = tool.read_pins(REPO / "constraints-noble.txt")
    assert noble["numpy"] == "numpy==1.26.4" and noble["scipy"] == "scipy==1.11.4"
    assert noble["pyyaml"] == "PyYAML==6.0.1" and noble["matplotlib"].startswith("matplotlib==3.")
    defaults = tool.read_pins(REPO / "requirements.txt") | tool.read_pins(
        REPO / "requirements-test.txt")
    # each constraint changes a pin (or adds one); a copy of the default would test nothing
    assert all(defaults.get(name) != pin for name, pin in noble.items())


def test_labelled_boxplot_labels_every_box():
    plt = pyplot()
    fig, ax = plt.subplots()
    try:
        labelled_boxplot(ax, [[1.0, 2.0, 3.0], [2.0, 5.0], [0.5]], ["a", "b", "c"])
        fig.canvas.draw()
        assert [t.get_text() for t in ax.get_xticklabels()] == ["a", "b", "c"]
        assert list(ax.get_xticks()) == [1, 2, 3]
        with pytest.raises(ValueError, match="3 boxes but 2 labels"):
            labelled_boxplot(ax, [[1.0], [2.0], [3.0]], ["a", "b"])
    finally:
        plt.close(fig)

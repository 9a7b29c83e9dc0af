# SPDX-License-Identifier: Apache-2.0
# Copyright 2026 The quad_mpc_ros Authors
"""``quad-mpc figures`` (quad_mpc_ros.figures): every figure the docs name is produced, the
numbers are written, and the PNG bytes do not depend on the run."""
from __future__ import annotations

import json
import re
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest

from quad_mpc_ros import figures
from quad_mpc_ros.cli import main as cli_main

ROOT = Path(__file__).resolve().parents[1]
FIGURE_REF = re.compile(r"figures/([A-Za-z0-9_.-]+\.png)")


def _doc_pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _named_figures() -> set[str]:
    """Every ``figures/NAME.png`` the README and the docs pages reference."""
    names: set[str] = set()
    for page in _doc_pages():
        names.update(FIGURE_REF.findall(page.read_text()))
    return names


@pytest.fixture(scope="module")
def quick_build(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("figures-quick")
    assert cli_main(["figures", "--quick", "--quiet", "--out", str(out)]) == 0
    return out


def test_docs_name_figures_and_the_committed_ones_exist():
    names = _named_figures()
    assert names, "the docs reference no figures"
    committed = ROOT / "docs" / "figures"
    missing = sorted(n for n in names if not (committed / n).is_file())
    assert not missing, f"docs reference figures not committed under docs/figures: {missing}"
    total = sum(p.stat().st_size for p in committed.glob("*.png"))
    assert total < 2_000_000, f"committed figures are {total} bytes (limit 2 MB)"


def test_quick_build_produces_every_figure_the_docs_name(quick_build):
    produced = {p.name for p in quick_build.glob("*.png")}
    missing = sorted(_named_figures() - produced)
    assert not missing, f"`quad-mpc figures --quick` does not produce {missing}"
    assert set(figures.FIGURE_FILES) <= produced
    for name in figures.FIGURE_FILES:
        data = (quick_build / name).read_bytes()
        assert data.startswith(b"\x89PNG") and b"tEXt" not in data and b"Matplotlib" not in data


def test_quick_summary_holds_the_numbers_behind_each_figure(quick_build):
    doc = json.loads((quick_build / figures.SUMMARY_FILE).read_text())
    assert doc["quick"] is True
    assert set(doc["figures"]) == set(figures.FIGURE_FILES)
    paper = doc["paper"]["weights"]
    # the paper mode is the paper's method: the known eq. 14 costs of both weight sets
    assert paper["paper-learned"]["cost"] == pytest.approx(1764.92, abs=0.01)
    assert paper["trial-and-error"]["cost"] > paper["paper-learned"]["cost"]
    assert set(doc["wind"]["modes"]) == set(figures.MODES) == set(doc["circle"]["modes"])
    rob = doc["robustness"]
    assert rob["suite"] == figures.QUICK.robustness_suite
    assert len(rob["results"]) == 4 and all(r["episodes"] == rob["scenarios"]
                                            for r in rob["results"].values())
    assert set(doc["tuners"]["tuners"]) == set(figures.QUICK.tuners)


def test_full_summary_committed_matches_the_docs():
    """The committed figures.json is a full build, and the docs quote its numbers."""
    doc = json.loads((ROOT / "docs" / "figures" / figures.SUMMARY_FILE).read_text())
    assert doc["quick"] is False
    assert doc["robustness"]["suite"] == figures.FULL.robustness_suite
    results = (ROOT / "docs" / "results.md").read_text()
    of = doc["robustness"]["results"]["paper-learned, offset-free"]["success_rate"]
    assert f"{100 * of:.0f} %" in results


def test_paper_figures_are_byte_identical_run_to_run(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for d in (a, b):
        d.mkdir()
        figures.paper_figures(d)
        for name in (figures.FIG3, figures.FIG5):
            figures.strip_png_text(d / name)
    for name in (figures.FIG3, figures.FIG5):
        assert (a / name).read_bytes() == (b / name).read_bytes()


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def test_strip_png_text_keeps_the_image_and_drops_text(tmp_path):
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt

    path = tmp_path / "x.png"
    fig, ax = plt.subplots(figsize=(1, 1))
    ax.plot([0, 1], [1, 0])
    fig.savefig(path, dpi=30, metadata={"Author": "someone"})
    plt.close(fig)
    before = mpimg.imread(path)
    assert b"tEXt" in path.read_bytes()
    figures.strip_png_text(path)
    assert b"tEXt" not in path.read_bytes()
    np.testing.assert_array_equal(mpimg.imread(path), before)


def test_strip_png_text_rejects_a_corrupt_file(tmp_path):
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    with pytest.raises(ValueError, match="not a PNG"):
        figures.strip_png_text(bad)
    broken = tmp_path / "crc.png"
    chunk = bytearray(_chunk(b"tEXt", b"a\x00b"))
    chunk[-1] ^= 0xFF
    broken.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(chunk))
    with pytest.raises(ValueError, match="corrupt"):
        figures.strip_png_text(broken)
    cut = tmp_path / "cut.png"
    cut.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00\x00")
    with pytest.raises(ValueError, match="truncated"):
        figures.strip_png_text(cut)

"""report.html: one self-contained file (no network) with every table and figure of the run;
checked in headless Chromium where it is installed; the Dask dashboard works with bokeh."""

from __future__ import annotations

import re
import shutil
import socket
import subprocess
import urllib.request

import numpy as np
import pytest

from tests.conftest import PID_PAPER_ENTRY, SMALL_STUDY
from wdr_control.output.report import REPORT
from wdr_control.runner import run_study
from wdr_control.settings import load_study


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    """A 60-s study with the paper PID only, figures as SVG."""
    tmp = tmp_path_factory.mktemp("report")
    p = tmp / "r.toml"
    p.write_text(SMALL_STUDY.format(name="r", duration=60.0) + PID_PAPER_ENTRY)
    _, out, _ = run_study(load_study(p), tmp / "out", log=lambda *a: None, fmt="svg")
    return out


def _html(out) -> str:
    return (out / REPORT).read_text(encoding="utf-8")


@pytest.mark.slow
def test_report_is_self_contained_with_every_table_and_figure(run_folder):
    html = _html(run_folder)
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", html, re.I)  # nothing fetched
    assert "<link" not in html and "<script" not in html
    figures = sorted(run_folder.glob("*.svg"))
    assert len(figures) >= 4
    assert html.count("<table>") == 3  # study, metrics, verdicts
    assert html.count("<img ") == len(figures)
    for f in figures:
        assert f"{f.name}:" in html
    assert html.count('src="data:image/svg+xml;base64,') == len(figures)


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("chromium") is None, reason="needs Debian's chromium package")
def test_report_renders_in_headless_chromium(run_folder, tmp_path):
    page = (run_folder / REPORT).as_uri()
    base = ["chromium", "--headless", "--disable-gpu", "--no-sandbox", f"--user-data-dir={tmp_path / 'profile'}"]
    dom = subprocess.run(base + ["--dump-dom", page], capture_output=True, text=True, timeout=120).stdout
    captions = re.findall(r"<caption>(.*?)</caption>", _html(run_folder))
    assert len(captions) == 3
    for c in captions:
        assert c in dom
    assert dom.count("<img ") == len(list(run_folder.glob("*.svg")))
    shot = tmp_path / "shot.png"
    subprocess.run(base + [f"--screenshot={shot}", "--window-size=1200,2400", page], capture_output=True, timeout=120)
    import matplotlib.image

    img = matplotlib.image.imread(shot)
    assert img.shape[0] >= 2000 and float(np.std(img[..., :3])) > 0.05  # not a blank page
    dark = (img[..., :3].mean(axis=2) < 0.5).mean(axis=1)
    assert (dark[1200:] > 0).sum() > 100  # the figures, below the tables, were drawn


def _port_free(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) != 0


@pytest.mark.slow
def test_dask_dashboard_serves_with_bokeh():
    pytest.importorskip("bokeh")
    pytest.importorskip("distributed")
    if not _port_free(8787):
        pytest.skip("port 8787 in use")
    from distributed import Client

    from wdr_control.sweep.engines import local_cluster

    cluster = local_cluster(1, dashboard=True)
    try:
        with Client(cluster, security=cluster.security) as client:
            link = client.dashboard_link
            assert link.startswith("http://127.0.0.1:8787")
            with urllib.request.urlopen(link, timeout=30) as r:
                assert r.status == 200 and b"Dask" in r.read()
    finally:
        cluster.close()


def test_dask_extra_pulls_bokeh_and_the_template_ships():
    import tomllib
    from pathlib import Path

    py = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    assert any(d.startswith("bokeh") for d in py["project"]["optional-dependencies"]["dask"])
    assert any(d.startswith("jinja2") for d in py["project"]["dependencies"])
    assert "output/templates/*.j2" in py["tool"]["setuptools"]["package-data"]["wdr_control"]

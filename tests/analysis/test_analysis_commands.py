"""write_networks / write_stats / write_report on a short synthetic results folder."""

from __future__ import annotations

import base64
import csv
import re
from html.parser import HTMLParser

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402

import analysis_cases as ac  # noqa: E402
from tracdem.analysis.commands import select_frames, write_networks, write_report, write_stats  # noqa: E402
from tracdem.analysis.stats import frame_statistics  # noqa: E402


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    frames = [ac.three_particles(time=0.0, step=0), ac.four_particles(time=0.05, step=5),
              ac.random_packing(24, seed=3, time=0.1, step=10)]
    return ac.write_results(tmp_path_factory.mktemp("run") / "out", frames)


def test_select_frames():
    times = [0.0, 0.05, 0.1]
    assert select_frames(times) == [2]
    assert select_frames(times, "all") == [0, 1, 2]
    assert select_frames(times, 0.06) == [1]
    assert select_frames(times, "0.01") == [0]
    assert select_frames(times, [0.1, 0.09, 0.0]) == [2, 0]
    assert select_frames([], None) == []
    with pytest.raises(ValueError):
        select_frames(times, "soon")


def test_write_networks_last_frame(results, tmp_path):
    paths = write_networks(results, out_dir=tmp_path / "nets", dpi=40)
    names = sorted(p.name for p in paths)
    assert names == ["contacts_00002.csv", "contacts_00002.graphml", "networks_00002_force-area-traction.png"]
    for p in paths:
        assert p.exists() and p.stat().st_size > 0 and p.parent == tmp_path / "nets"
    with open(tmp_path / "nets" / "contacts_00002.csv") as fh:
        assert sum(1 for _ in csv.reader(fh)) == 1 + ac.random_packing(24, seed=3).contacts.i.shape[0]


def test_write_networks_options(results, tmp_path):
    paths = write_networks(results, frame=0.04, quantity="traction", threshold="mean", formats=("png", "svg"),
                           out_dir=tmp_path, data=False, dpi=40)
    assert [p.name for p in paths] == ["networks_00001_traction_above-mean.png",
                                       "networks_00001_traction_above-mean.svg"]
    assert "<svg" in paths[1].read_text()[:1000]
    paths = write_networks(results, frame="all", quantity="force,area", out_dir=tmp_path / "all", data=False,
                           speed=False, dpi=30)
    assert [p.name for p in paths] == [f"networks_0000{k}_force-area.png" for k in range(3)]
    with pytest.raises(ValueError):
        write_networks(results, quantity="pressure", out_dir=tmp_path)


def test_write_networks_default_folder(tmp_path):
    folder = ac.write_results(tmp_path / "r", [ac.three_particles()])
    paths = write_networks(folder, dpi=30, data=False, speed=False)
    assert paths == [folder / "networks" / "networks_00000_force-area-traction.png"]


def test_write_stats(results, tmp_path):
    out = tmp_path / "stats.csv"
    rows = write_stats(results, out)
    assert len(rows) == 3
    with open(out) as fh:
        got = list(csv.DictReader(fh))
    assert [float(r["time [s]"]) for r in got] == [0.0, 0.05, 0.1]
    assert [int(r["frame"]) for r in got] == [0, 1, 2]
    direct = frame_statistics(ac.four_particles(time=0.05, step=5), density=[ac.RHO])
    assert float(got[1]["mean_force [N]"]) == direct["mean_force"]
    assert float(got[1]["stress_yy [Pa]"]) == pytest.approx(direct["stress_yy"], rel=1e-12)
    assert float(got[1]["coordination"]) == 2.0
    assert rows[1]["n_particles"] == 4
    rows = write_stats(results)  # default: <results>/stats.csv
    assert (results / "stats.csv").exists()


class _Collector(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags: list[str] = []
        self.srcs: list[str] = []
        self.hrefs: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        a = dict(attrs)
        if "src" in a:
            self.srcs.append(a["src"])
        if "href" in a:
            self.hrefs.append(a["href"])


def test_write_report_is_self_contained(results, tmp_path):
    out = write_report(results, tmp_path / "report.html", dpi=40, sequence_frames=3)
    assert out == tmp_path / "report.html"
    text = out.read_text(encoding="utf-8")
    parser = _Collector()
    parser.feed(text)
    assert parser.tags.count("img") >= 5
    assert all(h.startswith("#") for h in parser.hrefs)  # links only within the page (its contents)
    assert "<script" not in text and "<link" not in text
    for src in parser.srcs:  # every figure is embedded
        m = re.match(r"data:(image/png|image/svg\+xml);base64,(.+)$", src)
        assert m, src[:60]
        raw = base64.b64decode(m.group(2), validate=True)
        assert raw[:8] == b"\x89PNG\r\n\x1a\n" if m.group(1) == "image/png" else b"<svg" in raw[:2000]
    assert {m.split(";")[0] for m in parser.srcs} == {"data:image/png", "data:image/svg+xml"}
    # the scenario, the statistics and the chains are there
    assert "synthetic heap" in text and "[simulation]" in text
    assert "coordination" in text and "spearman_force_traction" in text and "mean_traction [Pa]" in text
    assert "force chains" in text and "traction chains" in text
    assert "t = 0.1 s" in text


def test_write_report_default_path_and_empty_file(tmp_path):
    folder = ac.write_results(tmp_path / "one", [ac.column()], scenario=None)
    out = write_report(folder, dpi=30, chains=False)
    assert out == folder / "report.html"
    assert "one" in out.read_text()
    from tracdem.io.results import ResultsWriter

    with ResultsWriter(tmp_path / "empty", capacity=1):
        pass
    out = write_report(tmp_path / "empty", dpi=30)
    assert "no frames" in out.read_text()


def test_the_five_line_example_of_the_docs_runs(results, tmp_path, monkeypatch):
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "networks.md").read_text()
    code = re.search(r"## Five lines\s+```python\n(.*?)```", doc, re.S).group(1)
    assert len(code.strip().splitlines()) <= 5
    monkeypatch.chdir(tmp_path)
    exec(compile(code.replace('"out/slide_box"', repr(str(results))), "networks.md", "exec"), {})
    assert (tmp_path / "networks.png").read_bytes()[:4] == b"\x89PNG"

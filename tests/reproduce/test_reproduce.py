"""``tracdem reproduce``: the case list, the quick hertz and binary-stacks cases end to end (their claims must
hold), and checks that fail when fed a perturbed result.

The two cases run once per module through ``reproduce_command`` (the function behind the CLI command), on the
CPU, into a temporary folder: about 30 s together on one core. The other cases take minutes (quick) to hours
(full) and are run by ``tracdem reproduce all --quick``, not here; their checks are tested on made-up results.
"""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
import tomllib

import pytest

from tracdem.reproduce import CASES, get_case
from tracdem.reproduce.cases import Case, run_case
from tracdem.reproduce.command import reproduce_command
from tracdem.reproduce.report import write_page
from tracdem.reproduce.runner import SCENARIOS, load_variant, toml_dumps


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    code = reproduce_command("hertz,binary-stacks", out=out, quick=True, docs=out / "page.md")
    results = {r["name"]: r for r in json.loads((out / "claims.json").read_text())}
    return code, out, results


def test_list(capsys):
    assert reproduce_command(None, list_cases_=True) == 0
    text = capsys.readouterr().out
    for name in ("hertz", "binary-stacks", "septenary", "spheres-4-cases", "cubes-slide-box", "large-network"):
        assert name in text


def test_list_from_python_m():
    p = subprocess.run([sys.executable, "-m", "tracdem.reproduce", "--list"], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    assert "large-network" in p.stdout and "hertz" in p.stdout


def test_cli_list_when_wired():
    """``tracdem reproduce --list`` through the typer app lists every case by its name."""
    from typer.testing import CliRunner

    from tracdem.cli import app

    res = CliRunner().invoke(app, ["reproduce", "--list"])
    assert res.exit_code == 0, res.output
    from tracdem.reproduce.cases import CASES

    for name in CASES:
        assert name in res.output, name


def test_unknown_case_is_an_error():
    assert reproduce_command("no-such-case", quick=True) == 2
    assert reproduce_command(None) == 2


def test_quick_hertz_and_binary_stacks_hold(quick_run):
    code, out, results = quick_run
    for name in ("hertz", "binary-stacks"):
        r = results[name]
        failed = [c for c in r["claims"] if c["holds"] is False]
        assert r["error"] is None, r["error"]
        assert not failed, failed
        assert r["ok"] and len([c for c in r["claims"] if c["holds"] is not None]) >= 5
        assert r["figures"] and all((out / name).joinpath(p.split("/")[-1]).exists() for p in r["figures"])
    assert code == 0
    page = (out / "page.md").read_text()
    assert "paper says" in page and "### hertz" in page and "### binary-stacks" in page
    assert (out / "reproduction.md").exists()


def test_quick_binary_stacks_numbers(quick_run):
    """The paper's numbers are in the table (98.1 Pa / 1.00 cm^2, 130.8 Pa / 0.75 cm^2, > 196.2 Pa, falls)."""
    _, _, results = quick_run
    claims = {c["name"]: c for c in results["binary-stacks"]["claims"]}
    assert claims["vertical: cube-cube mean traction"]["value"] == pytest.approx(98.1, rel=0.01)
    assert claims["overhang: cube-cube contact area"]["value"] == pytest.approx(0.75, rel=0.01)
    assert claims["topple: mean traction while the top cube tips (minimum over the frames)"]["value"] > 196.2
    assert claims["topple: the top cube falls (ends on the floor)"]["holds"] is True


def _failed(claims) -> set[str]:
    return {c.name for c in claims if c.holds is False}


def test_perturbed_binary_stacks_fail(quick_run):
    _, _, results = quick_run
    m = results["binary-stacks"]["measured"]
    check = get_case("binary-stacks").check
    assert not _failed(check(m, True))
    bad = copy.deepcopy(m)
    bad["vertical"]["traction"] *= 1.02  # 2 % off 98.1 Pa
    bad["overhang"]["area"] = 1.0e-4  # the full face instead of 0.75 cm^2
    bad["topple"]["min_tipping_traction"] = 150.0
    bad["topple"]["final_top_y"] = 0.015  # still on the bottom cube
    assert _failed(check(bad, True)) == {
        "vertical: cube-cube mean traction", "overhang: cube-cube contact area",
        "topple: mean traction while the top cube tips (minimum over the frames)",
        "topple: the top cube falls (ends on the floor)"}


def test_perturbed_hertz_fails(quick_run):
    _, _, results = quick_run
    m = results["hertz"]["measured"]
    check = get_case("hertz").check
    assert not _failed(check(m, True))
    bad = dict(m, z_max_over_a=0.48, force_rel_error=1e-3, monotone=False)
    assert _failed(check(bad, True)) == {
        "depth of the largest shear stress on the axis (nu = 0.33)",
        "F(d) of the engine = 4/3 E* sqrt(R) d^1.5 (max rel. error, d <= 0.1 R)",
        "d uniquely defines F, V, A and P_mean (all strictly increasing in d)"}
    assert _failed(check(dict(m, z_max_over_a=math.nan), True))  # a missing number fails


def test_perturbed_network_claims_fail():
    """The septenary, sphere and slide-box checks on made-up results: the paper's picture holds, its opposite
    fails."""
    good = {"same_max": False, "max_force": 19.6, "traction_at_max_force": 4.5e4, "area_at_max_force": 4.3e-4,
            "max_traction": 9.3e4, "force_at_max_traction": 17.0, "area_at_max_traction": 1.8e-4,
            "jaccard": 0.0, "spearman": 0.55, "force_area_spearman": 0.77, "max_force_traction_rank": 0.0,
            "n_pair_contacts": 9, "kinetic_energy": 1e-6}
    sept = get_case("septenary").check
    assert not _failed(sept(good, False))
    assert _failed(sept(dict(good, same_max=True, jaccard=1.0, max_force_traction_rank=4 / 9), False)) == {
        "the contact with the largest force is not the one with the largest traction",
        "top-10 % force and top-10 % traction contacts mostly differ (Jaccard)",
        "the largest force has the lowest contact pressure (rank of its traction from the lowest)"}
    ranked = {c.name: c.measured for c in sept(dict(good, max_force_traction_rank=4 / 9), False)}
    assert ranked["the largest force has the lowest contact pressure (rank of its traction from the lowest)"] == \
        "5th lowest of 9"

    large = dict(good, counts=[102, 172, 282, 300, 300], corner_distance_top_force=0.08,
                 corner_distance_top_traction=0.15, corner_distance_all=0.12, surface_depth_top_force=0.05,
                 surface_depth_top_traction=0.02, face_face_traction=2e3, other_traction=8e3,
                 top_traction_non_face=0.95, all_non_face=0.7)
    check = get_case("large-network").check
    assert not _failed(check(large, True))
    flipped = dict(large, counts=[60, 172, 282, 300, 300], corner_distance_top_force=0.15,
                   corner_distance_top_traction=0.08, surface_depth_top_traction=0.08, face_face_traction=9e3)
    assert len(_failed(check(flipped, True))) == 5

    conservative = {"n_particles": 575, "mean_traction": 0.2274e6, "max_rel_dev_law": 1e-12,
                    "max_rel_dev_0_2274": 0.01, "spearman_force_area": 1.0, "cv_traction": 0.006}
    varied = {"frac_off_law": 0.95, "cv_traction": 1.5}
    m = {"conservative": conservative, **{c: varied for c in ("damped-frictionless", "undamped-frictional",
                                                              "damped-frictional")}}
    spheres = get_case("spheres-4-cases").check
    assert not _failed(spheres(m, True))
    m["conservative"] = dict(conservative, max_rel_dev_law=0.05, mean_traction=0.25e6)
    m["damped-frictional"] = dict(varied, frac_off_law=0.0)
    assert len(_failed(spheres(m, True))) == 3


def test_a_failing_case_exits_nonzero(tmp_path, monkeypatch):
    """A claim that fails makes the case fail and the command exit with 1; a run that raises is a failed case."""
    from tracdem.reproduce import cases

    def measure(out_dir, quick):
        return {"vertical": 1.0}, [], ["made up"]

    def check(m, quick):
        from tracdem.reproduce.claims import approx

        return [approx("a number", 98.1, 97.0 * m["vertical"], unit="Pa", rel=0.01)]

    def boom(out_dir, quick):
        raise RuntimeError("the simulation blew up")

    monkeypatch.setitem(cases.CASES, "fake", Case("fake", "a case that fails", "-", (), measure, check, "-", "-"))
    monkeypatch.setitem(cases.CASES, "boom", Case("boom", "a run that raises", "-", (), boom, check, "-", "-"))
    r = run_case(cases.CASES["fake"], tmp_path / "fake", True)
    assert not r.ok and [c.name for c in r.failed] == ["a number"]
    r2 = run_case(cases.CASES["boom"], tmp_path / "boom", True)
    assert not r2.ok and "blew up" in r2.error
    assert reproduce_command("fake", out=tmp_path, quick=True) == 1
    assert "**NO**" in (tmp_path / "reproduction.md").read_text()


def test_page_keeps_other_blocks(tmp_path, quick_run):
    """Writing the page for one case and mode keeps the blocks of the other cases and modes."""
    from tracdem.reproduce.claims import CaseResult, true

    page = tmp_path / "reproduction.md"
    a = CaseResult("hertz", "Hertz", quick=True, claims=[true("x", "p", "m", True)], wall_time=1.0)
    b = CaseResult("septenary", "Seven cubes", quick=False, claims=[true("y", "p", "m", False)], wall_time=2.0)
    write_page([a, b], page)
    write_page([CaseResult("hertz", "Hertz again", quick=True, claims=[true("z", "p", "m", True)])], page)
    text = page.read_text()
    assert "Hertz again" in text and "Seven cubes" in text and "| x |" not in text
    assert text.index("## Quick versions") < text.index("Hertz again") < text.index("## Full versions")
    assert text.index("## Full versions") < text.index("Seven cubes")


def test_scenario_files_round_trip_and_quick_variants():
    for path in sorted(SCENARIOS.glob("*.toml")):
        data = tomllib.loads(path.read_text())
        assert tomllib.loads(toml_dumps(data, "a header\nof two lines")) == data, path.name
    from tracdem.reproduce import slidebox, spheres

    sc = load_variant(SCENARIOS / "large-network.toml", slidebox._large_quick)
    assert [i.total for i in sc.scene.inlets] == [102, 70, 110, 18]
    assert [i.start for i in sc.scene.inlets] == [0.0, 0.25, 0.5, 0.75] and sc.run.end_time == 1.25
    assert sc.scene.inertia_factor == 1.8
    assert sc.text.startswith("# Reduced (--quick) variant of large-network.toml")
    full = load_variant(SCENARIOS / "large-network.toml")
    assert sum(i.total for i in full.scene.inlets) == 2000 and full.run.end_time == 5.0
    assert load_variant(SCENARIOS / "cubes-slide-box.toml", slidebox._cubes_quick).scene.capacity == 250
    assert load_variant(SCENARIOS / "spheres-conservative.toml", spheres._quick).scene.capacity == 575
    assert set(CASES) == {"hertz", "binary-stacks", "septenary", "spheres-4-cases", "cubes-slide-box",
                          "large-network"}


@pytest.mark.parametrize("name", ["cubes-slide-box", "large-network", "demo-cubes-slide-box"])
def test_new_scenarios_run_a_few_steps(name):
    """The scenario files of this package load and step (STYLE 11: scenarios are tested)."""
    import numpy as np

    from tracdem.simulation import Simulation

    sc = load_variant(SCENARIOS / f"{name}.toml")
    sim = Simulation(sc.scene, dt=sc.run.dt, seed=sc.run.seed, output_interval=sc.run.output_interval)
    sim.step(200)
    fr = sim.frame()
    assert len(fr.particles) >= 1 and np.all(np.isfinite(fr.particles.position))
    # inserted in the inlet box at -0.5 m/s and falling freely so far
    assert np.all(fr.particles.position[:, 1] > 0.39) and np.all(fr.particles.velocity[:, 1] < -0.49)

"""The claims table on the terminal (rich) and the reproduction page (markdown: docs/reproduction.md).

The page has one section per mode, quick (``tracdem reproduce all --quick``) and full (``tracdem reproduce all``),
and in each one block per case: the command, wall time and machine, the scenario files, the figures, the table
"paper says / we measured / holds" and the notes. Every block sits between HTML comment markers, so that a run
rewrites only the blocks of the cases and the mode it ran and keeps the others as they were (the quick section
is committed; the full one is filled in when someone runs the full versions).
"""

from __future__ import annotations

import datetime as _dt
import json
import re
import shutil
from pathlib import Path

from tracdem.reproduce.claims import CaseResult

MODES = ("quick", "full")
_BLOCK = re.compile(r"<!-- case:(quick|full):([a-z0-9-]+) -->\n(.*?)<!-- /case -->\n", re.S)


def _wall(seconds: float) -> str:
    if not seconds == seconds:  # NaN
        return "-"
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.2f} h"


# ---------------------------------------------------------------------------------------------- terminal
def print_table(results: list[CaseResult], console=None) -> None:
    """One table of every claim (case, claim, paper says, we measured, holds) and a line per case."""
    from rich.console import Console
    from rich.table import Table

    console = console or Console(highlight=False)
    table = Table(title="tracdem reproduce: the paper's claims", show_lines=False, expand=False)
    for col, kw in (("case", {"style": "bold", "no_wrap": True}), ("claim", {"overflow": "fold", "max_width": 70}),
                    ("paper says", {"overflow": "fold", "max_width": 32}),
                    ("we measured", {"overflow": "fold", "max_width": 36}), ("holds", {"justify": "center"})):
        table.add_column(col, **kw)
    for r in results:
        first = True
        if r.error:
            table.add_row(r.name, "the run", "-", r.error, "[bold red]NO[/]")
            first = False
        for c in r.claims:
            style = {True: "[green]yes[/]", False: "[bold red]NO[/]", None: "[dim]-[/]"}[c.holds]
            table.add_row(r.name if first else "", c.name, c.paper, c.measured, style)
            first = False
        table.add_section()
    console.print(table)
    for r in results:
        n, held = len(r.checks), sum(1 for c in r.checks if c.holds)
        state = "[green]holds[/]" if r.ok else "[bold red]FAILS[/]"
        err = f"; error: {r.error}" if r.error else ""
        console.print(f"{r.name}{' (quick)' if r.quick else ''}: {held}/{n} claims hold, {state}; wall time "
                      f"{_wall(r.wall_time)}; results in {r.out_dir}{err}")


def write_json(results: list[CaseResult], path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps([r.as_dict() for r in results], indent=1), encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------------------- markdown
def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def case_block(r: CaseResult, figure_links: list[str]) -> str:
    """The markdown of one case (without its markers)."""
    from tracdem.reproduce.cases import CASES

    case = CASES.get(r.name)
    n, held = len(r.checks), sum(1 for c in r.checks if c.holds)
    verdict = ("all claims hold" if r.ok else "**the run failed**" if r.error
               else f"**{n - held} of {n} claims fail**")
    lines = [f"### {r.name}: {r.title} (paper {r.paper_section})", ""]
    lines.append(f"- command: `{r.command}`")
    lines.append(f"- wall time: {_wall(r.wall_time)} on {r.machine}")
    lines.append(f"- run on: {_dt.date.today().isoformat()}, tracdem {__import__('tracdem').__version__}")
    if r.scenarios:
        lines.append("- scenario files: " + ", ".join(f"[`scenarios/{s}`](../scenarios/{s})" for s in r.scenarios))
    if case is not None:
        lines.append(f"- cost on one CPU core: full version {case.full_cost}, quick version {case.quick_cost}")
    lines.append(f"- verdict: {held}/{n} claims hold: {verdict}")
    lines.append("")
    if r.error:
        lines += [f"The run failed: `{_cell(r.error)}`", ""]
    for link in figure_links:
        lines.append(f"![{Path(link).stem}]({link})")
        lines.append("")
    if r.claims:
        lines += ["| claim | paper says | we measured | holds |", "| --- | --- | --- | --- |"]
        for c in r.claims:
            tol = f" (tolerance {c.tolerance})" if c.tolerance and c.holds is not None else ""
            lines.append(f"| {_cell(c.name)} | {_cell(c.paper)} | {_cell(c.measured)}{_cell(tol)} | "
                         f"{'**NO**' if c.holds is False else c.verdict} |")
        lines.append("")
    if r.notes:
        lines += [f"- {n}" for n in r.notes] + [""]
    return "\n".join(lines)


def _header() -> str:
    from tracdem.reproduce.cases import CASES

    rows = "\n".join(f"| [`{c.name}`](#{c.name}) | {c.paper_section} | {c.title} | {c.full_cost} | "
                     f"{c.quick_cost} |" for c in CASES.values())
    return f"""# Reproducing the paper

<!-- Generated by `tracdem reproduce all [--quick]` (src/tracdem/reproduce/report.py). Each case block below is
rewritten by the run of its case and mode; edit the code, not this page. -->

Every result of the paper (D. N. Wilke, *Traction chain networks: Insights beyond force chain networks for
non-spherical particle systems*; its scenarios as fixed in [The paper's scenarios](#the-papers-scenarios) below,
its physics in `docs/physics.md`) is one case of `tracdem reproduce`: it runs its scenario file(s) from
`scenarios/`, draws the paper's figures, checks the paper's claims as numbers and prints a verdict per claim.

    tracdem reproduce --list              # the cases
    tracdem reproduce NAME [--quick]      # one case; results and figures in out/reproduce[-quick]/NAME
    tracdem reproduce all [--quick]       # every case; rewrites this page's section of that mode

The command exits with status 1 when a claim fails. `--quick` runs a reduced version of each case (fewer
particles, shorter time) that finishes in minutes on one CPU core and checks what it can; the reductions are
given per case. The quick section below is committed; the full section is written when someone runs
`tracdem reproduce all` (the large network takes about half an hour on one CPU core).

A claim's "paper says" is the paper's number or statement; "we measured" is this code's value (with its deviation
from the paper's number), and "holds" is the verdict with the tolerance stated. A "-" in "holds" marks a value
reported for context, without a verdict. Wall times depend on the machine and on what else runs on it; each
block names the machine it ran on.

| case | paper | what | full version | quick version |
| --- | --- | --- | --- | --- |
{rows}

## The paper's scenarios

Every scenario of the paper ships as a scenario file in `scenarios/`, run by one command (see the cases above).
Values come from the paper (section 4 unless stated) except where marked *interpretation*: the paper shows some
set-ups only in figures that are not available, and gives no contact parameters for some cases, so this page
fixes them. Polyhedral stiffnesses are in SI: the paper's 5000 / 2500 "N/m^3" are `k_v = 5e7` and
`k_t,v = 2.5e7` N/m^3 (`docs/physics.md`, "Units of the paper's polyhedral stiffness"). Gravity is -9.81 m/s^2
along -y. Time steps: tracdem may use a larger stable step than the paper's, or choose one where the paper states
none, where it shows the same result.

### 1. Binary cube stacks (paper 4.2.1), the "unit tests for DEM codes"

- Two cubes of side 10 mm, density 1000 kg/m^3 (weight 0.00981 N each); the bottom cube rests on a floor plane.
- Vertical stack: the top cube exactly above the bottom one. Overhang: shifted 2.5 mm along x. Topple: shifted
  5.0 mm (its centre of mass exactly above the bottom cube's edge).
- Time step: the paper's is 1e-6 s; tracdem may use a larger stable step where it shows the same result (the
  files take `dt = "auto"`).
- *Interpretation* (the paper gives none for this case): `k_v = 5e7` N/m^3, `k_t,v = 2.5e7` N/m^3, restitution
  0.1, friction 0.5 particle-particle and particle-wall, run until at rest (0.5 s).
- Expected (paper, quasi-static): contact force 0.00981 N in all three. Mean traction of the cube-cube contact:
  vertical 98.1 Pa (area 1.00 cm^2); overhang 130.8 Pa (area 0.75 cm^2); topple above 196.2 Pa while the top
  cube tips over the edge and falls.
- Files: `scenarios/binary-stack-vertical.toml`, `-overhang.toml`, `-topple.toml`.

### 2. Septenary system (paper 4.2.2)

- Seven aluminium cubes of side 50 mm, weight 3.375 N each (density 2752 kg/m^3), fed into a container with a
  100 mm x 100 mm floor from a height of 450 mm with an initial velocity of -1 m/s.
- *Interpretation*: the cubes are released one at a time every 0.25 s from (x, z) positions drawn inside the
  footprint with a fixed seed, with random orientations; the container walls are 600 mm tall (in the file:
  infinite planes with an open top).
- Particle-wall: mu_s = mu_k = 0.6, e = 0.4, `k_v = 5e7`, `k_t,v = 2.5e7` N/m^3. Particle-particle: mu_k = 0.0,
  e = 0.1, the same stiffnesses. Time step 5e-5 s.
- Expected (paper): once settled, the contact carrying the largest force is not the contact with the largest
  traction; the largest forces sit on large contact areas with low traction.
- File: `scenarios/septenary.toml`.

### 3. Slide box (paper section 4, figure "tiltbox")

- *Interpretation* of the set-up figure: a container 0.40 m wide (x), 0.50 m tall (y), 0.05 m deep (z, the
  paper's out-of-page direction). Its floor is a plane inclined at 20 degrees, from (x = 0, y = 0.146) down to
  (x = 0.40, y = 0) across the full depth, so that particles slide to the bottom-right corner. The inlet (the
  paper's grey area) is the box x in [0.02, 0.20], y in [0.40, 0.48], z in [0, 0.05] m: particles appear there at
  random non-overlapping positions (random orientations for cubes) with velocity (0, -0.5, 0) m/s at a steady
  rate.
- Common parameters (paper): particle-wall mu_s = mu_k = 1.0, e = 0.01, rolling 0.01; particle-particle rolling
  0.001.
- Spheres: diameter 14 mm, density 2000 kg/m^3, `k_n = 5000` N/m, `k_t = 2500` N/m (walls and pairs), 1150
  particles inserted over the first second, run for 1 s.
- Cubes: side 10 mm, density 2000 kg/m^3, `k_v = 5e7`, `k_t,v = 2.5e7` N/m^3.

#### 3a. Four sphere cases (paper 4.1), each 1 s

| case | particle-particle mu_k | particle-particle e |
| --- | --- | --- |
| conservative | 0.0 | 1.0 |
| damped frictionless | 0.0 | 0.01 |
| undamped frictional | 1.0 | 1.0 |
| damped frictional | 1.0 | 0.01 |

Expected (paper): in the conservative case the traction of every particle-particle contact is
`k_n / (pi R) = 0.2274 MPa` (R = 7 mm), so the traction network is uniform and the force and area networks are
scaled copies of each other; in the three other cases the traction network varies (damping alone: only contacts
that are moving; friction: static contacts too). Files: `scenarios/spheres-*.toml`,
`scenarios/spheres-4-cases.sweep.toml`.

#### 3b. Cubes filling the slide box (paper figure "force_traction_chains")

About 1150 cubes after 2 s, with the common parameters above and particle-particle mu_k = 1.0, e = 0.01. File:
`scenarios/cubes-slide-box.toml` (and the smaller `scenarios/demo-cubes-slide-box.toml`).

#### 3c. Large network: 2000 cubes, 5 s (paper 4.2.3)

- Particle-wall mu_s = mu_k = 0.1, e = 0.1, rolling 0.1; particle-particle mu_k = 0.4, e = 0.4, rolling 0.1.
- The paper's "modified inertia tensor": `inertia_factor = 1.8`, BlazeDEM-GPU's bounding-sphere moments for a
  cube (`docs/physics.md`, "Mass properties").
- Insertion: about 680 cubes by 1 s, 1150 by 2 s, 1880 by 3 s, 2000 by 4 s, then none. Figures at 1, 2, 3, 4 and
  5 s: speed, force chain network, traction chain network (planar x-y view).
- Expected (paper): the largest forces build up in the bottom-right corner; the largest tractions are spatially
  distinct from them, more towards the free surface (edge contacts); face-to-face contacts lower the traction.
- File: `scenarios/large-network.toml`.

### 4. Hertz background figures (paper 2.1.1)

A sphere against a rigid plane, penetration 0 to 10 % of the radius: F(d), A(d), V(d) and the mean pressure
P_mean(d) from the Hertz relations (`docs/physics.md`, "Spheres: Hertz-Mindlin"); and the maximum shear stress
field below a Hertz contact in the half-space (nu = 0.33), drawn as a photoelastic-like fringe picture. Check: the
maximum shear stress on the axis lies at a depth of about 0.49 a.
"""


def _section(mode: str) -> str:
    if mode == "quick":
        return "## Quick versions (`tracdem reproduce all --quick`)\n"
    return "## Full versions (`tracdem reproduce all`)\n"


def write_page(results: list[CaseResult], page: Path, *, copy_figures: bool = True) -> Path:
    """Write (or update) the reproduction page ``page`` with ``results``; figures are copied next to it into
    ``<page stem>/<mode>/<case>/`` (with ``copy_figures``) or linked where they are."""
    from tracdem.reproduce.cases import CASES

    page = Path(page)
    page.parent.mkdir(parents=True, exist_ok=True)
    blocks: dict[tuple[str, str], str] = {}
    if page.exists():
        for mode, name, body in _BLOCK.findall(page.read_text(encoding="utf-8")):
            blocks[(mode, name)] = body
    for r in results:
        mode = "quick" if r.quick else "full"
        links = []
        for fig in r.figures:
            fig = Path(fig)
            if copy_figures:
                dest_dir = page.parent / page.stem / mode / r.name
                dest_dir.mkdir(parents=True, exist_ok=True)
                dest = dest_dir / fig.name
                if fig.resolve() != dest.resolve():
                    shutil.copyfile(fig, dest)
                links.append(dest.relative_to(page.parent).as_posix())
            else:
                links.append(_relative(fig, page.parent))
        blocks[(mode, r.name)] = case_block(r, links)
    out = [_header()]
    for mode in MODES:
        out.append(_section(mode))
        names = [n for n in CASES if (mode, n) in blocks]
        names += sorted(n for m, n in blocks if m == mode and n not in CASES)
        if not names:
            out.append(f"Not run yet: `tracdem reproduce all{' --quick' if mode == 'quick' else ''}` writes this "
                       f"section.\n")
        for name in names:
            out.append(f'<a id="{name}"></a>\n' if mode == "quick" else "")
            out.append(f"<!-- case:{mode}:{name} -->\n{blocks[(mode, name)].rstrip()}\n\n<!-- /case -->\n")
    text = "\n".join(out)
    page.write_text(text, encoding="utf-8")
    return page


def _relative(path: Path, base: Path) -> str:
    import os

    return Path(os.path.relpath(Path(path).resolve(), Path(base).resolve())).as_posix()


__all__ = ["case_block", "print_table", "write_json", "write_page"]

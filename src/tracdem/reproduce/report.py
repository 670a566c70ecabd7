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

Every result of the paper (`shared/paper/traction-chain-networks.tex`; the scenarios as fixed in
`shared/spec/paper-scenarios.md`) is one case of `tracdem reproduce`: it runs its scenario file(s) from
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

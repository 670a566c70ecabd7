"""Every core on the CPU: a step's kernels launched over T disjoint ranges from a pool of threads.

Warp runs a CPU kernel as one serial loop, but its launches are ctypes calls that release the GIL: T launches of
one kernel over disjoint index ranges, from T Python threads, run in parallel. Each kernel that may be split
takes an ``offset`` argument (its index is ``wp.tid() + offset``) and writes only rows of its own range, so no
two threads write the same memory, and each particle's force is summed in one fixed order, so the results are
bitwise the same for any T (``tracdem.engine.step.force_mode``). Kernels with atomics (the cell binning, the
incoming lists' counts, the scans) stay single launches.

Sphere scenes ("owned"): thread t owns the particles of range t. A step is two phases: the pairs crossing from a
range into a later one (``owned_ranges``: about a layer of cells), a barrier, then each thread its range's sums
(the crossing pairs it receives, its own pairs, its walls) and its particles' integration. Polyhedra ("slots"):
(contact kernels, each pair to its slot) | (the gather, then the integrator, on the same ranges).

Ranges are balanced by work: the pair kernel's by list pairs (each particle weighs 1 + its row of the half
list), the wall kernel's by wall rows, the gather's and the integrator's by particles (all by the pair ranges in
an "owned" step); they are made at each list build (between steps, where the host may read the list). The main
thread takes the first range of each phase itself. After 16 steps on one plan, each thread's launches of a phase
are captured as one CPU graph (``Simulation._plan``), replayed with one call.

``threads`` comes from ``Simulation(threads=...)``, ``simulation.threads`` in a scenario, ``--threads`` on the
command line, or the environment variable ``TRACDEM_THREADS``; the default is the number of cores this process
may use (``os.sched_getaffinity``), but no more than one thread per 2,000 spheres (150 polyhedra) of the scene's
capacity, and while inlets fill it, no more ranges than one per as many active particles: below that a range's
launch costs more than its work. An explicit count is used as given. T = 1 launches each kernel once (and replays a plain step as one captured
graph). On CUDA the kernels run once over all indices: the GPU is parallel already.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import warp as wp

#: the environment variable that sets the default thread count
ENV = "TRACDEM_THREADS"


def available_cores() -> int:
    """The cores this process may run on (``os.sched_getaffinity``; ``os.cpu_count`` where that is missing)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


#: the default thread count leaves out threads that would get less work than this each (particles of a sphere
#: scene, of a polyhedron scene): a range's launch costs about 10 us, a sphere's contacts about 0.3 us a step;
#: below 300 cubes two threads were slower than one (the paper's 2,000-cube case while it fills). With the
#: default count, a scene that fills from inlets uses fewer ranges while few particles are in (``ranges_for``)
MIN_PER_THREAD = {"spheres": 2000, "polyhedra": 150}

#: the wall rows' build is split over the threads from this many active particles on (measured: 64,000 spheres
#: 13.5 -> 7.3 ms on two threads; 1,150 cubes 0.43 -> 0.59 ms, the ranges' launches costing more than they gain)
WALL_BUILD_SPLIT = 8000


def ranges_for(threads: int, active: int, polyhedra: bool, explicit: bool) -> int:
    """How many ranges a step is split into with ``active`` particles in: ``threads`` when the count was given,
    else no more than one per ``MIN_PER_THREAD`` (results do not depend on it)."""
    if explicit:
        return threads
    return max(1, min(threads, int(active) // MIN_PER_THREAD["polyhedra" if polyhedra else "spheres"]))


def given_count(threads: int | str | None) -> int | str | None:
    """The thread count the caller or ``$TRACDEM_THREADS`` gives (None: neither, the default applies)."""
    if threads is None:
        env = os.environ.get(ENV)
        return env if env not in (None, "") else None
    return threads


def thread_count(threads: int | str | None, device, particles: int | None = None, polyhedra: bool = False) -> int:
    """The thread count to use: ``threads`` if given, else ``$TRACDEM_THREADS``, else the available cores, then
    no more than one thread per ``MIN_PER_THREAD`` particles (a small scene runs faster on one); 1 on CUDA.
    Raises ValueError for a count that is not a positive integer (the caller names the field)."""
    threads = given_count(threads)
    if threads is None:
        threads = available_cores()
        if particles is not None:
            threads = ranges_for(threads, particles, polyhedra, explicit=False)
    try:
        t = int(threads)
        if isinstance(threads, float) and threads != t:
            raise ValueError
    except (TypeError, ValueError):
        raise ValueError(f"must be a positive whole number of threads, got {threads!r}") from None
    if t < 1:
        raise ValueError(f"must be >= 1, got {threads!r}")
    return 1 if not wp.get_device(device).is_cpu else t


def balanced_ranges(weights: np.ndarray, parts: int) -> list[tuple[int, int]]:
    """``parts`` consecutive index ranges [a, b) covering ``len(weights)`` items with about equal total weight
    each (empty ranges dropped)."""
    n = int(weights.shape[0])
    if parts <= 1 or n == 0:
        return [(0, n)] if n else []
    cum = np.cumsum(np.asarray(weights, dtype=np.float64))
    total = float(cum[-1])
    cuts = [0] + [int(np.searchsorted(cum, total * k / parts, side="left")) + 1 for k in range(1, parts)] + [n]
    cuts = np.minimum(np.maximum.accumulate(np.asarray(cuts)), n)
    return [(int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:]) if b > a]


def owned_ranges(nbr, pairs: list[tuple[int, int]]) -> dict[str, list[tuple[int, int]]]:
    """For a threaded sphere step ("owned": ``tracdem.engine.step.force_mode``) over the particle ranges ``pairs``:
    "crossing", for each range [a, b) whose rows hold pairs (i, j) with j >= b, the part [c, b) from the first
    such row (the CROSS phase runs over it, ``hi`` = b); "initial", for each range [a, b) that receives such pairs
    from earlier rows, the part [a, e) up to the last particle receiving one (its sums start there,
    ``gather_crossing``; the others' are zero, as the integrator left them). With particles stored in cell order,
    both are about one layer of cells. Read from the list on the host, at each list build."""
    count = nbr.count.numpy()
    n = count.shape[0]
    total = int(nbr.total_pairs)
    pj = nbr.j.numpy()[:total]
    pi = np.repeat(np.arange(n, dtype=np.int64), count[:n])[:total]  # the rows are stored in particle order
    crossing, initial = [], []
    for a, b in pairs:  # an empty range (b, b), (a, a) where there is none: range t stays thread t's
        lo, hi = np.searchsorted(pi, a), np.searchsorted(pi, b)
        out = pj[lo:hi] >= b
        crossing.append((int(pi[lo:hi][out].min()), b) if out.any() else (b, b))
        into = (pj[:lo] >= a) & (pj[:lo] < b)
        initial.append((a, int(pj[:lo][into].max()) + 1) if into.any() else (a, a))
    return {"crossing": crossing, "initial": initial}


class RangeBalance:
    """The pair ranges balanced by the threads' measured times: each particle's weight (its pairs, walls) times a
    cost factor per slot, which each list build corrects by how long each range's contact kernels took against
    its weight (touching pairs cost several times those in the skin only; a polyhedron against a wall more).
    Where the ranges fall does not change the results, only the time."""

    def __init__(self, capacity: int):
        self.cost = np.ones(int(capacity))
        self._ranges: list[tuple[int, int]] = []
        self._weights: list[float] = []
        self._time = np.zeros(0)

    def add(self, t: int, seconds: float) -> None:
        """Range t's contact kernels took ``seconds`` (one step; a thread writes only its own entry)."""
        if t < self._time.shape[0]:
            self._time[t] += seconds

    def reset(self) -> None:
        """Forget the factors (the particles moved to other slots)."""
        self.cost[:] = 1.0
        self._ranges, self._weights, self._time = [], [], np.zeros(0)

    def update(self) -> None:
        """Correct the factors of each range's particles by its time per weight against the mean (square root:
        half a step towards it, so that noise does not swing the cuts), within [1/4, 4]."""
        tau, w = self._time, np.asarray(self._weights)
        if len(self._ranges) > 1 and tau.shape[0] == len(self._ranges) and np.all(tau > 0) and np.all(w > 0):
            rate = (tau / w) / (tau.sum() / w.sum())
            for (a, b), r in zip(self._ranges, rate):
                self.cost[a:b] *= np.sqrt(r)
            np.clip(self.cost, 0.25, 4.0, out=self.cost)
        self._time = np.zeros(len(self._ranges))

    def ranges(self, weights: np.ndarray, parts: int) -> list[tuple[int, int]]:
        """``balanced_ranges`` of the weights times the factors; their times are measured from now on."""
        w = np.asarray(weights, dtype=np.float64) * self.cost[:len(weights)]
        self._ranges = balanced_ranges(w, parts)
        self._weights = [float(w[a:b].sum()) for a, b in self._ranges]
        self._time = np.zeros(len(self._ranges))
        return self._ranges


class ThreadPool:
    """T - 1 worker threads and the main thread running the ranges of one phase at a time."""

    def __init__(self, threads: int):
        self.threads = int(threads)
        self._pool = ThreadPoolExecutor(self.threads - 1, thread_name_prefix="tracdem") if self.threads > 1 else None

    def run(self, jobs: list) -> None:
        """Run ``jobs`` (callables, one per range) in parallel; the main thread runs the first. Returns when all
        are done (the phase's barrier); an exception in any is raised here."""
        if not jobs:
            return
        if self._pool is None or len(jobs) == 1:
            for job in jobs:
                job()
            return
        futures = [self._pool.submit(job) for job in jobs[1:]]
        jobs[0]()
        for f in futures:
            f.result()

    def launch(self, kernel, args: list, ranges: list[tuple[int, int]], device) -> None:
        """One kernel over ``ranges`` (its last argument the offset), now, not recorded (list builds)."""
        def job(a, b):
            return lambda: wp.launch(kernel, dim=b - a, inputs=args + [a], device=device)

        self.run([job(a, b) for a, b in ranges])

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False)
            self._pool = None


def record_ranges(kernel, inputs: list, outputs: list, ranges: list[tuple[int, int]], device) -> list:
    """Recorded commands of ``kernel`` over each range: its ``offset`` argument set to the range's start (and a
    ``hi`` argument, where it has one, to the range's end); None for an empty range."""
    names = [a.label for a in kernel.adj.args]
    at = names.index("offset")
    end = names.index("hi") if "hi" in names else None  # a kernel that needs its range's end
    cmds = []
    for a, b in ranges:
        if b <= a:
            cmds.append(None)  # an empty range: nothing to run, the other ranges keep their threads
            continue
        args = list(inputs) + list(outputs)
        args[at] = a
        if end is not None:
            args[end] = b
        cmds.append(wp.launch(kernel, dim=b - a, inputs=args[:len(inputs)], outputs=args[len(inputs):],
                              device=device, record_cmd=True))
    return cmds

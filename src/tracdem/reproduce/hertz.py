"""The Hertz background of the paper (section 2.1.1) as closed forms, their numerical reference, and the case.

A sphere of (effective) radius ``R`` pressed by ``d`` into a half-space, effective modulus ``E*``
(``1/E* = (1 - nu_s^2)/E_s + (1 - nu_p^2)/E_p``; a rigid plane: ``E* = E_s / (1 - nu_s^2)``). Paper 2.1.1:

    a = sqrt(R d)                      contact radius                       (m)
    A = pi R d = pi a^2                contact area                         (m^2)
    F = 4/3 E* R^(1/2) d^(3/2)         normal force                         (N)
    p(r) = p_max (1 - r^2/a^2)^(1/2)   pressure on the contact              (Pa)
    p_max = 3 F / (2 pi a^2)           maximum pressure (p0)                (Pa)
    P_mean = F / (pi a^2) = 2/3 p_max  mean pressure                        (Pa)
    V = pi d^2 (3 R - d) / 3           overlap volume                       (m^3)

The paper's ``V`` is the volume of the spherical cap of height ``d`` cut off by the undeformed plane,
``pi d^2 (3R - d) / 3 = pi d^2 (R - d/3)``: the geometric overlap of the rigid sphere and the plane, which is what
the engine reports as a sphere-wall contact's ``volume`` (``collide.geometry.cap_volume``). It is not the volume
displaced in the elastic Hertz solution. ``A`` is the Hertz area ``pi R d``, half the area ``pi (2 R d - d^2)`` of
the circle in which the rigid sphere meets the plane: the engine reports it with the option ``area = "hertz"``.

Subsurface stresses (tension positive, z > 0 into the half-space, r the distance from the axis). Johnson,
*Contact Mechanics* (1985), eq. 3.44 (Huber 1904), with ``u`` the positive root of ``r^2/(a^2 + u) + z^2/u = 1``,
``u = ((r^2 + z^2 - a^2) + sqrt((r^2 + z^2 - a^2)^2 + 4 a^2 z^2)) / 2``:

    s_r/p0  = (1-2nu)/3 (a^2/r^2) (1 - (z/sqrt u)^3) + (z/sqrt u)^3 a^2 u / (u^2 + a^2 z^2)
              + (z/sqrt u) [ (1-nu) u / (a^2+u) + (1+nu) (sqrt u / a) atan(a / sqrt u) - 2 ]
    s_t/p0  = -(1-2nu)/3 (a^2/r^2) (1 - (z/sqrt u)^3)
              - (z/sqrt u) [ 2 nu + (1-nu) u / (a^2+u) - (1+nu) (sqrt u / a) atan(a / sqrt u) ]
    s_z/p0  = -(z/sqrt u)^3 a^2 u / (u^2 + a^2 z^2)
    t_rz/p0 = -(r z^2 / (u^2 + a^2 z^2)) (a^2 sqrt u / (a^2 + u))

and on the axis (eq. 3.45) ``s_z/p0 = -(1 + z^2/a^2)^-1``, ``s_r/p0 = s_t/p0 = -(1+nu)(1 - (z/a) atan(a/z)) +
(1/2)(1 + z^2/a^2)^-1``. The maximum shear stress is ``tau_1 = (s_1 - s_3) / 2`` of the principal stresses; on the
axis ``tau_1 = |s_z - s_r| / 2``, largest at ``z = 0.48 a`` for nu = 0.3 (Johnson) and at ``0.49 a`` for
nu = 0.33 (the paper).

Reference for the closed forms (tests/reproduce/test_hertz_theory.py): the Boussinesq solution of a normal point
force ``P`` on the half-space (Johnson eq. 3.18; rho = sqrt(r^2 + z^2)),

    s_r = P/(2 pi) [ (1-2nu) (1 - z/rho) / r^2 - 3 z r^2 / rho^5 ],
    s_t = -P/(2 pi) (1-2nu) [ (1 - z/rho) / r^2 - z / rho^3 ],
    s_z = -3 P z^3 / (2 pi rho^5),      t_rz = -3 P r z^2 / (2 pi rho^5),

integrated over the Hertz pressure by Gauss-Legendre quadrature (``r = a sin(phi)`` takes the square root out
of the integrand). ``(1 - z/rho) / r^2`` is evaluated as ``1 / (rho (rho + z))`` (no cancellation near r = 0).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

# ---------------------------------------------------------------------------------------------- closed forms


def contact_radius(radius: float, depth):
    """Hertz contact radius ``a = sqrt(R d)`` (m)."""
    return np.sqrt(radius * np.asarray(depth, dtype=np.float64))


def contact_area(radius: float, depth):
    """Hertz contact area ``A = pi R d`` (m^2)."""
    return math.pi * radius * np.asarray(depth, dtype=np.float64)


def normal_force(e_star: float, radius: float, depth):
    """Hertz force ``F = 4/3 E* sqrt(R) d^1.5`` (N)."""
    d = np.asarray(depth, dtype=np.float64)
    return 4.0 / 3.0 * e_star * math.sqrt(radius) * d**1.5


def overlap_volume(radius: float, depth):
    """The paper's overlap volume ``V = pi d^2 (3R - d) / 3`` (m^3): the spherical cap of height d."""
    d = np.asarray(depth, dtype=np.float64)
    return math.pi * d * d * (3.0 * radius - d) / 3.0


def max_pressure(force, a):
    """``p_max = 3 F / (2 pi a^2)`` (Pa)."""
    return 1.5 * np.asarray(force, dtype=np.float64) / (math.pi * np.asarray(a, dtype=np.float64) ** 2)


def mean_pressure(force, a):
    """``P_mean = F / (pi a^2)`` (Pa)."""
    return np.asarray(force, dtype=np.float64) / (math.pi * np.asarray(a, dtype=np.float64) ** 2)


def effective_modulus(e1: float, nu1: float, e2: float | None = None, nu2: float = 0.0) -> float:
    """``E*`` from ``1/E* = (1 - nu1^2)/E1 + (1 - nu2^2)/E2`` (Pa); ``e2 = None`` is a rigid plane."""
    inv = (1.0 - nu1 * nu1) / e1 + (0.0 if e2 is None else (1.0 - nu2 * nu2) / e2)
    return 1.0 / inv


def subsurface_stresses(r, z, *, a: float = 1.0, nu: float = 0.33, p0: float = 1.0):
    """Stresses below a Hertz contact (Johnson eq. 3.44; see the module docstring), tension positive.

    ``r``, ``z``: arrays (broadcast) of the distance from the axis and the depth (m, z >= 0). Returns
    ``(s_r, s_theta, s_z, t_rz)`` in the unit of ``p0``. On the axis (r = 0) the limit r -> 0 is used; at the
    surface (z = 0) the stresses are the limits z -> 0+.
    """
    r, z = np.broadcast_arrays(np.abs(np.asarray(r, dtype=np.float64)), np.asarray(z, dtype=np.float64))
    r = r.copy()
    z = np.maximum(z, 1e-12 * a)
    s = r * r + z * z - a * a
    root = np.sqrt(s * s + 4.0 * a * a * z * z)
    # u = (s + root) / 2, written without cancellation where s < 0 (inside the contact's cylinder, near z = 0)
    u = np.where(s >= 0.0, 0.5 * (s + root), 2.0 * a * a * z * z / np.maximum(root - s, 1e-300))
    su = np.sqrt(u)
    q = z / su  # z / sqrt(u), in (0, 1]
    big = a * a * u / (u * u + a * a * z * z)
    at = (su / a) * np.arctan(a / su)
    axis = r < 1e-6 * a
    rr = np.where(axis, 1.0, r)
    # (a^2 / r^2) (1 - q^3): its limit on the axis is 3/2 a^2 / (a^2 + z^2)
    first = np.where(axis, 1.5 * a * a / (a * a + z * z), (a * a / (rr * rr)) * (1.0 - q**3))
    c = (1.0 - 2.0 * nu) / 3.0
    s_r = c * first + q**3 * big + q * ((1.0 - nu) * u / (a * a + u) + (1.0 + nu) * at - 2.0)
    s_t = -c * first - q * (2.0 * nu + (1.0 - nu) * u / (a * a + u) - (1.0 + nu) * at)
    s_z = -(q**3) * big
    t_rz = -(r * z * z / (u * u + a * a * z * z)) * (a * a * su / (a * a + u))
    return p0 * s_r, p0 * s_t, p0 * s_z, p0 * t_rz


def axis_stresses(z, *, a: float = 1.0, nu: float = 0.33, p0: float = 1.0):
    """Stresses on the axis (Johnson eq. 3.45): ``(s_r = s_theta, s_z)`` in the unit of ``p0``."""
    z = np.maximum(np.asarray(z, dtype=np.float64), 1e-300)
    s_z = -1.0 / (1.0 + (z / a) ** 2)
    s_r = -(1.0 + nu) * (1.0 - (z / a) * np.arctan(a / z)) + 0.5 / (1.0 + (z / a) ** 2)
    return p0 * s_r, p0 * s_z


def max_shear(s_r, s_t, s_z, t_rz):
    """``tau_1 = (s_1 - s_3) / 2`` of the axisymmetric stress state (principal stresses: ``s_theta`` and the two of
    the r-z plane)."""
    mid = 0.5 * (s_r + s_z)
    rad = np.sqrt((0.5 * (s_r - s_z)) ** 2 + t_rz**2)
    hi = np.maximum(mid + rad, s_t)
    lo = np.minimum(mid - rad, s_t)
    return 0.5 * (hi - lo)


def axis_max_shear(nu: float = 0.33) -> tuple[float, float]:
    """Depth ``z/a`` and value ``tau_1/p0`` of the largest shear stress on the axis."""
    from scipy.optimize import minimize_scalar

    def neg(zz: float) -> float:
        s_r, s_z = axis_stresses(zz, nu=nu)
        return -0.5 * abs(float(s_z - s_r))

    res = minimize_scalar(neg, bounds=(0.05, 3.0), method="bounded", options={"xatol": 1e-10})
    return float(res.x), float(-res.fun)


# ---------------------------------------------------------------------------------------------- reference


def _gauss(n: int, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (hi - lo) * x + 0.5 * (hi + lo), 0.5 * (hi - lo) * w


def integrated_force(*, a: float = 1.0, p0: float = 1.0, n: int = 64) -> float:
    """``int_0^a p(r) 2 pi r dr`` by quadrature (N; equals ``2/3 pi a^2 p0``)."""
    phi, w = _gauss(n, 0.0, 0.5 * math.pi)
    r = a * np.sin(phi)
    p = p0 * np.cos(phi)
    return float(np.sum(w * p * 2.0 * math.pi * r * a * np.cos(phi)))


def boussinesq(r, z, *, nu: float, load: float = 1.0):
    """Stresses of a normal point force ``load`` (N, pressing on the surface), at horizontal distance ``r`` and
    depth ``z`` (m): ``(s_r, s_theta, s_z, t_rz)`` in Pa, tension positive (Johnson eq. 3.18)."""
    r = np.asarray(r, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    rho = np.sqrt(r * r + z * z)
    g = 1.0 / (rho * (rho + z))  # (1 - z/rho) / r^2
    k = load / (2.0 * math.pi)
    s_r = k * ((1.0 - 2.0 * nu) * g - 3.0 * z * r * r / rho**5)
    s_t = -k * (1.0 - 2.0 * nu) * (g - z / rho**3)
    s_z = -3.0 * k * z**3 / rho**5
    t_rz = -3.0 * k * r * z * z / rho**5
    return s_r, s_t, s_z, t_rz


def integrated_axis_stresses(z: float, *, a: float = 1.0, nu: float = 0.33, p0: float = 1.0,
                             n: int = 400) -> tuple[float, float]:
    """``(s_r, s_z)`` on the axis at depth ``z`` from Boussinesq rings over the Hertz pressure (quadrature).
    A ring of radius s gives the axis the isotropic in-plane stress ``(s_r + s_theta) / 2``."""
    phi, w = _gauss(n, 0.0, 0.5 * math.pi)
    s = a * np.sin(phi)
    dP = p0 * np.cos(phi) * 2.0 * math.pi * s * a * np.cos(phi) * w  # ring loads (N)
    br, bt, bz, _ = boussinesq(s, np.full_like(s, z), nu=nu)
    return float(np.sum(dP * 0.5 * (br + bt))), float(np.sum(dP * bz))


def integrated_stresses(r: float, z: float, *, a: float = 1.0, nu: float = 0.33, p0: float = 1.0,
                        n_r: int = 200, n_phi: int = 256) -> tuple[float, float, float, float]:
    """``(s_r, s_theta, s_z, t_rz)`` at ``(r, 0, z)`` by superposing Boussinesq point loads over the pressed
    disc (Gauss-Legendre in ``s = a sin(phi)`` and in the angle, using the mirror symmetry y -> -y)."""
    th, wt = _gauss(n_r, 0.0, 0.5 * math.pi)
    ang, wa = _gauss(n_phi, 0.0, math.pi)
    s = (a * np.sin(th))[:, None]
    dA = (a * np.cos(th) * wt)[:, None] * s * (2.0 * wa)[None, :]  # both halves of the disc
    load = p0 * np.cos(th)[:, None] * dA
    hx = r - s * np.cos(ang)[None, :]
    hy = -s * np.sin(ang)[None, :]
    rr = np.hypot(hx, hy)
    br, bt, bz, brz = boussinesq(rr, np.full_like(rr, z), nu=nu)
    safe = np.where(rr > 0.0, rr, 1.0)
    c, sn = np.where(rr > 0.0, hx / safe, 1.0), np.where(rr > 0.0, hy / safe, 0.0)
    sxx = br * c * c + bt * sn * sn
    syy = br * sn * sn + bt * c * c
    sxz = brz * c
    return (float(np.sum(load * sxx)), float(np.sum(load * syy)), float(np.sum(load * bz)),
            float(np.sum(load * sxz)))


# ---------------------------------------------------------------------------------------------- the case

#: the case's sphere and material: the slide box's sphere radius, aluminium-like E and the paper's nu = 0.33
RADIUS = 0.007  # m
YOUNGS = 70.0e9  # Pa
POISSON = 0.33
DENSITY = 2700.0  # kg/m^3
MAX_DEPTH_FRACTION = 0.1  # the paper's "up to 10 %" of the radius


def simulate_pressed_sphere(depths: np.ndarray, *, device: str = "cpu") -> dict[str, np.ndarray]:
    """The engine's sphere-wall contact with the Hertz law and the Hertzian area, one sphere per depth (m), each
    pressed ``d`` into the floor plane y = 0 (a row of spheres far apart, no gravity, at rest): the contact table
    of the first frame gives depth, area, volume and force."""
    from tracdem import ContactModel, Scene
    from tracdem.scene.model import InitialOverlapWarning
    from tracdem.simulation import Simulation

    depths = np.asarray(depths, dtype=np.float64)
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("sphere", density=DENSITY, youngs_modulus=YOUNGS, poisson_ratio=POISSON)
    model = ContactModel(model="hertz", restitution=1.0, area="hertz")
    sc.set_contact("particle-particle", model)
    sc.set_contact("particle-wall", model)
    sc.add_plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    pos = [[3.0 * RADIUS * k, RADIUS - d, 0.0] for k, d in enumerate(depths)]
    sc.add_spheres(pos, RADIUS, material="sphere")
    with warnings.catch_warnings():  # the spheres are pressed into the floor on purpose
        warnings.simplefilter("ignore", InitialOverlapWarning)
        ct = Simulation(sc, dt="auto", device=device).frame().contacts
    wall = np.flatnonzero(np.asarray(ct.j) < 0)
    order = wall[np.argsort(np.asarray(ct.i)[wall])]
    return {"depth": np.asarray(ct.depth)[order], "area": np.asarray(ct.area)[order],
            "volume": np.asarray(ct.volume)[order],
            "force": np.linalg.norm(np.asarray(ct.force)[order], axis=1),
            "n_pair_contacts": np.array(int(np.count_nonzero(np.asarray(ct.j) >= 0)))}


def measure(out_dir: Path, quick: bool) -> tuple[dict, list[Path], list[str]]:
    """Run the Hertz case: theory, the engine's pressed spheres, the subsurface field; write the figures."""
    from tracdem.plot.hertz import plot_hertz_curves, plot_shear_fringes

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    n = 11 if quick else 41
    depths = np.linspace(0.0, MAX_DEPTH_FRACTION * RADIUS, n)[1:]
    sim = simulate_pressed_sphere(depths)
    e_star = effective_modulus(YOUNGS, POISSON)  # rigid plane
    theory = {"force": normal_force(e_star, RADIUS, depths), "area": contact_area(RADIUS, depths),
              "volume": overlap_volume(RADIUS, depths)}
    a = contact_radius(RADIUS, depths)
    theory["p_mean"] = mean_pressure(theory["force"], a)
    sim["p_mean"] = sim["force"] / sim["area"]
    z_max, tau_max = axis_max_shear(POISSON)
    # the closed forms against the quadrature of the Hertz pressure (force, axis stresses at the maximum)
    f_int = integrated_force()
    sr_i, sz_i = integrated_axis_stresses(z_max, nu=POISSON)
    sr_c, sz_c = axis_stresses(z_max, nu=POISSON)
    # the full field (eq. 3.44) against the quadrature, at a point off the axis
    probe = (0.8, 0.5)
    field_c = np.array(subsurface_stresses(*probe, nu=POISSON), dtype=np.float64).ravel()
    field_i = np.array(integrated_stresses(*probe, nu=POISSON))
    # the maximum of tau_1 over the whole field (grid) and where it is
    rg, zg = np.meshgrid(np.linspace(0.0, 2.0, 201), np.linspace(0.005, 2.0, 400))
    tau = max_shear(*subsurface_stresses(rg, zg, nu=POISSON))
    k = int(np.argmax(tau))
    rel = {q: float(np.max(np.abs(sim[q] / theory[q] - 1.0))) for q in ("force", "area", "volume", "p_mean")}
    figures = [
        plot_hertz_curves(depths, theory, sim, radius=RADIUS, e_star=e_star,
                          path=out_dir / "hertz_F_A_V_P.png"),
        plot_shear_fringes(nu=POISSON, path=out_dir / "hertz_shear_fringes.png", z_max=z_max, tau_max=tau_max),
    ]
    measured = {
        "n_depths": int(depths.size), "max_depth_fraction": float(depths[-1] / RADIUS),
        "force_rel_error": rel["force"], "area_rel_error": rel["area"], "volume_rel_error": rel["volume"],
        "p_mean_rel_error": rel["p_mean"],
        "p_mean_over_p_max": float(np.max(np.abs(theory["p_mean"] / max_pressure(theory["force"], a)
                                                 - 2.0 / 3.0))),
        "monotone": bool(all(np.all(np.diff(sim[q]) > 0.0) for q in ("force", "area", "volume", "p_mean"))),
        "depth_rel_error": float(np.max(np.abs(sim["depth"] / depths - 1.0))),
        "n_pair_contacts": int(sim["n_pair_contacts"]),
        "z_max_over_a": z_max, "tau_max_over_p0": tau_max,
        "field_max_r_over_a": float(rg.flat[k]), "field_max_z_over_a": float(zg.flat[k]),
        "field_max_tau_over_p0": float(tau.flat[k]),
        "force_integral_rel_error": abs(f_int / (2.0 / 3.0 * math.pi) - 1.0),
        "axis_stress_integral_error": max(abs(sr_i - float(sr_c)), abs(sz_i - float(sz_c))),
        "field_integral_error": float(np.max(np.abs(field_c - field_i))),
    }
    notes = [
        f"Sphere R = {RADIUS * 1e3:g} mm, E = {YOUNGS / 1e9:g} GPa, nu = {POISSON} (the paper's nu; the figure is "
        f"drawn in the paper's normalised form, so E and R only set the scales) pressed into a rigid plane, "
        f"E* = E / (1 - nu^2) = {e_star / 1e9:.4g} GPa; {depths.size} penetrations up to "
        f"{MAX_DEPTH_FRACTION:g} R.",
        "Simulated: the engine's sphere-wall contact with `model = \"hertz\"`, `area = \"hertz\"`, evaluated at "
        "prescribed penetrations (one sphere per depth, at rest, no gravity): the first frame's contact table.",
        "V is the paper's `pi d^2 (3R - d) / 3`, the spherical cap cut off by the plane (the geometric overlap, "
        "which the engine reports as `volume`), not a volume of the elastic solution. A is the Hertz area "
        "`pi R d`, half the geometric intersection circle `pi (2 R d - d^2)`.",
        f"Subsurface field: Johnson (1985) eq. 3.44 / 3.45, checked against the quadrature of Boussinesq's point "
        f"load over the Hertz pressure (on the axis and at (r, z) = {probe} a).",
    ]
    return measured, figures, notes


def check(m: dict, quick: bool) -> list:
    from tracdem.reproduce.claims import approx, below, info, true

    tol = 1e-9  # float64 kernels: the law and the area are the closed forms themselves
    return [
        below("F(d) of the engine = 4/3 E* sqrt(R) d^1.5 (max rel. error, d <= 0.1 R)", tol, m["force_rel_error"],
              paper_text="F = 4/3 E* R^1/2 d^3/2"),
        below("A(d) of the engine = pi R d (max rel. error)", tol, m["area_rel_error"], paper_text="A = pi R d"),
        below("V(d) of the engine = pi d^2 (3R - d) / 3 (max rel. error)", tol, m["volume_rel_error"],
              paper_text="V = pi d^2 (3R - d) / 3"),
        below("P_mean(d) = F / A of the engine (max rel. error)", tol, m["p_mean_rel_error"],
              paper_text="P_mean = F / (pi a^2)"),
        true("d uniquely defines F, V, A and P_mean (all strictly increasing in d)", "yes",
             "yes" if m["monotone"] else "no", m["monotone"]),
        approx("depth of the largest shear stress on the axis (nu = 0.33)", 0.49, m["z_max_over_a"],
               unit="a", abs_tol=0.005, paper_text="z = 0.49 a"),
        info("largest shear stress on the axis (Johnson: 0.31 p0 for nu = 0.3)", "-", m["tau_max_over_p0"],
             unit="p0"),
        info("largest shear stress in the whole field: where", "-",
             f"r = {m['field_max_r_over_a']:.3f} a, z = {m['field_max_z_over_a']:.3f} a"),
        below("closed form F = 2/3 pi a^2 p0 vs quadrature of p(r) (rel.)", 1e-10, m["force_integral_rel_error"],
              paper_text="p_max = 3 F / (2 pi a^2)"),
        below("axis stresses eq. 3.45 vs quadrature of Boussinesq (abs., p0)", 1e-10,
              m["axis_stress_integral_error"], paper_text="-"),
        below("field eq. 3.44 vs quadrature of Boussinesq (abs., p0)", 1e-10,
              m["field_integral_error"], paper_text="-"),
    ]

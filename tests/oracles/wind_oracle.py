#!/usr/bin/env python3
"""`shearguard wind`/`trim` against SciPy: vortex rings (quad, ellipk/ellipe), OB/Vicroy, ISA.

Independent SciPy oracle for the shearguard wind field and ISA.

Checks the release binary's CLI output against numerics that share no code with the Rust crate:

1. Vortex rings (`paper-nominal`, `schultz-two-ring`; exact kernel, ground image):
   (a) direct Biot-Savart line integral of every filament with `scipy.integrate.quad`,
   (b) the closed form of wind.md §1.2 with `scipy.special.ellipk/ellipe` (parameter m = k^2),
   at pseudo-random points (fixed seed) spanning +-2R around each axis and 1-900 m AGL, outside
   1.2 core radii of every filament and image, plus a few points on and near the axis (where the
   Rust switches to its axis series) and on the ground (w = 0).
   Asserts |(a) - (b)| <= 1e-7 m/s and |CLI - (a)| <= 1e-6 m/s, per component.
2. Oseguera-Bowles and Vicroy (wind.md §2.1, §2.2): the published closed forms below the fade
   start must match the CLI to 1e-6 relative; the CLI field's divergence by central differences
   (0.5 m step) must be below 1e-4 1/s at 5 points.
3. ISA (troposphere): density from the trim's EAS (rho = 1.225 (EAS/TAS)^2) and pressure from its
   CAS (subsonic compressible pitot formula) at several trim heights, against the ISA formulas.

Conventions (wind.md §1.2-1.5): Gamma > 0 is downflow on the axis; the image ring sits at -Z with
-Gamma; NED wind = (u dN/r, u dE/r, -w), u radial outward, w up; D = -height above ground.

Usage: wind_oracle.py [--bin PATH] (default: $SHEARGUARD_BIN or target/release/shearguard).
Exit status 0 when every check passes, 1 on any failure (each one listed), 2 on a setup error.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
from scipy import integrate, optimize, special

import oracle_common as oc
from oracle_common import Report

REPO = oc.REPO
SEED = 20240613
N_RANDOM_POINTS = 60          # per ring scenario
QUAD_EPSABS = 1e-10
TOL_QUAD_VS_CLOSED = 1e-7     # m/s, per component
TOL_CLI_VS_QUAD = 1e-6        # m/s, per component
TOL_ANALYTIC_REL = 1e-6       # relative to |V| (plus a 1e-9 m/s floor)
TOL_DIVERGENCE = 1e-4         # 1/s
DIV_STEP_M = 0.5
TOL_ISA_REL = 1e-6
CORE_MARGIN = 1.2             # skip points within this many core radii of a filament

# Vicroy's published vertical-shape constants (wind.md §2.2).
VICROY_C1 = -0.15
VICROY_C2 = -3.2175

# ISA troposphere (ISO 2533 / ICAO Doc 7488).
ISA_T0, ISA_P0, ISA_RHO0 = 288.15, 101325.0, 1.225
ISA_L, ISA_R, ISA_G0, ISA_GAMMA = 0.0065, 287.05287, 9.80665, 1.4


class Cli:
    def __init__(self, binary: Path):
        self.binary = binary
        self.calls = 0

    def json(self, *args: str):
        self.calls += 1
        res = subprocess.run([str(self.binary), *args], cwd=REPO, capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"`shearguard {' '.join(args)}` exited {res.returncode}:\n{res.stderr}")
        return json.loads(res.stdout)

    def scenario(self, name: str):
        return self.json("scenario", "show", name, "--json")

    def wind(self, scenario: str, n: float, e: float, d: float) -> np.ndarray:
        out = self.json("wind", "--scenario", scenario, f"--at={n!r},{e!r},{d!r}", "--json")
        got = np.array(out["wind_ned_mps"], dtype=float)
        pos = np.array(out["position_ned_m"], dtype=float)
        if not np.array_equal(pos, [n, e, d]):
            raise RuntimeError(f"CLI echoed position {pos.tolist()} for requested {[n, e, d]}")
        return got


# --------------------------------------------------------------------------------------------
# Vortex rings
# --------------------------------------------------------------------------------------------

def rings_of(scn: dict) -> list[dict]:
    rings = []
    for w in scn["wind"]:
        if w.get("type") != "vortex-ring":
            raise RuntimeError(f"{scn['name']}: unexpected wind entry type {w.get('type')!r}")
        r = w["ring"]
        if r["kernel"] != "exact":
            raise RuntimeError(f"{scn['name']}: oracle needs kernel = exact, got {r['kernel']!r}")
        if r["core"]["type"] != "psi_rankine":
            raise RuntimeError(f"{scn['name']}: unexpected core {r['core']!r}")
        rings.append(dict(n0=r["axis_north_m"], e0=r["axis_east_m"], R=r["ring_radius_m"],
                          Z=r["ring_height_m"], G=r["circulation_m2_per_s"],
                          rc=r["core"]["radius_m"], image=bool(r["ground_image"])))
    return rings


def filaments(ring: dict):
    """(Z, Gamma) of the ring and, when on, of its ground image (at -Z with -Gamma)."""
    out = [(ring["Z"], ring["G"])]
    if ring["image"]:
        out.append((-ring["Z"], -ring["G"]))
    return out


def biot_savart_filament(dn: float, de: float, h: float, R: float, Z: float, G: float) -> np.ndarray:
    """NED velocity induced at (dn, de, height h) by a circular filament of radius R at height Z.

    Right-handed ENU frame (x = east, y = north, z = up). The filament is x'(t) = (R cos t,
    R sin t, Z); Gamma > 0 circulates along -e_theta (the microburst sense), so
    dl' = -e_theta R dt and V = Gamma/(4 pi) * integral dl' x (p - x') / |p - x'|^3.
    """
    px, py, pz = de, dn, h
    t_peak = math.atan2(py, px)   # the nearest point of the filament; split the integral there

    def integrand(t: float, comp: int) -> float:
        c, s = math.cos(t), math.sin(t)
        dlx, dly = R * s, -R * c            # -e_theta * R
        dx, dy, dz = px - R * c, py - R * s, pz - Z
        inv3 = (dx * dx + dy * dy + dz * dz) ** -1.5
        if comp == 0:
            return dly * dz * inv3
        if comp == 1:
            return -dlx * dz * inv3
        return (dlx * dy - dly * dx) * inv3

    v = np.empty(3)
    for comp in range(3):
        total = 0.0
        for a, b in ((t_peak - math.pi, t_peak), (t_peak, t_peak + math.pi)):
            val, _err = integrate.quad(integrand, a, b, args=(comp,), epsabs=QUAD_EPSABS,
                                       epsrel=0.0, limit=400)
            total += val
        v[comp] = G / (4.0 * math.pi) * total
    ve, vn, vu = v
    return np.array([vn, ve, -vu])


def closed_form_filament(dn: float, de: float, h: float, R: float, Z: float, G: float) -> np.ndarray:
    """NED velocity of one filament from the elliptic closed form (wind.md §1.2)."""
    r = math.hypot(dn, de)
    dz = h - Z
    A = (r + R) ** 2 + dz * dz
    B = (r - R) ** 2 + dz * dz
    if r == 0.0:
        # On the axis: m = 0, K = E = pi/2 -> w = -Gamma R^2 / (2 d^3), u = 0.
        w = -G * R * R / (2.0 * (R * R + dz * dz) ** 1.5)
        return np.array([0.0, 0.0, -w])
    m = 4.0 * r * R / A
    K, E = special.ellipk(m), special.ellipe(m)
    sA = math.sqrt(A)
    w = -(G / (2.0 * math.pi * sA)) * (K + (R * R - r * r - dz * dz) / B * E)
    u = (G * dz / (2.0 * math.pi * r * sA)) * (K - (R * R + r * r + dz * dz) / B * E)
    return np.array([u * dn / r, u * de / r, -w])


def ring_field(rings, n, e, h, fn) -> np.ndarray:
    v = np.zeros(3)
    for ring in rings:
        for Z, G in filaments(ring):
            v += fn(n - ring["n0"], e - ring["e0"], h, ring["R"], Z, G)
    return v


def min_core_clearance(rings, n, e, h) -> float:
    """Smallest (distance to a filament or image) / (that ring's core radius)."""
    best = math.inf
    for ring in rings:
        r = math.hypot(n - ring["n0"], e - ring["e0"])
        for Z, _G in filaments(ring):
            best = min(best, math.hypot(r - ring["R"], h - Z) / ring["rc"])
    return best


def ring_points(rings, rng) -> list[tuple[str, float, float, float]]:
    pts = []
    per_ring = [N_RANDOM_POINTS // len(rings) + (i < N_RANDOM_POINTS % len(rings))
                for i in range(len(rings))]
    for ring, count in zip(rings, per_ring):
        got = 0
        while got < count:
            dn, de = rng.uniform(-2.0 * ring["R"], 2.0 * ring["R"], size=2)
            h = rng.uniform(1.0, 900.0)
            n, e = ring["n0"] + dn, ring["e0"] + de
            if min_core_clearance(rings, n, e, h) < CORE_MARGIN:
                continue
            pts.append(("random", float(n), float(e), float(h)))
            got += 1
    # Fixed extras: on the axis and inside the Rust's axis-series radius (r < 1e-3 R), just
    # outside it, and on the ground (w must vanish there).
    ring = rings[0]
    for h in (100.0, 357.0, 700.0):
        for r in (0.0, 0.05, 0.3, 0.59, 0.61, 2.0):
            ang = 0.7
            pts.append(("axis", ring["n0"] + r * math.cos(ang), ring["e0"] + r * math.sin(ang), h))
    for r in (150.0, 590.0, 900.0, 1500.0):
        ang = 2.1
        n, e = ring["n0"] + r * math.cos(ang), ring["e0"] + r * math.sin(ang)
        if min_core_clearance(rings, n, e, 0.0) >= CORE_MARGIN:
            pts.append(("ground", n, e, 0.0))
    return pts


def check_rings(cli: Cli, rep: Report, name: str, rng):
    scn = cli.scenario(name)
    rings = rings_of(scn)
    pts = ring_points(rings, rng)
    worst_ab = (0.0, None)
    worst_cli = {}
    worst_ground_w = 0.0
    for kind, n, e, h in pts:
        va = ring_field(rings, n, e, h, biot_savart_filament)
        vb = ring_field(rings, n, e, h, closed_form_filament)
        vc = cli.wind(name, n, e, -h)
        ab = float(np.max(np.abs(va - vb)))
        ca = float(np.max(np.abs(vc - va)))
        where = f"{name} NED=({n!r}, {e!r}, {-h!r})"
        if ab > worst_ab[0]:
            worst_ab = (ab, where)
        if ca > worst_cli.get(kind, (0.0, None))[0]:
            worst_cli[kind] = (ca, where)
        rep.check(ab <= TOL_QUAD_VS_CLOSED,
                  f"[ring] quad vs ellipk/ellipe {ab:.3e} m/s > {TOL_QUAD_VS_CLOSED:g} at {where}: "
                  f"quad={va.tolist()} closed={vb.tolist()}")
        rep.check(ca <= TOL_CLI_VS_QUAD,
                  f"[ring/{kind}] CLI vs quad {ca:.3e} m/s > {TOL_CLI_VS_QUAD:g} at {where}: "
                  f"cli={vc.tolist()} quad={va.tolist()}")
        if kind == "ground":
            worst_ground_w = max(worst_ground_w, abs(vc[2]))
    rep.check(worst_ground_w <= TOL_CLI_VS_QUAD,
              f"[ring] {name}: CLI vertical wind on the ground {worst_ground_w:.3e} m/s (must be 0)")
    counts = {k: sum(1 for p in pts if p[0] == k) for k in ("random", "axis", "ground")}
    rep.line(f"  {name}: {len(rings)} ring(s), points {counts}")
    rep.line(f"    max |quad - ellipk/ellipe| = {worst_ab[0]:.3e} m/s")
    for kind in ("random", "axis", "ground"):
        if kind in worst_cli:
            rep.line(f"    max |CLI - quad| ({kind:6s}) = {worst_cli[kind][0]:.3e} m/s")
    rep.line(f"    max |CLI w| on the ground = {worst_ground_w:.3e} m/s")
    return max(v[0] for v in worst_cli.values()), worst_ab[0]


# --------------------------------------------------------------------------------------------
# Oseguera-Bowles and Vicroy
# --------------------------------------------------------------------------------------------

def oseguera_bowles_uw(p: dict, r: float, z: float):
    lam, R, zs, eps = p["lambda_per_s"], p["radius_m"], p["z_star_m"], p["epsilon_m"]
    x2 = (r / R) ** 2
    vert = math.exp(-z / zs) - math.exp(-z / eps)
    # (lambda R^2 / (2 r)) (1 - e^{-x^2}) written without the r -> 0 cancellation.
    radial = (lam * R * R / 2.0) * (-math.expm1(-x2) / r) if r > 0.0 else 0.0
    u = radial * vert
    w = -lam * math.exp(-x2) * (zs * (-math.expm1(-z / zs)) - eps * (-math.expm1(-z / eps)))
    return u, w


def vicroy_uw(p: dict, r: float, z: float):
    lam, rp, zm, a = p["lambda_per_s"], p["r_p_m"], p["z_m_m"], p["alpha"]
    c1, c2 = VICROY_C1, VICROY_C2
    q = (r / rp) ** (2.0 * a)
    shape = math.exp((2.0 - q) / (2.0 * a))
    u = (lam * r / 2.0) * shape * (math.exp(c1 * z / zm) - math.exp(c2 * z / zm))
    w = -lam * ((zm / c1) * math.expm1(c1 * z / zm) - (zm / c2) * math.expm1(c2 * z / zm)) \
        * (1.0 - 0.5 * q) * shape
    return u, w


def analytic_ned(fn, p, n, e, h) -> np.ndarray:
    dn, de = n - p["axis_north_m"], e - p["axis_east_m"]
    r = math.hypot(dn, de)
    u, w = fn(p, r, h)
    if r == 0.0:
        return np.array([0.0, 0.0, -w])
    return np.array([u * dn / r, u * de / r, -w])


def divergence(cli: Cli, name: str, n: float, e: float, d: float) -> float:
    s = DIV_STEP_M
    div = 0.0
    for axis in range(3):
        plus, minus = [n, e, d], [n, e, d]
        plus[axis] += s
        minus[axis] -= s
        div += (cli.wind(name, *plus)[axis] - cli.wind(name, *minus)[axis]) / (2.0 * s)
    return div


def check_analytic(cli: Cli, rep: Report, name: str, rng):
    scn = cli.scenario(name)
    (entry,) = scn["wind"]
    kind = entry["type"]
    p = entry["model"]
    fn = {"oseguera-bowles": oseguera_bowles_uw, "vicroy": vicroy_uw}[kind]
    radius = p.get("radius_m", p.get("r_p_m"))
    top = min(900.0, p["fade"]["start_m"] - 1.0)
    pts = []
    for _ in range(N_RANDOM_POINTS):
        dn, de = rng.uniform(-2.0 * radius, 2.0 * radius, size=2)
        pts.append((p["axis_north_m"] + dn, p["axis_east_m"] + de, rng.uniform(1.0, top)))
    # Fixed extras: the axis, near it, the peak outflow, just below the fade start, the ground.
    zpk = p.get("z_m_m", 60.0)
    pts += [(p["axis_north_m"], p["axis_east_m"], 300.0),
            (p["axis_north_m"] + 0.01, p["axis_east_m"], 300.0),
            (p["axis_north_m"] + radius, p["axis_east_m"], zpk),
            (p["axis_north_m"] - 0.3 * radius, p["axis_east_m"] + 0.4 * radius, p["fade"]["start_m"] - 1e-3),
            (p["axis_north_m"] + 0.8 * radius, p["axis_east_m"] - 0.3 * radius, 0.0)]
    worst_rel, worst_abs, where_rel = 0.0, 0.0, None
    for n, e, h in pts:
        n, e, h = float(n), float(e), float(h)
        ref = analytic_ned(fn, p, n, e, h)
        got = cli.wind(name, n, e, -h)
        err = float(np.linalg.norm(got - ref))
        scale = float(np.linalg.norm(ref))
        rel = err / max(scale, 1e-12)
        where = f"{name} NED=({n!r}, {e!r}, {-h!r})"
        rep.check(err <= TOL_ANALYTIC_REL * scale + 1e-9,
                  f"[{kind}] CLI vs closed form rel {rel:.3e} > {TOL_ANALYTIC_REL:g} at {where}: "
                  f"cli={got.tolist()} closed={ref.tolist()}")
        worst_abs = max(worst_abs, err)
        if scale > 1e-3 and rel > worst_rel:
            worst_rel, where_rel = rel, where
    worst_div = worst_divergence(cli, rep, kind, name, p["axis_north_m"], p["axis_east_m"],
                                 radius)
    rep.line(f"  {name}: {len(pts)} points below the fade start ({p['fade']['start_m']:g} m)")
    rep.line(f"    max |CLI - closed form| / |V| = {worst_rel:.3e} (|V| > 1e-3 m/s; at {where_rel})")
    rep.line(f"    max |CLI - closed form|       = {worst_abs:.3e} m/s")
    rep.line(f"    max |div V| (CLI, central differences, {DIV_STEP_M} m) = {worst_div:.3e} 1/s")
    return worst_rel, worst_div


# Divergence sample points: (north, east) in radii from the axis, height (m).
DIV_POINTS = [(0.5, 0.3, 60.0), (1.0, 0.0, 30.0), (-0.4, 1.3, 150.0), (1.6, -0.9, 400.0),
              (0.05, 0.02, 800.0)]


def worst_divergence(cli: Cli, rep: Report, kind: str, name: str, n0: float, e0: float,
                     radius: float) -> float:
    """The CLI field's divergence at DIV_POINTS about the axis (n0, e0), each checked; the
    largest |div V|."""
    worst = 0.0
    for fr_n, fr_e, h in DIV_POINTS:
        n, e = n0 + fr_n * radius, e0 + fr_e * radius
        div = divergence(cli, name, n, e, -h)
        worst = max(worst, abs(div))
        rep.check(abs(div) < TOL_DIVERGENCE,
                  f"[{kind}] CLI divergence {div:.3e} 1/s >= {TOL_DIVERGENCE:g} at {name} "
                  f"NED=({n!r}, {e!r}, {-h!r})")
    return worst


def check_ring_divergence(cli: Cli, rep: Report, name: str):
    rings = rings_of(cli.scenario(name))
    ring = rings[0]
    worst = worst_divergence(cli, rep, "ring", name, ring["n0"], ring["e0"], ring["R"])
    rep.line(f"    max |div V| (CLI, central differences, {DIV_STEP_M} m) = {worst:.3e} 1/s")
    return worst


# --------------------------------------------------------------------------------------------
# ISA
# --------------------------------------------------------------------------------------------

def isa(h: float):
    T = ISA_T0 - ISA_L * h
    p = ISA_P0 * (T / ISA_T0) ** (ISA_G0 / (ISA_L * ISA_R))
    return T, p, p / (ISA_R * T)


def pressure_from_cas(cas: float, tas: float, rho: float) -> float:
    """Static pressure that makes the subsonic pitot formula turn (TAS, rho) into CAS."""
    g = ISA_GAMMA
    a0 = math.sqrt(g * ISA_R * ISA_T0)
    qc = ISA_P0 * ((1.0 + (g - 1.0) / 2.0 * (cas / a0) ** 2) ** (g / (g - 1.0)) - 1.0)

    def resid(p):
        # a^2 = gamma p / rho, so M^2 = tas^2 rho / (gamma p).
        return p * ((1.0 + (g - 1.0) / 2.0 * tas * tas * rho / (g * p)) ** (g / (g - 1.0)) - 1.0) - qc

    return optimize.brentq(resid, 1e4, 2e5, xtol=1e-9, rtol=1e-15)


def check_isa(cli: Cli, rep: Report):
    calm = (REPO / "scenarios" / "calm.toml").read_text()
    if "height_m = 500.0" not in calm:
        raise RuntimeError("scenarios/calm.toml no longer has `height_m = 500.0` under [initial]")
    worst_rho, worst_p = 0.0, 0.0
    rows = []
    with oc.tempdir("shearguard-oracle-") as tmp:
        for h in (10.0, 250.0, 500.0, 1000.0, 1500.0, 3000.0):
            if h == 500.0:
                out = cli.json("trim", "--scenario", "calm", "--json")
            else:
                path = tmp / f"calm-{int(h)}.toml"
                path.write_text(calm.replace("height_m = 500.0", f"height_m = {h!r}", 1))
                out = cli.json("trim", "--scenario", str(path), "--json")
            if abs(out["height_m"] - h) > 1e-9:
                raise RuntimeError(f"trim reported height {out['height_m']} for requested {h}")
            t = out["trim"]
            tas, eas, cas = t["airspeed_mps"], t["eas_mps"], t["cas_mps"]
            rho = ISA_RHO0 * (eas / tas) ** 2
            p = pressure_from_cas(cas, tas, rho)
            T_ref, p_ref, rho_ref = isa(h)
            erho, ep = abs(rho / rho_ref - 1.0), abs(p / p_ref - 1.0)
            worst_rho, worst_p = max(worst_rho, erho), max(worst_p, ep)
            rows.append(f"    h={h:6.0f} m  rho={rho:.6f} (ISA {rho_ref:.6f})  "
                        f"p={p:.2f} Pa (ISA {p_ref:.2f})  T={p / (ISA_R * rho):.4f} K (ISA {T_ref:.4f})")
            rep.check(erho <= TOL_ISA_REL,
                      f"[isa] density at {h} m: from EAS {rho!r}, ISA {rho_ref!r} (rel {erho:.3e})")
            rep.check(ep <= TOL_ISA_REL,
                      f"[isa] pressure at {h} m: from CAS {p!r}, ISA {p_ref!r} (rel {ep:.3e})")
    rep.check(abs(isa(500.0)[2] - 1.1673) < 5e-5, "[isa] oracle self-check: ISA density at 500 m != 1.1673")
    for row in rows:
        rep.line(row)
    rep.line(f"    max rel error: density {worst_rho:.3e}, pressure {worst_p:.3e}")
    return worst_rho, worst_p


# --------------------------------------------------------------------------------------------

def self_test(rep: Report):
    """The oracle's own numerics against wind.md §1.9 and §1.4 (reference burst, image on)."""
    ring = dict(n0=0.0, e0=0.0, R=1000.0, Z=600.0, G=5.0e4, rc=250.0, image=True)
    table = [(0.0, 300.0, 0.0, -11.70200), (500.0, 100.0, 11.51488, -5.02340),
             (800.0, 300.0, 23.13987, -16.35152), (1000.0, 30.0, 20.55066, -0.43114),
             (1500.0, 100.0, 9.51163, 1.47624), (700.0, 900.0, -11.27911, -21.31897)]
    worst = 0.0
    for r, h, u, w in table:
        for fn in (biot_savart_filament, closed_form_filament):
            v = ring_field([ring], r, 0.0, h, fn)
            worst = max(worst, abs(v[0] - u), abs(v[1]), abs(-v[2] - w))
    v = ring_field([ring], -600.0, -800.0, 100.0, biot_savart_filament)
    worst = max(worst, float(np.max(np.abs(v - [-12.77528, -17.03370, 1.44780]))))
    rep.check(worst < 1e-4, f"[self-test] oracle disagrees with wind.md §1.9 by {worst:.3e} m/s")
    ob = dict(lambda_per_s=0.084854, radius_m=1000.0, z_star_m=273.19, epsilon_m=21.855)
    e_ob = max(abs(oseguera_bowles_uw(ob, 500.0, 100.0)[0] - 12.8228) / 12.8228,
               abs(oseguera_bowles_uw(ob, 0.0, 300.0)[1] + 13.5959) / 13.5959)
    vi = dict(lambda_per_s=3.79601e-2, r_p_m=1000.0, z_m_m=60.0, alpha=2.0)
    e_vi = max(abs(vicroy_uw(vi, 1000.0, 60.0)[0] - 20.0) / 20.0,
               abs(vicroy_uw(vi, 1300.0, 100.0)[1] - 0.9172) / 0.9172)
    rep.check(e_ob < 2e-4 and e_vi < 2e-4,
              f"[self-test] analytic forms vs wind.md §2 tables: OB {e_ob:.2e}, Vicroy {e_vi:.2e}")
    rep.line(f"  oracle vs wind.md §1.9 table: {worst:.2e} m/s; §2 tables: OB {e_ob:.1e}, Vicroy {e_vi:.1e} rel")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", type=Path, default=Path(oc.BIN))
    args = ap.parse_args()
    oc.require_binary(args.bin)
    print(f"wind_oracle: numpy {np.__version__}, scipy {__import__('scipy').__version__}, "
          f"binary {args.bin}")
    # Run a private copy, so a concurrent `cargo build` cannot swap the binary mid-run.
    with oc.tempdir("shearguard-oracle-bin-") as tmp:
        private = tmp / args.bin.name
        shutil.copy2(args.bin, private)
        return run_checks(Cli(private))


def run_checks(cli: Cli) -> int:
    rep = Report()
    rng = np.random.default_rng(SEED)
    t0 = time.monotonic()
    try:
        rep.line("[self-test]")
        self_test(rep)
        rep.line("[vortex rings: Biot-Savart quad vs ellipk/ellipe vs CLI]")
        for name in ("paper-nominal", "schultz-two-ring"):
            check_rings(cli, rep, name, rng)
            check_ring_divergence(cli, rep, name)
        rep.line("[analytic models: closed form vs CLI, CLI divergence]")
        for name in ("oseguera-bowles", "vicroy"):
            check_analytic(cli, rep, name, rng)
        rep.line("[ISA from trim EAS/CAS]")
        check_isa(cli, rep)
    except Exception as exc:  # noqa: BLE001  (a CLI or setup problem, with its message)
        oc.setup_error(f"{type(exc).__name__}: {exc}")
    dt = time.monotonic() - t0
    print(f"wind_oracle: {cli.calls} CLI calls in {dt:.1f} s")
    return rep.finish()


if __name__ == "__main__":
    oc.main(main)

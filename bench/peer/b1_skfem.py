#!/usr/bin/env python3
"""Peer solution of the hobtwin verification scene B1 with scikit-fem.

B1: transient nonlinear heat conduction in an axisymmetric cylinder 0 <= r <= R, 0 <= z <= H
(no pan, no water transport). The product is the "meat" material of src/material.rs with its
water volume fraction held at the initial value; its bottom z = 0 receives Hc (T_pan - T), its
top and side lose h (T - T_air). Weak form in the enthalpy form (as hobtwin), measure 2 pi r dr dz:

    int dH(T)/dt v dV + int k(T) grad T . grad v dV
        + int_bottom Hc (T - T_pan) v dA + int_top+side h (T - T_air) v dA = 0

with H(T) = rho_dry h_s(T) + c_w h_w(T) the volumetric enthalpy referenced to 0 degC. Time:
BDF2 started by one backward-Euler step (or backward Euler throughout), with fixed steps or, with
--graded, hobtwin's step sequence (variable-step BDF2 from [time] first_step_s growing by
step_growth up to --dt, landing on every output time); each step is
solved by Newton (exact Jacobian including dk/dT, sparse LU; or, with --newton chord, the
Jacobian of the step's first iterate reused) until max |dT| <= tol or, from the second update on,
the error it leaves, estimated as rate / (1 - rate) * max |dT|, is (hobtwin's stopping rule).

Prints one JSON line (the timing) and optionally writes the probe rows as CSV.
"""

import os

# One core: pin the BLAS/OpenMP pools before numpy is imported (they read these at load time).
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import tomllib  # noqa: E402

import numpy as np  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402
import skfem  # noqa: E402
from skfem import (  # noqa: E402
    Basis,
    BilinearForm,
    ElementQuad1,
    ElementQuad2,
    FacetBasis,
    LinearForm,
    MeshQuad,
    asm,
)
from skfem.helpers import dot, grad  # noqa: E402

TWO_PI = 2.0 * math.pi

# --- Material (src/material.rs, Table 1 of the paper); temperatures in degC -----------------------

WATER_DENSITY = 997.2  # kg/m3
WATER_K = 0.57  # W/(m K)
WATER_CP = (4129.0, -9.09e-2, 5.473e-3)  # J/(kg K), polynomial in degC
PROTEIN_CP = (2008.0, 1.209, -1.313e-3)  # J/(kg K): Table 1 prints J but means kJ (Choi-Okos)
PROTEIN_K = (0.1788, 1.196e-3, -2.718e-6)  # W/(m K)


def _poly(c, th):
    return c[0] + th * (c[1] + th * c[2])


def _dpoly(c, th):
    return c[1] + 2.0 * c[2] * th


def _ipoly(c, th):
    """int_0^th of the quadratic: the specific enthalpy referenced to 0 degC."""
    return th * (c[0] + th * (c[1] / 2.0 + th * c[2] / 3.0))


class Meat:
    """Protein solid + water at fixed water content: H, dH/dT, k, dk/dT (Eqs. 17-22)."""

    def __init__(self, water_volume_fraction, solid_density, conductivity_g):
        self.phi_w = water_volume_fraction
        self.phi_s = 1.0 - water_volume_fraction
        self.rho_dry = self.phi_s * solid_density  # dry solid per product volume (kg/m3)
        self.c_w = self.phi_w * WATER_DENSITY  # water per product volume (kg/m3)
        self.g = conductivity_g

    def enthalpy(self, th):
        return self.rho_dry * _ipoly(PROTEIN_CP, th) + self.c_w * _ipoly(WATER_CP, th)

    def capacity(self, th):
        return self.rho_dry * _poly(PROTEIN_CP, th) + self.c_w * _poly(WATER_CP, th)

    def conductivity(self, th):
        """k and dk/dT: Eq. 22 blends the parallel (g = 0) and series (g = 1) bounds."""
        kp, dkp = _poly(PROTEIN_K, th), _dpoly(PROTEIN_K, th)
        k_par = self.phi_s * kp + self.phi_w * WATER_K
        dk_par = self.phi_s * dkp
        if self.g == 0.0:
            return k_par, dk_par
        k_ser = 1.0 / (self.phi_s / kp + self.phi_w / WATER_K)
        dk_ser = k_ser**2 * self.phi_s * dkp / kp**2
        g = self.g
        return g * k_ser + (1 - g) * k_par, g * dk_ser + (1 - g) * dk_par


# --- Mesh ------------------------------------------------------------------------------------------


def graded_breaks(a, b, n, ratio, fine_at_start):
    """Element breaks on [a, b] growing geometrically, largest/smallest = ratio (src/mesh.rs)."""
    q = ratio ** (1.0 / (n - 1)) if n > 1 else 1.0
    sizes = q ** np.arange(n)
    if not fine_at_start:
        sizes = sizes[::-1]
    breaks = a + (b - a) * np.concatenate(([0.0], np.cumsum(sizes) / sizes.sum()))
    breaks[-1] = b
    return breaks


# --- Weak forms (every integral carries the axisymmetric measure 2 pi r) --------------------------
# The material coefficients are evaluated once per Newton iterate at the quadrature points, with
# 2 pi r and the BDF coefficient already folded in, and passed to the forms as arrays: the residual
# and the Jacobian share them, and skfem's kernel (called once per pair of basis functions) does
# the least work.


@BilinearForm
def jacobian_form(u, v, w):
    # d/dT_j of c_H int H(T) v + int k(T) grad T . grad v: capacity, conduction and the
    # nonsymmetric dk/dT term (the exact Newton Jacobian).
    return w["cap"] * u * v + w["k"] * dot(grad(u), grad(v)) + u * dot(w["dk_grad_t"], grad(v))


@LinearForm
def residual_form(v, w):
    # c_H int H(T) v + int k(T) grad T . grad v.
    return w["H"] * v + dot(w["k_grad_t"], grad(v))


@LinearForm
def enthalpy_moment_form(v, w):
    # int H(T) v: the storage history of the BDF formulas.
    return w["H"] * v


@BilinearForm
def face_mass(u, v, w):
    return TWO_PI * w.x[0] * u * v


@LinearForm
def face_load(v, w):
    return TWO_PI * w.x[0] * v


# --- Problem -----------------------------------------------------------------------------------


class B1:
    """The discretised scene: mesh, bases, constant boundary operators and probes (set-up cost,
    excluded from the timing)."""

    def __init__(self, scene, radial, axial, order):
        prod = scene["product"]
        mat = prod["material"]
        if mat.get("kind") != "meat":
            raise SystemExit(f"material kind {mat.get('kind')!r}: only 'meat' is implemented")
        if scene.get("pan", {}).get("model") != "prescribed":
            raise SystemExit("only scenes with a prescribed pan temperature are B1-like")
        self.material = Meat(prod["water_volume_fraction"], mat["solid_density_kg_m3"], mat["conductivity_g"])
        self.t0 = prod["initial_temperature_c"]
        radius, height = prod["radius_m"], prod["height_m"]
        mesh_cfg = scene.get("mesh", {})
        # Fine toward the side (r = R) and toward the contact (z = 0), as hobtwin's Mesh::build.
        r_breaks = graded_breaks(0.0, radius, radial, mesh_cfg.get("product_radial_grading", 3.0), False)
        z_breaks = graded_breaks(0.0, height, axial, mesh_cfg.get("product_axial_grading", 6.0), True)
        mesh = MeshQuad.init_tensor(r_breaks, z_breaks)
        tol = 1e-9 * height
        mesh = mesh.with_boundaries(
            {
                "bottom": lambda x: np.abs(x[1]) < tol,
                "top": lambda x: np.abs(x[1] - height) < tol,
                "side": lambda x: np.abs(x[0] - radius) < tol,
            }
        )
        element = {1: ElementQuad1, 2: ElementQuad2}[order]()
        # intorder 4: 3x3 Gauss points per cell and 3 per face, hobtwin's rule for Q9.
        self.basis = Basis(mesh, element, intorder=4)
        self.two_pi_r = TWO_PI * self.basis.global_coordinates()[0]  # (cells, points)
        fb = {
            name: FacetBasis(mesh, element, facets=mesh.boundaries[name], intorder=4)
            for name in ("bottom", "top", "side")
        }

        hc = scene["contact"]["conductance_w_m2k"]
        t_pan = scene["pan"]["temperature_c"]
        h, t_air = scene["air"]["h_w_m2k"], scene["air"]["temperature_c"]
        # The Robin faces are linear in T: B T - b with constant B and b, assembled once.
        self.boundary_matrix = (
            hc * asm(face_mass, fb["bottom"]) + h * asm(face_mass, fb["top"]) + h * asm(face_mass, fb["side"])
        ).tocsr()
        self.boundary_load = hc * t_pan * asm(face_load, fb["bottom"]) + h * t_air * (
            asm(face_load, fb["top"]) + asm(face_load, fb["side"])
        )

        # Probes: point values at r = 0 (core at the scene's core height, default H/2; z = 2 mm),
        # and the 2 pi r dr weighted mean over the top face.
        probes = scene.get("probes", {})
        z_core = probes.get("core_height_m", height / 2.0)
        z_near = probes.get("near_contact_height_m", 0.002)
        self.point_probes = self.basis.probes(np.array([[0.0, 0.0], [z_core, z_near]])).tocsr()
        top_w = asm(face_load, fb["top"])
        self.top_weights = top_w / top_w.sum()
        self.unknowns = int(self.basis.N)

    def coefficients(self, temps, c_h):
        """Material fields at the quadrature points of the iterate `temps` (degC), times 2 pi r."""
        tq = self.basis.interpolate(temps)
        th, grad_t = np.asarray(tq), tq.grad
        k, dk = self.material.conductivity(th)
        k, dk = k * self.two_pi_r, dk * self.two_pi_r
        return {
            "H": (c_h * self.two_pi_r) * self.material.enthalpy(th),
            "cap": (c_h * self.two_pi_r) * self.material.capacity(th),
            "k": k,
            "k_grad_t": k * grad_t,
            "dk_grad_t": dk * grad_t,
        }

    def moment(self, temps):
        th = np.asarray(self.basis.interpolate(temps))
        return asm(enthalpy_moment_form, self.basis, H=self.two_pi_r * self.material.enthalpy(th))

    def outputs(self, t_s, temps):
        core, near = (float(v) for v in self.point_probes @ temps)
        return (t_s, core, near, float(self.top_weights @ temps))


# hobtwin's largest ratio of consecutive steps (src/twin.rs, MAX_STEP_RATIO).
MAX_STEP_RATIO = 2.0


def _one_piece_fewer_to_grow(remaining, pieces, last, wanted, max_step):
    """hobtwin's `one_piece_fewer_to_grow` (src/twin.rs): a step that rounding would hold at the
    last one's length grows by taking one piece fewer, within the largest step and ratio."""
    if pieces > 1 and remaining / pieces <= last * (1 + 1e-12) and wanted > last * (1 + 1e-12):
        longer = remaining / (pieces - 1)
        if longer <= max_step * (1 + 1e-9) and longer <= MAX_STEP_RATIO * last * (1 + 1e-9):
            return pieces - 1
    return pieces


def step_sizes(duration, interval, dt, first_dt=None, growth=None):
    """The step sequence, `None` marking an output row. Fixed: steps of `dt` (reduced to divide
    the output interval). Graded (`first_dt`, `growth`): hobtwin's own rule (`Twin::step`), step
    for step — each output interval in equal pieces near the wanted step (rounded to the nearest
    count), within `dt` and twice the last step, one piece fewer where that lets the step grow; the
    wanted step is then the last one times `growth`, up to `dt`."""
    steps, t = [], 0.0
    outputs = int(round(duration / interval))
    last, wanted = None, first_dt
    for n_out in range(outputs):
        end = (n_out + 1) * interval
        if first_dt is None:
            while end - t > 1e-9:
                remaining = end - t
                h = remaining / max(1, int(math.ceil(remaining / dt - 1e-9)))
                steps.append(h)
                t += h
        else:
            remaining = call = end - t
            while remaining > 1e-12 * call:
                pieces = max(math.floor(remaining / wanted + 0.5), 1)  # Rust's round: half away from 0
                pieces = max(pieces, math.ceil(remaining / dt - 1e-9))
                if last is not None:
                    pieces = max(pieces, math.ceil(remaining / (MAX_STEP_RATIO * last) - 1e-9))
                    pieces = _one_piece_fewer_to_grow(remaining, pieces, last, wanted, dt)
                h = remaining / pieces
                steps.append(h)
                t += h
                remaining -= h
                last, wanted = h, min(h * growth, dt)
        steps.append(None)  # an output row
    return steps


def run(problem, duration, interval, dt, integrator, tol, newton="full", max_newton=30, first_dt=None, growth=None):
    """The time loop. Returns (rows, steps, Newton iterations, LU factorisations, largest step)."""
    temps = np.full(problem.unknowns, problem.t0)
    m_now = problem.moment(temps)
    m_old = t_old = None
    h_old = None
    rows = [problem.outputs(0.0, temps)]
    steps = newton_total = factorizations = 0
    t_s, largest = 0.0, 0.0
    for step in step_sizes(duration, interval, dt, first_dt, growth):
        if step is None:
            rows.append(problem.outputs(round(t_s / interval) * interval, temps))
            continue
        largest = max(largest, step)
        if integrator == "bdf2" and m_old is not None:
            # Variable-step BDF2 with ratio w = h_n / h_(n-1):
            # dH/dt ~ ((1+2w)/(1+w) H^(n+1) - (1+w) H^n + w^2/(1+w) H^(n-1)) / h_n, tested with v.
            w = step / h_old
            a0 = (1.0 + 2.0 * w) / (1.0 + w)
            history = (-(1.0 + w) * m_now + (w * w / (1.0 + w)) * m_old) / step
        else:  # backward Euler, and BDF2's first step
            a0 = 1.0
            history = -m_now / step
        c_h = a0 / step
        # Start Newton from the linear extrapolation of the last two steps.
        x = temps.copy() if t_old is None else temps + (step / h_old) * (temps - t_old)
        lu = None
        last = np.inf
        for it in range(1, max_newton + 1):
            w_q = problem.coefficients(x, c_h)
            res = asm(residual_form, problem.basis, **w_q) + history
            res += problem.boundary_matrix @ x - problem.boundary_load
            if lu is None or newton == "full":
                jac = asm(jacobian_form, problem.basis, **w_q) + problem.boundary_matrix
                # Minimum degree on A^T + A suits the (nearly) symmetric FE pattern: about
                # half the time of SuperLU's default COLAMD here.
                lu = spla.splu(jac.tocsc(), permc_spec="MMD_AT_PLUS_A")
                factorizations += 1
            delta = lu.solve(-res)
            x = x + delta
            # hobtwin's stopping rule (`newton_converged` in src/twin.rs): the update is within
            # the tolerance or, from the second on, so is the error it leaves, estimated from
            # the contraction rate as rate / (1 - rate) * update (Hairer & Wanner's RADAU5).
            size = np.max(np.abs(delta))
            rate = size / last if it >= 2 else None
            if size <= tol or (rate is not None and rate < 1.0 and rate / (1.0 - rate) * size <= tol):
                break
            last = size
        else:
            raise RuntimeError(f"Newton did not converge in {max_newton} iterations at step {steps + 1}")
        newton_total += it
        steps += 1
        t_s += step
        t_old, temps, h_old = temps, x, step
        m_old, m_now = m_now, problem.moment(temps)
    return rows, steps, newton_total, factorizations, largest


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", required=True, help="hobtwin scene TOML (B1-like: meat, prescribed pan)")
    ap.add_argument("--radial", type=int, help="elements along r (default: the scene's [mesh])")
    ap.add_argument("--axial", type=int, help="elements along z (default: the scene's [mesh])")
    ap.add_argument("--dt", type=float, help="time step (s); reduced to divide the output interval (default: [time] max_step_s)")
    ap.add_argument("--order", type=int, choices=(1, 2), default=2, help="1: Q4, 2: Q9 (default)")
    ap.add_argument("--integrator", choices=("bdf2", "backward-euler"), default="bdf2")
    ap.add_argument(
        "--newton",
        choices=("full", "chord"),
        default="full",
        help="full: exact Jacobian every iteration; chord: Jacobian of each step's first iterate",
    )
    ap.add_argument("--tol", type=float, help="Newton tolerance on max |dT| (K) (default: [time] newton_tolerance_k or 1e-6)")
    ap.add_argument(
        "--graded",
        action="store_true",
        help="hobtwin's graded start: [time] first_step_s growing by step_growth up to --dt (default: fixed steps)",
    )
    ap.add_argument("--out", help="write the rows t_s,core_c,z2mm_c,top_c to this CSV")
    ap.add_argument("--repeats", type=int, default=1, help="timed runs; the median wall time is reported")
    args = ap.parse_args()

    with open(args.scene, "rb") as f:
        scene = tomllib.load(f)
    mesh_cfg, time_cfg = scene.get("mesh", {}), scene.get("time", {})
    radial = args.radial or mesh_cfg.get("product_radial", 6)
    axial = args.axial or mesh_cfg.get("product_axial", 8)
    dt = args.dt or time_cfg.get("max_step_s", 2.5)
    tol = args.tol or time_cfg.get("newton_tolerance_k", 1e-6)
    first_dt = time_cfg.get("first_step_s", 0.05) if args.graded else None
    growth = time_cfg.get("step_growth", 1.5) if args.graded else None
    duration = scene["duration_s"]
    interval = scene.get("output_interval_s", 5.0)

    problem = B1(scene, radial, axial, args.order)
    walls = []
    for _ in range(max(1, args.repeats)):
        start = time.perf_counter()
        rows, steps, newton, factorizations, step = run(
            problem, duration, interval, dt, args.integrator, tol, args.newton, first_dt=first_dt, growth=growth
        )
        walls.append(time.perf_counter() - start)

    if args.out:
        with open(args.out, "w") as f:
            f.write("t_s,core_c,z2mm_c,top_c\n")
            for row in rows:
                f.write(",".join(f"{v:.6f}" for v in row) + "\n")
    print(
        json.dumps(
            {
                "peer": f"scikit-fem {skfem.__version__}",
                "scene": scene.get("name", args.scene),
                "radial": radial,
                "axial": axial,
                "order": args.order,
                "integrator": args.integrator,
                "dt_s": step,
                "graded": args.graded,
                "unknowns": problem.unknowns,
                "steps": steps,
                "wall_s": statistics.median(walls),
                "newton_iterations": newton,
                "newton": args.newton,
                "factorizations": factorizations,
                "final": {"core_c": rows[-1][1], "z2mm_c": rows[-1][2], "top_c": rows[-1][3]},
            }
        )
    )


if __name__ == "__main__":
    main()

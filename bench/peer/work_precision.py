#!/usr/bin/env python3
"""Work-precision of hobtwin against the scikit-fem peer on one B1 scene, in one run.

Both codes run a grid of meshes, steps and Newton tolerances (one process at a time, one core);
each run's largest error over the 5 s rows is measured against a converged reference CSV. For a
set of error levels the script prints the cheapest run of each code within the level and the
ratio of their wall times: "at equal error". The error of a run is its largest error over the
three probes (core, z2mm, top), and separately the core's alone.

    python work_precision.py --scene ../../twin-config/bench/b1-f2.toml \\
        --reference /tmp/ref.csv --hobtwin ../../target/release/hobtwin
"""

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile

from compare import load, max_differences

HERE = os.path.dirname(os.path.abspath(__file__))
ONE_CORE = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
PROBES = ("core_c", "z2mm_c", "top_c")
LEVELS = (0.3, 0.2, 0.1, 0.05, 0.03, 0.02, 0.01)


def run_peer(scene, radial, axial, dt, graded, tol, repeats, workdir):
    out = os.path.join(workdir, "peer.csv")
    cmd = [
        sys.executable, os.path.join(HERE, "b1_skfem.py"),
        "--scene", scene, "--radial", str(radial), "--axial", str(axial), "--dt", str(dt),
        "--newton", "chord", "--tol", str(tol), "--repeats", str(repeats), "--out", out,
    ]  # fmt: skip
    if graded:
        cmd.append("--graded")
    info = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True, env=ONE_CORE).stdout)
    return info["wall_s"], info["unknowns"], info["steps"], out


def scene_variant(text, radial, axial, max_step, tol, fixed):
    """The scene's TOML with its product mesh, largest step and Newton tolerance replaced; `fixed`
    also starts at the largest step (fixed steps, as the peer's), else at the scene's first step."""
    keys = [
        ("product_radial", radial),
        ("product_axial", axial),
        ("max_step_s", max_step),
        ("newton_tolerance_k", tol),
    ]
    if fixed:
        keys.append(("first_step_s", max_step))
    for key, value in keys:
        text, n = re.subn(rf"^{key} = .*$", f"{key} = {value!r}", text, flags=re.M)
        if n != 1:
            raise SystemExit(f"the scene must set {key} exactly once to be varied")
    return text


def run_hobtwin(binary, text, repeats, workdir):
    """hobtwin simulate's time loop (its --summary's wall time less the model build, like for like
    with the peer's, whose set-up is outside its timing too), median; and the whole run's."""
    scene = os.path.join(workdir, "scene.toml")
    with open(scene, "w") as f:
        f.write(text)
    out, summary = os.path.join(workdir, "hobtwin.csv"), os.path.join(workdir, "hobtwin.json")
    loops, walls = [], []
    for _ in range(repeats):
        cmd = [binary, "simulate", "--scene", scene, "--csv", out, "--summary", summary]
        subprocess.run(cmd, check=True, capture_output=True, env=ONE_CORE)
        with open(summary) as f:
            info = json.load(f)
        loops.append(info["wall_time_s"] - info["model_build_s"])
        walls.append(info["wall_time_s"])
    return statistics.median(loops), statistics.median(walls), info["unknowns"], info["steps"], out


def row(code, run, wall, unknowns, steps, csv_path, reference, whole=None):
    errors, _ = max_differences(reference, load(csv_path))
    r = {"code": code, "run": run, "wall_s": wall, "unknowns": unknowns, "steps": steps}
    if whole is not None:
        r["wall_with_build_s"] = whole
    r.update({p: errors[p][0] for p in PROBES})
    r["all"] = max(r[p] for p in PROBES)
    print(json.dumps(r), file=sys.stderr, flush=True)
    return r


def cheapest(rows, code, key, level):
    ok = [r for r in rows if r["code"] == code and r[key] <= level]
    return min(ok, key=lambda r: r["wall_s"]) if ok else None


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", required=True)
    ap.add_argument("--reference", required=True, help="converged probe CSV (t_s, core_c, z2mm_c, top_c)")
    ap.add_argument("--hobtwin", required=True, help="the hobtwin binary")
    # Square-ish meshes, and the coarsest radial count with every axial one: B1's radial gradients
    # are weak (h = 5 W/m²K on the side), so its probes' errors barely depend on the radial count
    # (4x12 and 10x12 differ by < 1e-4 °C) and either code may reach an error cheaper that way.
    ap.add_argument(
        "--meshes",
        nargs="+",
        default=["4x5", "4x8", "4x10", "4x12", "4x15", "6x8", "8x10", "10x12", "12x15"],
        help="radial x axial",
    )
    # Steps that divide the 5 s output interval (the peer reduces any other to one that does).
    ap.add_argument("--peer-dts", nargs="+", type=float, default=[1.0, 5 / 3, 2.5, 5.0])
    ap.add_argument("--hobtwin-steps", nargs="+", type=float, default=[0.5, 1.0, 5 / 3, 2.5, 5.0])
    ap.add_argument("--tols", nargs="+", type=float, default=[1e-6, 1e-4], help="Newton tolerances (K)")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs of each peer configuration (median)")
    ap.add_argument("--hobtwin-repeats", type=int, default=7, help="timed hobtwin runs (median; each is short)")
    ap.add_argument("--json", help="also write every run as JSON lines here")
    args = ap.parse_args()

    reference = load(args.reference)
    with open(args.scene) as f:
        scene_text = f.read()
    rows = []
    with tempfile.TemporaryDirectory() as workdir:
        for mesh in args.meshes:
            radial, axial = (int(n) for n in mesh.split("x"))
            for tol in args.tols:
                # Both codes run fixed steps and the scene's graded start (first_step_s growing
                # by step_growth up to the largest step).
                for fixed in (False, True):
                    for max_step in args.hobtwin_steps:
                        text = scene_variant(scene_text, radial, axial, max_step, tol, fixed)
                        loop, whole, unknowns, steps, out = run_hobtwin(
                            args.hobtwin, text, args.hobtwin_repeats, workdir
                        )
                        run = f"{mesh} {'fixed' if fixed else 'graded'} dt {max_step:.3g} s, tol {tol:g}"
                        rows.append(row("hobtwin", run, loop, unknowns, steps, out, reference, whole))
                for graded in (False, True):
                    for dt in args.peer_dts:
                        wall, unknowns, steps, out = run_peer(args.scene, radial, axial, dt, graded, tol, args.repeats, workdir)
                        start = "graded" if graded else "fixed"
                        rows.append(row("peer", f"{mesh} {start} dt {dt:.3g} s, tol {tol:g}", wall, unknowns, steps, out, reference))

    if args.json:
        with open(args.json, "w") as f:
            for r in rows:
                f.write(json.dumps(r) + "\n")

    print("Wall: the time loop (hobtwin's model build, like the peer's set-up, is outside it; in brackets")
    print("hobtwin's whole run with the build).")
    print("| code | run | unknowns | steps | wall (s) | core err (°C) | z2mm err (°C) | top err (°C) |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        whole = f" ({r['wall_with_build_s']:.4f})" if "wall_with_build_s" in r else ""
        print(
            f"| {r['code']} | {r['run']} | {r['unknowns']} | {r['steps']} | {r['wall_s']:.4f}{whole} "
            f"| {r['core_c']:.4f} | {r['z2mm_c']:.4f} | {r['top_c']:.4f} |"
        )
    ratios, wholes = {}, {}
    for key, what in (("all", "largest of core, z2mm and top"), ("core_c", "core only")):
        print(f"\nAt equal error ({what}): the cheapest run of each within the level")
        print("| error ≤ (°C) | hobtwin | wall (s) (with build) | peer | wall (s) | peer / hobtwin (with build) |")
        print("|---:|---|---:|---|---:|---:|")
        for level in LEVELS:
            h, p = cheapest(rows, "hobtwin", key, level), cheapest(rows, "peer", key, level)
            if h and p:
                ratio = p["wall_s"] / h["wall_s"]
                ratios.setdefault(key, []).append(ratio)
                whole = p["wall_s"] / h["wall_with_build_s"]
                wholes.setdefault(key, []).append(whole)
                print(
                    f"| {level:g} | {h['run']} | {h['wall_s']:.4f} ({h['wall_with_build_s']:.4f}) | {p['run']} "
                    f"| {p['wall_s']:.3f} | {ratio:.0f}× ({whole:.0f}×) |"
                )
            else:
                print(f"| {level:g} | {h['run'] if h else 'none'} | | {p['run'] if p else 'none'} | | |")
    for key, what in (("all", "all three probes"), ("core_c", "the core")):
        if ratios.get(key):
            print(
                f"\npeer / hobtwin at equal error on {what}: smallest {min(ratios[key]):.0f}×, "
                f"median {statistics.median(ratios[key]):.0f}×, largest {max(ratios[key]):.0f}× "
                f"over {len(ratios[key])} levels (hobtwin's model build included: smallest "
                f"{min(wholes[key]):.0f}×, median {statistics.median(wholes[key]):.0f}×)"
            )


if __name__ == "__main__":
    main()

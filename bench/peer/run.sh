#!/usr/bin/env bash
# hobtwin against an established FE package at equal error (issue #8), in one run:
#   bash bench/peer/run.sh [b1-f2|b1-f5] [work_precision.py options]
# Creates the peer's Python venv (.venv-peer, scikit-fem from PyPI), computes the converged
# reference with hobtwin (the scene refined 8×: 64×80 Q9, steps ≤ 0.125 s; it agrees with the
# peer's own converged run to ≤ 0.006 °C, bench/peer/README.md), then times both codes on a grid of
# meshes, steps and tolerances and prints the ratios at equal error. About 10 minutes on one core.
set -euo pipefail
cd "$(dirname "$0")/../.."
scene=${1:-b1-f2}
shift || true
bin=${HOBTWIN:-target/release/hobtwin}
[ -x "$bin" ] || cargo build --release --quiet
if [ ! -x .venv-peer/bin/python ]; then
    python3 -m venv .venv-peer
fi
.venv-peer/bin/pip install --quiet --disable-pip-version-check -r bench/peer/requirements.txt
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "== reference: $scene refined 8× (hobtwin)" >&2
RUST_LOG=error "$bin" simulate --scene "twin-config/bench/$scene.toml" --refine 8 --csv "$work/reference.csv" >&2
echo "== work-precision: hobtwin and scikit-fem $(.venv-peer/bin/python -c 'import skfem; print(skfem.__version__)')" >&2
RUST_LOG=error .venv-peer/bin/python bench/peer/work_precision.py --scene "twin-config/bench/$scene.toml" \
    --reference "$work/reference.csv" --hobtwin "$bin" "$@"

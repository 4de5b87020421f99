#!/usr/bin/env bash
# Regenerates the emulated sample sessions in replay/ byte for byte: the emulator writes each cook
# to MCAP as fast as it computes, with seeded thermocouple noise and a fixed start time.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${HOBTWIN:-target/release/hobtwin}
[ -x "$bin" ] || cargo build --release --quiet
for s in burger-f2:F2 burger-f5:F5 gel-f2:F2 gel-f5:F5; do
    scene=${s%%:*}
    level=${s##*:}
    "$bin" emulate --hob "$scene" --scene "twin-config/$scene.toml" --level "$level" \
        --noise 0.2 --seed 1 --to-mcap "replay/$scene.mcap"
done

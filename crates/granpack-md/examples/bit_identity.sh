#!/usr/bin/env bash
# Bit-identity of the MD step between two builds of `granpack` (e.g. main at a base commit and
# a branch that changes the force loop): both step the same states with `granpack step` and
# their checkpoints must be byte-identical (`cmp`), for 1 and 2 threads and both lever-arm
# conventions, on
#   (a) STATE as given (e.g. the cached jammed frictional N = 4000 state), and
#   (b) STATE set in motion by `examples/moving_state.rs` (random velocities and spins: contacts
#       slide, open and close).
# Each build is also compared with itself across thread counts. Nothing is pinned by hand:
# the reference is the other build's output.
#
# usage: bit_identity.sh BASE_GRANPACK NEW_GRANPACK STATE.ckpt [STEPS] [WORKDIR]
# (MOVING_STATE=path/to/moving_state overrides `cargo run --example moving_state`.)
set -euo pipefail
base=$1
new=$2
state=$3
steps=${4:-2000}
work=${5:-$(mktemp -d)}
mkdir -p "$work"
cp "$state" "$work/jammed.ckpt"
if [[ -n "${MOVING_STATE:-}" ]]; then
    "$MOVING_STATE" "$work/jammed.ckpt" "$work/moving.ckpt" "$steps" 3
else
    cargo run --quiet --release -p granpack-md --example moving_state -- \
        "$work/jammed.ckpt" "$work/moving.ckpt" "$steps" 3
fi
fail=0
for s in jammed moving; do
    for arm in consistent lammps; do
        for t in 1 2; do
            for b in base new; do
                bin=$base
                [[ $b == new ]] && bin=$new
                "$bin" step "$work/$s.ckpt" --steps "$steps" --threads "$t" \
                    --lever-arm "$arm" --out "$work/$s-$arm-t$t-$b.ckpt" | sed "s/^/$b: /"
            done
            if cmp "$work/$s-$arm-t$t-base.ckpt" "$work/$s-$arm-t$t-new.ckpt"; then
                echo "IDENTICAL $s $arm threads=$t (base vs new)"
            else
                echo "DIFFERENT $s $arm threads=$t (base vs new)"
                fail=1
            fi
        done
        for b in base new; do
            if cmp "$work/$s-$arm-t1-$b.ckpt" "$work/$s-$arm-t2-$b.ckpt"; then
                echo "IDENTICAL $s $arm $b (1 vs 2 threads)"
            else
                echo "DIFFERENT $s $arm $b (1 vs 2 threads)"
                fail=1
            fi
        done
    done
done
exit $fail

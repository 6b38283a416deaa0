# A one-node Slurm cluster on 127.0.0.1 for the tests (sourced by .ci/run).
#
#   slurm_cluster_start   writes $GRANPACK_SLURM_DIR/slurm.conf from .ci/slurm/slurm.conf.in,
#                         starts munged (own socket, as the munge user), slurmctld and slurmd
#                         (as root), waits until the node is idle; exports SLURM_CONF
#   slurm_cluster_stop    stops the three daemons by the process ids it started, removes the
#                         directory (state, spool, logs); safe to call twice (trap)
#
# Ports: GRANPACK_SLURM_PORTS="CTLD SLURMD" (default: 16917 16918).
slurm_cluster_pids=()

slurm_cluster_start() {
  local here conf
  here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
  GRANPACK_SLURM_DIR="$(mktemp -d /tmp/granpack-slurm.XXXXXX)"
  export GRANPACK_SLURM_DIR
  chmod 755 "$GRANPACK_SLURM_DIR"
  mkdir -p "$GRANPACK_SLURM_DIR"/{state,spool,log,munge}
  chown slurm "$GRANPACK_SLURM_DIR/state"
  chown munge:munge "$GRANPACK_SLURM_DIR/munge"
  chmod 755 "$GRANPACK_SLURM_DIR/munge"
  read -r ctld_port slurmd_port <<<"${GRANPACK_SLURM_PORTS:-16917 16918}"
  conf="$GRANPACK_SLURM_DIR/slurm.conf"
  sed -e "s|@DIR@|$GRANPACK_SLURM_DIR|g" -e "s|@HOST@|$(hostname -s)|g" \
    -e "s|@CTLD_PORT@|$ctld_port|g" -e "s|@SLURMD_PORT@|$slurmd_port|g" \
    "$here/slurm.conf.in" >"$conf"
  export SLURM_CONF="$conf"
  local m="$GRANPACK_SLURM_DIR/munge"
  runuser -u munge -- munged --socket="$m/munge.socket" --pid-file="$m/munged.pid" \
    --log-file="$m/munged.log" --seed-file="$m/munged.seed" || {
    echo "slurm: munged did not start"; cat "$m/munged.log" 2>/dev/null; return 1; }
  slurm_wait_file "$m/munged.pid" && slurm_cluster_pids+=("$(cat "$m/munged.pid")")
  slurmctld -f "$conf" || { echo "slurm: slurmctld did not start"; return 1; }
  slurm_wait_file "$GRANPACK_SLURM_DIR/slurmctld.pid" \
    && slurm_cluster_pids+=("$(cat "$GRANPACK_SLURM_DIR/slurmctld.pid")")
  slurmd -f "$conf" || { echo "slurm: slurmd did not start"; return 1; }
  slurm_wait_file "$GRANPACK_SLURM_DIR/slurmd.pid" \
    && slurm_cluster_pids+=("$(cat "$GRANPACK_SLURM_DIR/slurmd.pid")")
  local i
  for i in $(seq 60); do
    if sinfo -h -o '%T' 2>/dev/null | grep -qx idle; then
      echo "slurm: one-node cluster up on 127.0.0.1:$ctld_port ($SLURM_CONF, pids ${slurm_cluster_pids[*]})"
      return 0
    fi
    sleep 1
  done
  echo "slurm: the node did not become idle in 60 s:"; sinfo 2>&1 | sed 's/^/  /'
  tail -5 "$GRANPACK_SLURM_DIR"/log/*.log
  return 1
}

slurm_wait_file() {
  local i
  for i in $(seq 50); do [ -s "$1" ] && return 0; sleep 0.2; done
  echo "slurm: $1 did not appear"; return 1
}

slurm_cluster_stop() {
  local pid
  for pid in "${slurm_cluster_pids[@]}"; do kill "$pid" 2>/dev/null || true; done
  for pid in "${slurm_cluster_pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.2; done
  done
  slurm_cluster_pids=()
  if [ -n "${GRANPACK_SLURM_DIR:-}" ] && [ -d "$GRANPACK_SLURM_DIR" ]; then
    rm -rf "$GRANPACK_SLURM_DIR"
  fi
}

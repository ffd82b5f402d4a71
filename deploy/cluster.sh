#!/usr/bin/env bash
# deploy/cluster.sh ROLE [options]: one role of a multi-host study cluster (deploy/multihost.md), in the
# foreground: the role's process replaces this shell (exec), so systemd, a test or `kill` holds its PID.
#
#   scheduler   --host ADDR [--port 8786] [--dashboard PORT]
#       the Dask scheduler, listening on ADDR only (its HTTP server on ADDR:8787; the dashboard pages with
#       --dashboard PORT)
#   dask-worker --scheduler tcp://ADDR:PORT --host ADDR [--procs N] [--name NAME]
#       this host's Dask worker processes (default: one per core, one thread each), listening on ADDR
#   vtvl-worker --scheduler tcp://ADDR:PORT --db FILE [--name NAME] [-- MORE VTVL WORKER OPTIONS]
#       the vtvl worker of the store FILE (a local disk of this host): claims the store's tasks, runs their
#       optimizers here and their flights on the cluster, stores every evaluation here
#   check       --scheduler tcp://ADDR:PORT [--workers N] [--timeout S]
#       waits for N Dask worker processes (default 1), lists them, and fails unless every one runs the
#       vtvl code of this host (the code version is part of every evaluation key)
#
# Environment: VTVL_PYTHON (default: the checkout's .venv/bin/python).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
py="${VTVL_PYTHON:-$here/.venv/bin/python}"
role="${1:-}"; shift || true
host=""; port=8786; dashboard=""; scheduler=""; procs="$(nproc)"; name=""; db=""; nwait=1; timeout=60
extra=()
usage() {
  sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//' >&2
  exit 2
}
while [ $# -gt 0 ]; do
  case "$1" in
    --host) host="$2"; shift ;;
    --port) port="$2"; shift ;;
    --dashboard) dashboard="$2"; shift ;;
    --scheduler) scheduler="$2"; shift ;;
    --procs) procs="$2"; shift ;;
    --name) name="$2"; shift ;;
    --db) db="$2"; shift ;;
    --workers) nwait="$2"; shift ;;
    --timeout) timeout="$2"; shift ;;
    --) shift; extra=("$@"); break ;;
    *) echo "cluster.sh $role: unknown option $1" >&2; usage ;;
  esac
  shift
done
need() {  # need OPTION VALUE: the role cannot start without it
  [ -n "$2" ] || { echo "cluster.sh $role: $1 is required" >&2; usage; }
}
# A flight never starts processes of its own, but Dask's default (daemonic worker processes) would forbid
# an evaluator that does; the same setting as tests/python/test_study_dask.py.
export DASK_DISTRIBUTED__WORKER__DAEMON=False
cd "$here"

case "$role" in
  scheduler)
    need --host "$host"
    # the scheduler's HTTP server (health, metrics) runs even with --no-dashboard: bound to ADDR as well
    dash=(--no-dashboard --dashboard-address "$host:8787")
    [ -n "$dashboard" ] && dash=(--dashboard --dashboard-address "$host:$dashboard")
    exec "$py" -m distributed.cli.dask_scheduler --host "$host" --port "$port" "${dash[@]}"
    ;;
  dask-worker)
    need --scheduler "$scheduler"; need --host "$host"
    named=(); [ -n "$name" ] && named=(--name "$name")
    exec "$py" -m distributed.cli.dask_worker "$scheduler" --host "$host" --nworkers "$procs" --nthreads 1 \
      --no-dashboard --dashboard-address "$host:0" "${named[@]}"
    ;;
  vtvl-worker)
    need --scheduler "$scheduler"; need --db "$db"
    exec "$py" -m vtvl.cli worker --db "$db" --dask "$scheduler" --name "${name:-$(hostname):vtvl-worker}" \
      "${extra[@]}"
    ;;
  check)
    need --scheduler "$scheduler"
    exec "$py" - "$scheduler" "$nwait" "$timeout" <<'EOF'
import sys

from dask.distributed import Client

from vtvl.study.plan import code_version

address, n, timeout = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
mine = code_version()
try:
    client = Client(address, timeout=timeout)
    client.wait_for_workers(n, timeout=timeout)
except (OSError, TimeoutError) as e:
    sys.exit(f"cluster.sh check: no scheduler with {n} worker(s) at {address} within {timeout:g} s: {e}")
theirs = client.run(lambda: __import__("vtvl.study.plan", fromlist=["code_version"]).code_version())
client.close()
bad = {w: v for w, v in theirs.items() if v != mine}
for w, v in sorted(theirs.items()):
    print(f"  {w}: vtvl {v}")
if bad:
    sys.exit(f"cluster.sh check: {len(bad)} of {len(theirs)} Dask worker(s) run other vtvl code than this host "
             f"({mine}): install the same commit on every host")
print(f"cluster.sh check: {len(theirs)} Dask worker(s) at {address}, all on vtvl {mine}")
EOF
    ;;
  *) usage ;;
esac

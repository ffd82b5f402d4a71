#!/usr/bin/env bash
# deploy/local.sh up [--dask] [--workers N] [--run DIR] | down [--run DIR] | status [--run DIR]
#
# Starts the service, N workers (default 2) and, with --dask, a Dask scheduler and two Dask
# workers (the vtvl workers then evaluate on it), all on loopback. Logs and PID files go to
# the run folder (default: out/run); `down` stops what `up` started, by those PIDs.
# Environment: VTVL_PORT (8720), VTVL_DB (RUN/studies.db), VTVL_LCM (udpm://239.255.76.67:7667?ttl=0),
# VTVL_CONFIG (a configuration file for the service), VTVL_WORKER_ARGS (extra worker options).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
cmd="${1:-}"; shift || true
run="$here/out/run"; dask=0; nworkers=2
while [ $# -gt 0 ]; do
  case "$1" in
    --dask) dask=1 ;;
    --workers) nworkers="$2"; shift ;;
    --run) run="$2"; shift ;;
    *) echo "local.sh: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done
py="${VTVL_PYTHON:-$here/.venv/bin/python}"
port="${VTVL_PORT:-8720}"
db="${VTVL_DB:-$run/studies.db}"
lcm="${VTVL_LCM:-udpm://239.255.76.67:7667?ttl=0}"

start() {  # start NAME CMD...: background, log and pid in the run folder
  local name="$1"; shift
  (cd "$here" && exec "$@") >"$run/$name.log" 2>&1 &
  echo $! >"$run/$name.pid"
  echo "  $name: pid $(cat "$run/$name.pid"), log $run/$name.log"
}

alive() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

case "$cmd" in
  up)
    mkdir -p "$run"
    for f in "$run"/*.pid; do
      if [ -e "$f" ] && alive "$f"; then echo "local.sh: already up ($f); run 'down' first" >&2; exit 1; fi
    done
    rm -f "$run"/*.pid
    echo "vtvl local: run folder $run"
    cfg=(); [ -n "${VTVL_CONFIG:-}" ] && cfg=(--config "$VTVL_CONFIG")
    start service "$py" -m vtvl.cli serve "${cfg[@]}" --db "$db" --host 127.0.0.1 --port "$port" --lcm "$lcm"
    extra=()
    if [ "$dask" = 1 ]; then
      start dask-scheduler "$py" -m distributed.cli.dask_scheduler --host 127.0.0.1 --port 8786 \
        --dashboard-address 127.0.0.1:8787
      for i in 1 2; do
        start "dask-worker-$i" "$py" -m distributed.cli.dask_worker tcp://127.0.0.1:8786 --host 127.0.0.1 \
          --nthreads 1 --nworkers 1 --no-dashboard
      done
      extra=(--dask tcp://127.0.0.1:8786)
    fi
    for i in $(seq 1 "$nworkers"); do
      # shellcheck disable=SC2086
      start "worker-$i" "$py" -m vtvl.cli worker --db "$db" --lcm "$lcm" --name "local-worker-$i" \
        "${extra[@]}" ${VTVL_WORKER_ARGS:-}
    done
    for _ in $(seq 1 100); do
      if "$py" -c "import httpx,sys; sys.exit(httpx.get('http://127.0.0.1:$port/v1/health').status_code != 200)" \
        2>/dev/null; then
        echo "vtvl local: up - http://127.0.0.1:$port (docs: /docs); stop with: deploy/local.sh down"
        exit 0
      fi
      alive "$run/service.pid" || { echo "local.sh: the service exited:" >&2; tail -20 "$run/service.log" >&2; exit 1; }
      sleep 0.2
    done
    echo "local.sh: the service did not answer in 20 s (see $run/service.log)" >&2; exit 1
    ;;
  down)
    # workers first (SIGTERM: they give their leases back), then Dask, then the service
    for f in "$run"/worker-*.pid "$run"/dask-worker-*.pid "$run"/dask-scheduler.pid "$run"/service.pid; do
      [ -e "$f" ] || continue
      pid="$(cat "$f")"
      if kill -0 "$pid" 2>/dev/null; then
        kill -TERM "$pid"
        for _ in $(seq 1 150); do kill -0 "$pid" 2>/dev/null || break; sleep 0.2; done
        if kill -0 "$pid" 2>/dev/null; then echo "  $(basename "$f" .pid): still running, SIGKILL"; kill -KILL "$pid"; fi
      fi
      echo "  $(basename "$f" .pid): stopped"
      rm -f "$f"
    done
    ;;
  status)
    for f in "$run"/*.pid; do
      [ -e "$f" ] || { echo "nothing running in $run"; exit 0; }
      if alive "$f"; then s=running; else s=dead; fi
      echo "  $(basename "$f" .pid): pid $(cat "$f") $s"
    done
    ;;
  *)
    echo "usage: deploy/local.sh up [--dask] [--workers N] [--run DIR] | down [--run DIR] | status [--run DIR]" >&2
    exit 2 ;;
esac

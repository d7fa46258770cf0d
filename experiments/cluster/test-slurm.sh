#!/usr/bin/env bash
# The cluster paths of a sharded sweep, tested for real (issue 16; called by .ci/run).
#
# Installs Debian's slurm-wlm and munge when missing, starts a private one-node Slurm
# cluster on the loopback address (its own munged, slurmctld and slurmd, with a
# generated slurm.conf, key, sockets, ports, state and logs in a temporary folder;
# neither /etc/slurm nor /etc/munge is used), and checks that each of these writes the
# folder the unsharded sweep of experiments/cluster/grid.toml writes, byte for byte
# (results.csv, summary.csv, sweep.json and the figures):
#
#   1. submit.sh --wait: the 4-task job array (sweep.sbatch) with sbatch --wait, then
#      the merge job (merge.sbatch, --dependency=afterok on the array);
#   2. submit.sh without --wait, as on a real cluster: the merge job waits in the
#      queue on its dependency while the array runs;
#   3. no engine: for k in 0 1 2 3; do v2x sweep --shard $k/4 ...; done, then merge;
#   4. the Kubernetes Indexed Job (sweep-job.yaml): the file is parsed and checked,
#      and its two containers' commands run here, with JOB_COMPLETION_INDEX 0..3.
#
# Every job must end COMPLETED with exit code 0. Any difference, or a cluster that
# does not come up, fails the script (non-zero), with the tails of the daemons' and
# jobs' logs. The daemons are stopped by their PIDs on exit. Runs as root (re-runs
# itself with sudo otherwise, after building v2x). V2X=path uses that v2x binary;
# by default it builds one (cargo build --release -p v2x). KEEP=1 keeps the
# temporary folder.
set -euo pipefail
cd "$(dirname "$0")/../.."
repo=$(pwd)
t0=$SECONDS

say() { echo "test-slurm: $*"; }
as_root() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi; }

if [ -z "${V2X:-}" ]; then
  say "building v2x (cargo build --release -p v2x)"
  cargo build --release -p v2x --locked
  V2X="${CARGO_TARGET_DIR:-target}/release/v2x"
fi
case $V2X in /*) ;; *) V2X="$repo/$V2X" ;; esac
[ -x "$V2X" ] || { echo "test-slurm: no v2x binary at $V2X" >&2; exit 1; }
export V2X

if [ "$(id -u)" -ne 0 ]; then
  say "not root: running the cluster part with sudo"
  exec sudo --preserve-env=V2X,KEEP "$repo/experiments/cluster/test-slurm.sh" "$@"
fi

# A private cluster: nothing from a surrounding Slurm job or configuration.
while read -r v; do unset "$v"; done < <(compgen -e | grep -E '^(SLURM|SBATCH|SALLOC|SRUN)_' || true)

missing=()
for c in sbatch sinfo scontrol scancel slurmctld slurmd munged mungekey; do
  command -v "$c" >/dev/null 2>&1 || missing+=("$c")
done
if [ ${#missing[@]} -gt 0 ]; then
  say "installing slurm-wlm and munge (missing: ${missing[*]})"
  export DEBIAN_FRONTEND=noninteractive
  as_root apt-get update -qq
  as_root apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
  say "installed in $((SECONDS - t0)) s"
fi
if ! python3 -c "import yaml" >/dev/null 2>&1; then # to read sweep-job.yaml
  say "installing pyyaml"
  python3 -m pip install --quiet pyyaml ||
    { as_root apt-get install -y -qq --no-install-recommends python3-yaml >/dev/null; }
fi
say "$(slurmctld -V), $(munged -V 2>&1 | sed -n 1p)"

scenario="$repo/scenarios/quick.toml"
grid="$repo/experiments/cluster/grid.toml"
cluster="$repo/experiments/cluster"
shards=4

T=$(mktemp -d "${TMPDIR:-/tmp}/v2x-slurm.XXXXXX")
chmod 755 "$T" # munged wants every directory above its socket searchable by all
mkdir -p "$T/munge" "$T/state" "$T/spool" "$T/log"
chmod 755 "$T/munge"
pids=() # the daemons this script started, newest last

logs() {
  local f
  for f in "$T"/log/* "$T"/munge/*.log "$T"/*/logs/*; do
    [ -f "$f" ] || continue
    echo "---- $f (last 40 lines)"
    tail -n 40 "$f"
  done
}

our_stepds() { # slurmstepd processes of this script's cluster
  local d
  for d in /proc/[0-9]*; do
    [ "$(cat "$d/comm" 2>/dev/null)" = slurmstepd ] || continue
    tr '\0' '\n' 2>/dev/null <"$d/environ" | grep -xF "SLURM_CONF=$T/slurm.conf" >/dev/null && echo "${d#/proc/}"
  done
  return 0
}

cleanup() {
  local rc=$? i pid
  if [ $rc -ne 0 ]; then
    echo "test-slurm: FAILED (exit $rc) after $((SECONDS - t0)) s; logs:" >&2
    logs >&2 || true
  fi
  if [ -n "${SLURM_CONF:-}" ] && [ ${#pids[@]} -ge 3 ]; then
    # Only our private controller answers on this configuration: our jobs only.
    scancel --user="$(id -un)" >/dev/null 2>&1 || true
    for _ in 1 2 3 4 5; do
      [ -z "$(squeue -h 2>/dev/null)" ] && break
      sleep 1
    done
  fi
  # The step daemons our slurmd forked for our jobs (they carry our SLURM_CONF).
  for _ in $(seq 50); do
    [ -z "$(our_stepds)" ] && break
    sleep 0.2
  done
  for pid in $(our_stepds); do
    echo "test-slurm: slurmstepd $pid of this cluster still running after 10 s; SIGKILL" >&2
    kill -9 "$pid" 2>/dev/null || true
  done
  # Newest first: slurmd, slurmctld, then munged, each gone before the next.
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
    pid=${pids[i]}
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 50); do
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.2
    done
    if kill -0 "$pid" 2>/dev/null; then
      echo "test-slurm: daemon $pid ignored SIGTERM for 10 s; SIGKILL" >&2
      kill -9 "$pid" 2>/dev/null || true
    fi
    wait "$pid" 2>/dev/null || true
  done
  if [ ${#pids[@]} -gt 0 ]; then say "stopped daemons ${pids[*]}"; fi
  if [ "${KEEP:-}" = 1 ]; then say "kept $T"; else rm -rf "$T"; fi
  say "took $((SECONDS - t0)) s"
  exit $rc
}
trap cleanup EXIT
trap 'exit 130' INT TERM

fail() {
  echo "test-slurm: FAIL: $*" >&2
  exit 1
}

# Waits up to $1 seconds for the command after it to succeed; fails at once when a
# daemon this script started has died.
wait_for() {
  local n=$(($1 * 5)) pid
  shift
  while ! "$@" >/dev/null 2>&1; do
    for pid in ${pids[@]+"${pids[@]}"}; do
      kill -0 "$pid" 2>/dev/null || { echo "test-slurm: daemon $pid has died" >&2; return 1; }
    done
    n=$((n - 1))
    [ $n -gt 0 ] || return 1
    sleep 0.2
  done
}

# munged, on its own key and socket.
mungekey --create --keyfile="$T/munge/munge.key"
chmod 600 "$T/munge/munge.key"
socket="$T/munge/munge.socket"
munged --foreground --socket="$socket" --key-file="$T/munge/munge.key" \
  --pid-file="$T/munge/munged.pid" --log-file="$T/munge/munged.log" \
  --seed-file="$T/munge/munged.seed" --origin=127.0.0.1 >"$T/log/munged.out" 2>&1 &
pids+=($!)
wait_for 10 test -S "$socket" || fail "munged did not create its socket"
munge -S "$socket" -n | unmunge -S "$socket" >/dev/null || fail "munge cannot encode and decode"

# Two free loopback ports for slurmctld and slurmd.
read -r ctld_port slurmd_port < <(python3 -c '
import socket
s = [socket.socket() for _ in range(2)]
for x in s: x.bind(("127.0.0.1", 0))
print(*(x.getsockname()[1] for x in s))')
node=$(hostname -s 2>/dev/null || echo localhost)
user=$(id -un)
export SLURM_CONF="$T/slurm.conf"
cat >"$SLURM_CONF" <<EOF
# Generated by experiments/cluster/test-slurm.sh: one node, loopback only.
ClusterName=v2xci
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/slurmctld.pid
SlurmdPidFile=$T/slurmd.pid
SlurmctldLogFile=$T/log/slurmctld.log
SlurmdLogFile=$T/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
MailProg=/bin/true
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
NodeName=$node NodeAddr=127.0.0.1 NodeHostname=$node CPUs=$(nproc) RealMemory=1024 State=UNKNOWN
PartitionName=ci Nodes=$node Default=YES MaxTime=30 State=UP
EOF

slurmctld -D -f "$SLURM_CONF" >"$T/log/slurmctld.out" 2>&1 &
pids+=($!)
wait_for 30 sh -c 'scontrol ping | grep -q UP' || fail "slurmctld (pid ${pids[1]}) does not answer"
slurmd -D -f "$SLURM_CONF" -N "$node" >"$T/log/slurmd.out" 2>&1 &
pids+=($!)
node_idle() { [ "$(sinfo -h -n "$node" -o %T)" = idle ]; }
if ! wait_for 60 node_idle; then
  sinfo -N -l >&2 || true
  fail "node $node is not idle (slurmd pid ${pids[2]})"
fi
for pid in "${pids[@]}"; do kill -0 "$pid" 2>/dev/null || fail "daemon $pid died"; done
say "cluster up in $((SECONDS - t0)) s: munged ${pids[0]}, slurmctld ${pids[1]}, slurmd ${pids[2]} ($node, $(nproc) CPUs, ports $ctld_port/$slurmd_port)"

# The reference: the unsharded sweep.
"$V2X" sweep --scenario "$scenario" --grid "$grid" --out "$T/whole" >/dev/null
runs=$(($(wc -l <"$T/whole/results.csv") - 1))
[ "$runs" -ge "$shards" ] || fail "the grid has $runs runs, fewer than $shards shards"
figures=$(find "$T/whole" -name '*.png' | wc -l)
if [ ! -f "$T/whole/summary.csv" ] || [ "$figures" -eq 0 ]; then
  fail "the unsharded sweep wrote no summary or figures"
fi

same() { # $1: a merged folder; $2: what wrote it
  if ! diff -r "$T/whole" "$1" >&2; then
    fail "$2: the merged folder differs from the unsharded sweep's"
  fi
  say "$2: identical to the unsharded sweep ($runs runs, $(find "$1" -type f | wc -l) files, $figures PNG figures)"
}

show() { # one line per job (array task) of the given ids: id, task, state, exit code
  local id
  for id in "$@"; do scontrol show job -o "$id"; done | awk '{
    o = ""
    for (i = 1; i <= NF; i++) if ($i ~ /^(JobId|ArrayJobId|ArrayTaskId|JobName|JobState|Reason|Dependency|ExitCode)=/) o = o " " $i
    print "test-slurm:" o }'
}
all_ok() { # $1 array job, $2 merge job
  local s
  s=$(scontrol show job -o "$1" 2>/dev/null; scontrol show job -o "$2" 2>/dev/null) || true
  [ "$(grep -c 'ArrayJobId='"$1"' .*JobState=COMPLETED .*ExitCode=0:0' <<<"$s")" -eq "$shards" ] &&
    [ "$(grep -c '^JobId='"$2"' .*JobState=COMPLETED .*ExitCode=0:0' <<<"$s")" -eq 1 ]
}

ids() { # the job ids submit.sh printed
  array=$(sed -n 's/^array job \([0-9]*\):.*/\1/p' "$1")
  merge=$(sed -n 's/^merge job \([0-9]*\) .*/\1/p' "$1")
  if [ -z "$array" ] || [ -z "$merge" ]; then fail "submit.sh printed no job ids"; fi
}

# 1. The array with sbatch --wait, then the dependent merge.
timeout 300 "$cluster/submit.sh" --wait "$scenario" "$grid" "$T/slurm" "$shards" | tee "$T/submit1.out" ||
  fail "submit.sh --wait failed"
ids "$T/submit1.out"
show "$array" "$merge"
all_ok "$array" "$merge" || fail "not every job of $array / $merge is COMPLETED with exit code 0"
same "$T/slurm/merged" "slurm job array $array (sbatch --wait) + merge job $merge"

# 2. As on a cluster: submit both and let the merge wait on its dependency.
"$cluster/submit.sh" "$scenario" "$grid" "$T/slurm-queued" "$shards" | tee "$T/submit2.out"
ids "$T/submit2.out"
say "right after submission:"
show "$merge"
finished() { [ -z "$(squeue -h -j "$array,$merge" 2>/dev/null)" ]; }
wait_for 120 finished || fail "jobs $array / $merge did not finish in 120 s"
show "$array" "$merge"
all_ok "$array" "$merge" || {
  fail "not every job of $array / $merge is COMPLETED with exit code 0"
}
same "$T/slurm-queued/merged" "slurm job array $array + merge job $merge queued on afterok"

# 3. No engine at all.
for k in 0 1 2 3; do
  "$V2X" sweep --scenario "$scenario" --grid "$grid" --shard "$k/4" --out "$T/loop/s$k" >/dev/null
done
"$V2X" sweep merge "$T/loop/s0" "$T/loop/s1" "$T/loop/s2" "$T/loop/s3" --out "$T/loop/merged" >/dev/null
same "$T/loop/merged" "for k in 0 1 2 3 (no engine)"

# 4. The Kubernetes Indexed Job: check the file, then run its containers' commands
# here, the image's paths replaced by this checkout's and /results by a folder.
python3 - "$cluster/sweep-job.yaml" "$T/k8s" "$shards" <<'EOF'
import sys, yaml
path, out, shards = sys.argv[1], sys.argv[2], int(sys.argv[3])
docs = [d for d in yaml.safe_load_all(open(path)) if d]
pvc = [d for d in docs if d["kind"] == "PersistentVolumeClaim"]
jobs = {d["metadata"]["name"]: d for d in docs if d["kind"] == "Job"}
assert len(pvc) == 1 and "ReadWriteMany" in pvc[0]["spec"]["accessModes"], "one ReadWriteMany claim"
claim = pvc[0]["metadata"]["name"]
sweep, merge = jobs["v2x-sweep"]["spec"], jobs["v2x-sweep-merge"]["spec"]
assert sweep["completionMode"] == "Indexed", "an Indexed Job"
assert sweep["completions"] == shards, f"completions {sweep['completions']}, not {shards}"
assert 1 <= sweep["parallelism"] <= shards
assert merge.get("suspend") is True, "the merge Job starts suspended"
for name, spec in (("shard", sweep), ("merge", merge)):
    pod = spec["template"]["spec"]
    assert pod["restartPolicy"] in ("Never", "OnFailure")
    (c,) = pod["containers"]
    env = {e["name"]: e["value"] for e in c["env"]}
    assert env["SHARDS"] == str(shards), f"{name}: SHARDS {env['SHARDS']}"
    (mount,) = c["volumeMounts"]
    assert mount["mountPath"] == env["RESULTS"], f"{name}: RESULTS is not the mount"
    vols = {v["name"]: v for v in pod["volumes"]}
    assert vols[mount["name"]]["persistentVolumeClaim"]["claimName"] == claim
    assert c["command"] == ["sh", "-c"] and len(c["args"]) == 1
    with open(f"{out}-{name}.sh", "w") as f:
        f.write(c["args"][0])
    with open(f"{out}-{name}.env", "w") as f:
        for k, v in env.items():
            f.write(f"{k}={v}\n")
print("test-slurm: sweep-job.yaml: an Indexed Job of", shards, "on claim", claim, "and a suspended merge Job")
EOF
if ! grep -qx 'SCENARIO=/opt/v2x/scenarios/quick.toml' "$T/k8s-shard.env" ||
  ! grep -qx 'GRID=/opt/v2x/experiments/cluster/grid.toml' "$T/k8s-shard.env"; then
  fail "sweep-job.yaml no longer sweeps quick.toml over experiments/cluster/grid.toml"
fi
mkdir -p "$T/k8s/bin"
ln -s "$V2X" "$T/k8s/bin/v2x"
k8s_env=(env PATH="$T/k8s/bin:$PATH" SHARDS="$shards" RESULTS="$T/k8s/results")
for k in $(seq 0 $((shards - 1))); do
  "${k8s_env[@]}" SCENARIO="$scenario" GRID="$grid" JOB_COMPLETION_INDEX="$k" sh -c "$(cat "$T/k8s-shard.sh")" >/dev/null
done
"${k8s_env[@]}" sh -c "$(cat "$T/k8s-merge.sh")" >/dev/null
same "$T/k8s/results/merged" "sweep-job.yaml's commands, JOB_COMPLETION_INDEX 0..3"

say "OK"

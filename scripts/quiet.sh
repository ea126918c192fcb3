#!/usr/bin/env bash
# Run a command on a quiet machine: pause the background evolution study (SIGSTOP), run the
# command, then resume the study (SIGCONT), even if the command fails or is interrupted.
#   scripts/quiet.sh swarmjoco bench
# Paused runs lose wall time only: their CPU accounting (thread CPU time) is unaffected.
pids=$(pgrep -f 'swarmjoco evolve|scripts/study|scripts/campaign' | grep -v "^$$\$" || true)
resume() { [ -n "$pids" ] && kill -CONT $pids 2>/dev/null; }
trap resume EXIT INT TERM
[ -n "$pids" ] && kill -STOP $pids 2>/dev/null && sleep 2
"$@"

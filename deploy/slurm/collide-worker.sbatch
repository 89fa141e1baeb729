#!/usr/bin/env bash
# collide workers as a Slurm job array: each array task runs one `collide worker` against the
# campaign's shared PostgreSQL database, until the time limit or `scancel`. Submit with
#
#   COLLIDE_DB=postgres://collide@dbhost/collide sbatch --array=0-15 deploy/slurm/collide-worker.sbatch
#
# (sbatch passes the submitting shell's environment on). Keep the password out of the URL: put
# it in ~/.pgpass (`dbhost:5432:collide:collide:PASSWORD`, mode 0600) or PGPASSWORD. The API
# (`collide serve --db` the same URL, with or without `--workers 0`) can run anywhere that
# reaches the database; `/metrics` lists the tasks' workers by host (`collide_workers{host}`).
#
# Slurm sends SIGTERM two minutes before the time limit (`--signal`): the worker stops its runs,
# each saves its state into the database, and the jobs go back to the queue, where the next
# task (or another array) resumes them. A task killed outright loses at most the time since its
# last save (`COLLIDE_CHECKPOINT_SECONDS`, 300 s by default): its leases expire and other
# workers take the jobs from their last stored state. Each task names itself after its array
# job and index, so its jobs show as `collide-<job>_<task>/0` in `jobs.worker`.
#
#SBATCH --job-name=collide-worker
#SBATCH --cpus-per-task=8
#SBATCH --mem-per-cpu=1G
#SBATCH --time=24:00:00
#SBATCH --signal=B:TERM@120
#SBATCH --output=collide-worker-%A_%a.log
set -euo pipefail

: "${COLLIDE_DB:?set COLLIDE_DB to the campaign database, postgres://user@host/db}"
: "${SLURM_ARRAY_JOB_ID:?run this as a Slurm job array (sbatch --array=...)}"
: "${SLURM_ARRAY_TASK_ID:?run this as a Slurm job array (sbatch --array=...)}"

# Jobs at once per task (each on its own threads), and the threads each: the task's CPUs shared.
workers="${COLLIDE_WORKERS:-1}"
cpus="${SLURM_CPUS_PER_TASK:-1}"
threads=$(( cpus / workers > 0 ? cpus / workers : 1 ))
# Checkpoint files on the node's local scratch: the database holds the copy other nodes resume from.
scratch="${TMPDIR:-/tmp}/collide-${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}"
mkdir -p "${scratch}"
cd "${scratch}"

# `exec`, so that Slurm's SIGTERM reaches the worker itself.
exec "${COLLIDE_BIN:-collide}" worker \
  --db "${COLLIDE_DB}" \
  --workers "${workers}" \
  --threads-per-job "${threads}" \
  --name "collide-${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}" \
  --checkpoint-dir "${scratch}/checkpoints"

# The studies on a SLURM cluster, every job a SLURM job (snakemake-executor-plugin-slurm):
#
#   pip install -e '.[workflow,cluster]'
#   snakemake --profile profiles/slurm                                  # the paper's study
#   snakemake --profile profiles/slurm --configfile config/ci.yaml      # the short CI study
#
# ------------------------------------------------------------ edit these for your cluster
# slurm_partition: the partition (queue) every job goes to; "" takes the cluster's default.
# slurm_account:   the account charged; "" guesses it from your last jobs (sacct) or submits
#                  without one (add `slurm-no-account: true` below where accounts are unused).
# A rule that needs another partition gets its own slurm_partition under set-resources.
default-resources:
  slurm_partition: ""
  slurm_account: ""
  # Every cmdea job runs on one core (one BLAS thread, see the README); a rule's runtime and
  # memory below are its own.
  cpus_per_task: 1
  mem_mb: 1000
  runtime: 15
# -----------------------------------------------------------------------------------------

executor: slurm
# At most this many SLURM jobs queued or running at once.
jobs: 100
# A job SLURM ended (preempted, node failure, cancelled, out of time) is submitted once more,
# with twice the runtime (see estimate below); a second failure is reported.
retries: 1
# The other jobs go on when one fails; rerun with --rerun-incomplete to finish.
keep-going: true
# The status of jobs: the plugin picks sacct where accounting is set up, squeue otherwise
# (squeue needs MinJobAge of a few minutes, SLURM's default is 300 s).
# slurm-status-command: sacct
# SLURM's log of every job is in .snakemake/slurm_logs/; the plugin keeps only those of
# failed jobs.
# slurm-keep-successful-logs: true

# Each rule's request, from the measured peak memory (RSS) and wall time of one job of the
# paper's study (100 estimated units) on one core of a 2-core machine shared with other
# work, with headroom: memory about 3x the peak (but >= 1000 MB), runtime 10x the longest
# measured job (but >= 5 min). See the README, "On a cluster".
set-threads:
  estimate: 1
set-resources:
  # CMDEA 26-79 s, refined 20-70 s on top of its start, regular GA 94 s; peak RSS 0.3 GB
  estimate:
    mem_mb: 1000
    runtime: 20 * attempt
  # effect index: two passes per unit and its 5 neighbours; peak RSS 0.3 GB
  effect_index:
    mem_mb: 1000
    runtime: 15 * attempt
  # per scenario: rail profile, pass, noise (below, one job per spectrum)
  irregularity:
    runtime: 5 * attempt
  simulate:
    runtime: 5 * attempt
  noise:
    runtime: 5 * attempt

# Short jobs run together in one SLURM job instead of each waiting in the queue:
# - signal: the rail profile of a spectrum, the passes of every scenario on it and their
#   noise (connected through the shared profile: one job per spectrum);
# - report: the metrics of every scenario and method, every figure made from them and the
#   summary table (one job once the last estimation is done).
groups:
  irregularity: signal
  simulate: signal
  noise: signal
  metrics: report
  scenario_figure: report
  estimate_figure: report
  fig7a_convergence: report
  summary: report

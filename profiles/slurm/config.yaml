# The studies on a SLURM cluster, every job a SLURM job (snakemake-executor-plugin-slurm):
#
#   pip install -e '.[workflow,cluster]'
#   snakemake --profile profiles/slurm                                  # the paper's study
#   snakemake --profile profiles/slurm --configfile config/ci.yaml      # the short CI study
#   snakemake --profile profiles/slurm line                             # the 1 km line
#
# ------------------------------------------------------------ edit these for your cluster
# slurm_partition: the partition (queue) every job goes to; "" takes the cluster's default.
# slurm_account:   the account charged; "" guesses it from your last jobs (sacct) or, where
#                  that finds none, submits without one.
# A rule that needs another partition gets its own slurm_partition under set-resources.
default-resources:
  slurm_partition: ""
  slurm_account: ""
  # Every cmdea job runs on one core (one BLAS thread, see docs/performance.md); a rule's runtime and
  # memory below are its own.
  cpus_per_task: 1
  mem_mb: 1000
  runtime: 10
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

# Each rule's request, from one job of the paper's study (100 estimated units) measured with
# /usr/bin/time on one core of a 2-core machine that other work loaded (wall times inflated
# 3-4x, CPU times not): memory 1000 MB against a peak RSS of at most 284 MB; runtime about
# 10x the longest unloaded wall time and >= 3x the loaded one, doubled on the second
# attempt. See docs/cluster.md for the figures.
set-threads:
  estimate: 1
  estimate_improved_refined: 1
  line_estimate: 1
set-resources:
  # CMDEA 26-79 s, refined 47-117 s with its start, regular GA 94 s (docs/cluster.md, unloaded);
  # loaded: improved 358 s wall, 83 s CPU, 219 MB; refined 269 s wall, 68 s CPU, 284 MB
  estimate:
    mem_mb: 1000
    runtime: 20 * attempt
  # the improved estimate and the refined one from it, one job: the two above in a row
  estimate_improved_refined:
    mem_mb: 1000
    runtime: 30 * attempt
  # 19 s wall, 3.8 s CPU, 222 MB (the first job after installing compiles the kernel)
  effect_index:
    runtime: 10 * attempt
  # 5.4 s wall, 1.4 s CPU, 157 MB
  irregularity:
    runtime: 5 * attempt
  # 10.6 s wall, 2.9 s CPU, 219 MB
  simulate:
    runtime: 5 * attempt
  # 6.8 s wall, 1.4 s CPU, 157 MB
  noise:
    runtime: 5 * attempt
  # metrics 1.3 s wall, 44 MB; figures 7-11 s wall, 90-103 MB; summary as metrics. A group
  # job asks for the sum of its jobs' runtimes (over its 2 cores): the report group of the
  # paper's study, about 55 of these, gets about 1 h.
  metrics:
    runtime: 2 * attempt
  summary:
    runtime: 2 * attempt
  scenario_figure:
    runtime: 2 * attempt
  estimate_figure:
    runtime: 2 * attempt
  fig7a_convergence:
    runtime: 2 * attempt
  fig4_signal:
    runtime: 2 * attempt
  fig5_effect_index:
    runtime: 2 * attempt
  # The field study (snakemake ... field): its rules declare their requests in the rules, from
  # the same figures; on a cluster they get the paper study's retries with a longer runtime.
  field_simulate:
    runtime: 5 * attempt
  field_measure:
    runtime: 5 * attempt
  field_estimate:
    mem_mb: 1000
    runtime: 20 * attempt
  field_estimate_improved_refined:
    mem_mb: 1000
    runtime: 30 * attempt
  # The line (snakemake ... line): one job per segment, side by side (no group). Its rules
  # declare their requests (a segment's estimate: line.estimate_resources); here the
  # runtimes grow on the retry. A 1 km campaign's pass (160 slabs and 10 of lead-in) is the
  # longest job.
  line_campaign:
    mem_mb: 8000
    runtime: 120 * attempt
  line_import:
    mem_mb: 4000
    runtime: 30 * attempt
  line_split:
    mem_mb: 4000
    runtime: 20 * attempt
  line_estimate:
    mem_mb: 2000
    runtime: 60 * attempt
  line_stitch:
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
  # the field study: each truth pass with its campaign record, and its tables and figures
  field_truth: field_signal
  field_simulate: field_signal
  field_measure: field_signal
  field_metrics: field_report
  field_summary: field_report
  field_figures: field_report
  # the line: its maps, the comparison and the summary once the last segment is stitched;
  # line_estimate is in no group, so that every segment is a SLURM job of its own
  line_map: line_report
  line_compare: line_report
  line_summary: line_report

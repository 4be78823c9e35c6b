# Default command-line settings, used by every `snakemake` run from the repository root
# (override them on the command line, or skip them with --workflow-profile none).
cores: 2
printshellcmds: true
show-failed-logs: true
rerun-incomplete: true
latency-wait: 5

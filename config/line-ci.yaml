# The CI-sized line (.ci/run): the 100 m example campaign (16 estimated slabs, a line of 22),
# in segments of 4 estimated slabs sharing 1, so that the line is 5 segments that run side by
# side. Laid over config/config.yaml and config/line.yaml; results under results/ci/line.
#
#   snakemake --cores 2 line --configfile config/line-ci.yaml
results: results/ci
line:
  recipe: examples/line/line-100m.yaml
  segment_slabs: 4
  overlap_slabs: 1
  # robust on known 5 + 4 + known 1 = 10 slabs
  estimate_resources: {mem_mb: 1500, runtime: 30}

# The CI-sized line under ideal conditions (.ci/run): examples/line/line-100m-ideal.yaml, the
# 100 m example's line, defects and inspections with the estimator's own model and 1 % white
# noise only, in the segments of config/line-ci.yaml; results under results/ci/ideal/line.
# It checks the line's machinery (import, split, segments, stitch) against the estimator's
# own performance; config/line-ci.yaml is the same line under the field's conditions.
#
#   snakemake --cores 2 line --configfile config/line-ci-ideal.yaml
results: results/ci/ideal
line:
  recipe: examples/line/line-100m-ideal.yaml
  segment_slabs: 4
  overlap_slabs: 1
  estimate_resources: {mem_mb: 1500, runtime: 30}

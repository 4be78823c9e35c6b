# The 100 m example line under ideal conditions: the campaign of line-100m.yaml (the same
# line, rail profile, defects and inspections) with the truth = the estimator's nominal model
# (no track scatter) and a record that carries only the paper's 1 % white noise and the
# train's moving start: no sensor filter, no profile error, registration offset or odometer
# error. What it measures is the line's machinery (export, import, split, segments, stitch)
# against the estimator's own performance, not the field's conditions (line-100m.yaml).
#
#   python examples/line/make_campaign.py examples/line/line-100m-ideal.yaml -o DIR
name: line-100m-ideal
description: >-
  the 100 m example line with the estimator's own model and 1 % white noise only
model: config/model.yaml
estimated_slabs: 16
chainage_origin_m: 12000.0
speed_kmh: 300
spectrum: china
lead_in_m: 65.0
record_end_margin_m: 1.95
logger_rate_hz: 10000
seeds:
  profile: 12001
  scatter: 12002
measure:
  noise_level: 0.01
defects:
  - {units: [23], degree: 0.6}
  - {units: [71, 72], degree: 0.5}
  - {units: [128], degree: 0.3}
inspections:
  - name: 2027-03
    seed: 1
  - name: 2027-09
    seed: 2
    changes:
      - {units: [23], degree: 0.9}

# The CI-sized example campaign: about 100 m of CRTS II slab track inspected twice.
#
#   python examples/line/make_campaign.py examples/line/line-100m.yaml -o DIR
#
# The line is the stretch that is estimated (estimated_slabs) plus the model's known slabs
# before it (geometry.known_slabs_before: 5) and after it (known_slabs_after: 1): here
# 16 + 6 = 22 slabs of 6.5 m, 143 m from km 12+000; the estimated units are km
# 12+032.5 to 12+136.5 (160 units of 0.65 m).
name: line-100m
description: >-
  104 m of estimated slab track (16 slabs) at km 12+032.5, two inspections six months apart
# the estimator's nominal model the truth is made from (the truth adds the scatter below)
model: config/model.yaml
estimated_slabs: 16
# chainage (m) of the start of the line's first slab: km 12+000
chainage_origin_m: 12000.0
speed_kmh: 300
spectrum: china
# m the train runs on healthy track before the line's first slab (a moving start), and m the
# record runs past the last estimated unit (the odometer may read slow)
lead_in_m: 65.0
record_end_margin_m: 1.95
# The logger's rate: the truth is simulated at this rate (integration.sampling_rate of the
# truth model); cmdea import resamples a faster logger to the estimator model's 10 kHz.
# 10 kHz, not a DAQ's common 20 kHz: at 20 kHz the model's automatic rail-mode count
# (rail.modes: auto, the stability limit) rises by half (8-slab track: 167 modes against
# 114), and the truth's wheel acceleration, decimated to 10 kHz, differs from the 10 kHz
# model's by 7.3 % of its RMS (0.8 % with the mode count held at 114); on the 8-slab CI track
# (1 % noise, robust) that took E from 0.0009 to 0.045 and lost the 0.4 pair and the 0.7
# unit. A truth at 20 kHz is a truth with more rail modes than the estimator's model.
logger_rate_hz: 10000
seeds:
  profile: 12001      # the rail profile (China spectrum), the same at every inspection
  scatter: 12002      # the track's scatter, the same at every inspection
# Track scatter of the truth (cmdea.variability, as the field study's `field` scenario):
# per-pad stiffness and per-unit mortar stiffness, lognormal around the nominal values.
variability:
  rail_pad.stiffness: {cov: 0.10, correlation_length_m: 0.65}
  ca_mortar.stiffness_per_length: {cov: 0.05, correlation_length_m: 3.25}
# The measurement chain (cmdea measure): sensor noise of 4e-4 m/s^2/sqrt(Hz) behind a 2 kHz
# Butterworth anti-alias filter (order 4); the recording car's longitudinal level with 0.1 mm
# RMS error and nothing shorter than 1.5 m, registered 0.3 m off; the odometer 0.2 % fast.
measure:
  noise_density: 4.0e-4
  lowpass_hz: 2000
  profile_error_mm: 0.1
  profile_min_wavelength_m: 1.5
  profile_offset_m: 0.3
  speed_error: 0.002
# Defects at the first inspection: units numbered 1.. along the estimated stretch (unit 1 is
# the first unit of slab 6), each a list of units of one degree.
defects:
  - {units: [23], degree: 0.6}          # a single loose unit, slab 8
  - {units: [71, 72], degree: 0.5}      # a clustered pair, slab 13
  - {units: [128], degree: 0.3}         # a slight one, slab 18
# Each inspection: its name (a directory), its measurement seed (sensor noise; the profile
# error uses [seed, 1]), options of the measurement chain that differ, and the changes of the
# degrees since the inspection before.
inspections:
  - name: 2027-03
    seed: 1
  - name: 2027-09
    seed: 2
    measure: {speed_error: -0.001, profile_offset_m: -0.2}
    changes:
      - {units: [23], degree: 0.9}      # the single loose unit has grown

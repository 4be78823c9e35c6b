# An example campaign of about 300 m of CRTS II slab track inspected twice.
#
#   python examples/line/make_campaign.py examples/line/line-300m.yaml -o DIR
#
# The line is the stretch that is estimated (estimated_slabs) plus the model's known slabs
# before it (geometry.known_slabs_before: 5) and after it (known_slabs_after: 1): here
# 46 + 6 = 52 slabs of 6.5 m, 338 m from km 12+000; the estimated units are km 12+032.5 to
# 12+331.5 (460 units of 0.65 m). Every entry is explained in line-100m.yaml.
name: line-300m
description: >-
  299 m of estimated slab track (46 slabs) at km 12+032.5, two inspections six months apart
model: config/model.yaml
estimated_slabs: 46
chainage_origin_m: 12000.0
speed_kmh: 300
spectrum: china
lead_in_m: 65.0
record_end_margin_m: 1.95
logger_rate_hz: 10000     # not 20 kHz: see line-100m.yaml
seeds:
  profile: 12301
  scatter: 12302
variability:
  rail_pad.stiffness: {cov: 0.10, correlation_length_m: 0.65}
  ca_mortar.stiffness_per_length: {cov: 0.05, correlation_length_m: 3.25}
measure:
  noise_density: 4.0e-4
  lowpass_hz: 2000
  profile_error_mm: 0.1
  profile_min_wavelength_m: 1.5
  profile_offset_m: 0.3
  speed_error: 0.002
defects:
  - {units: [37], degree: 0.6}          # single loose units
  - {units: [205], degree: 0.4}
  - {units: [312, 313], degree: 0.7}    # a clustered pair
  - {units: [418], degree: 0.3}
inspections:
  - name: 2027-03
    seed: 1
  - name: 2027-09
    seed: 2
    measure: {speed_error: -0.001, profile_offset_m: -0.2}
    changes:
      - {units: [205], degree: 0.8}     # grown

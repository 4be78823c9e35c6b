# The example campaign of the docs (docs/line.md): 1 km of CRTS II slab track inspected twice.
#
#   python examples/line/make_campaign.py examples/line/line-1km.yaml -o DIR
#   snakemake --cores 2 line          # config/line.yaml: generates it into results/line/
#
# The line is the stretch that is estimated (estimated_slabs) plus the model's known slabs
# before it (geometry.known_slabs_before: 5) and after it (known_slabs_after: 1): here
# 154 + 6 = 160 slabs of 6.5 m, 1040 m from km 12+000; the estimated units are km 12+032.5
# to 12+1033.5 (1540 units of 0.65 m). Every entry is explained in line-100m.yaml.
name: line-1km
description: >-
  1001 m of estimated slab track (154 slabs) at km 12+032.5, two inspections six months apart
model: config/model.yaml
estimated_slabs: 154
chainage_origin_m: 12000.0
speed_kmh: 300
spectrum: china
lead_in_m: 65.0
record_end_margin_m: 1.95
logger_rate_hz: 10000     # not 20 kHz: see line-100m.yaml
seeds:
  profile: 13001
  scatter: 13002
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
  - {units: [84], degree: 0.6}          # single loose units
  - {units: [377], degree: 0.3}
  - {units: [652, 653], degree: 0.7}    # a clustered pair
  - {units: [1011], degree: 0.5}
  - {units: [1296], degree: 0.9}
  - {units: [1459, 1460], degree: 0.4}  # another pair
inspections:
  - name: 2027-03
    seed: 1
  - name: 2027-09
    seed: 2
    measure: {speed_error: -0.001, profile_offset_m: -0.2}
    changes:
      - {units: [377], degree: 0.7}     # grown

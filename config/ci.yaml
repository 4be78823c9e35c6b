# The CI study: the short track of config/ci-model.yaml (20 estimated units), few scenarios,
# GA seeds and generations, so that .ci/run takes a few minutes on 2 cores. A complete
# configuration (a --configfile replaces config/config.yaml); checked by the same schema.
#
#   snakemake --cores 2 --configfile config/ci.yaml
#
# Its metrics are compared with tests/regression/ci_metrics.csv (regenerate that with
# tests/regression/update_reference after an intended change). The paper's E values do not
# apply to this track and are left out.

model_config: config/ci-model.yaml
results: results/ci

# Adjacent damaged units (a 1.3 m defect), a partial degree and a fully disengaged unit next
# to the last estimated one, on 20 units.
damage: "3:0.4,4:0.4,12:0.7,19:1"

irregularity_seed: 1
noise_seed: 1

ga:
  seeds: 3
  first_seed: 1
  generations: 30

detection_threshold: 0.05

scenarios:
  baseline:
    description: "300 km/h, China spectrum, no noise, short track"
    speed_kmh: 300
    spectrum: china
    noise_level: 0.0
    methods: [improved, regular, refined]
  speed360:
    description: "360 km/h, short track"
    speed_kmh: 360
    spectrum: china
    noise_level: 0.0
    methods: [improved, refined]
  german:
    description: "German low-disturbance spectrum, short track"
    speed_kmh: 300
    spectrum: german-low
    noise_level: 0.0
    methods: [improved, refined]
  noise5:
    description: "5 % noise, short track"
    speed_kmh: 300
    spectrum: china
    noise_level: 0.05
    methods: [improved, refined]

figures:
  signal: baseline
  speeds: [speed360]
  spectra: [german]
  noise: [noise5]

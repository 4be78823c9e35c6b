# The overlay the README's field-study table was measured with (snakemake --cores 2 field
# --configfile config/field-measured.yaml): 1 realisation, robust in every scenario, robust_ref
# where the targets ask for it (field) and in two checks (ideal, pads_p10).
field:
  realisations: 1
  methods: [improved, refined, robust]
  scenarios:
    ideal: {methods: [improved, refined, regular, robust, robust_ref]}
    pads_p10: {methods: [improved, refined, robust, robust_ref]}
    field: {methods: [improved, refined, robust, robust_ref]}

$schema: "https://json-schema.org/draft/2020-12/schema"
title: cmdea workflow configuration
description: >-
  The study of Shi et al. (Shock and Vibration 2019, 4281514) as data: the model file, the
  damage that is to be found, the seeds, the scenario grid (speed, irregularity spectrum,
  measurement noise, estimators) and which scenarios each of the paper's figures shows.
type: object
additionalProperties: false
required:
  - model_config
  - damage
  - irregularity_seed
  - noise_seed
  - ga
  - scenarios
  - figures

$defs:
  damage_spec:
    description: >-
      Disengagement degrees as unit:degree pairs, units in the paper's numbering of the
      estimated units (1-based), degrees in [0, 1]; e.g. "11:0.2,31:0.4,51:0.6,71:0.8,91:1".
      An empty string is a healthy track.
    type: string
    pattern: "^$|^ *[1-9][0-9]* *: *(0(\\.[0-9]*)?|1(\\.0*)?|\\.[0-9]+) *(, *[1-9][0-9]* *: *(0(\\.[0-9]*)?|1(\\.0*)?|\\.[0-9]+) *)*$"
  method:
    type: string
    enum: [improved, regular, refined]
    description: >-
      improved: the paper's CMDEA (shifting-window GA with the healthy first seed);
      regular: one GA over all units at once (paper Table 4); refined: CMDEA followed by a
      local refinement of every phase.
  paper_E:
    description: The paper's error E (Eq. 13) for this scenario, by method.
    type: object
    additionalProperties: false
    properties:
      improved: {type: number, exclusiveMinimum: 0}
      regular: {type: number, exclusiveMinimum: 0}
      refined: {type: number, exclusiveMinimum: 0}
  scenario_names:
    type: array
    items: {type: string, pattern: "^[A-Za-z][A-Za-z0-9_]*$"}
    uniqueItems: true
  scenario:
    type: object
    additionalProperties: false
    required: [speed_kmh, spectrum, noise_level, methods]
    properties:
      description:
        type: string
      speed_kmh:
        description: Train speed (km/h).
        type: number
        exclusiveMinimum: 0
        maximum: 500
      spectrum:
        description: Vertical track irregularity spectrum of the rail profile.
        type: string
        enum: [china, german-low, german-high, none]
      noise_level:
        description: >-
          Gaussian measurement noise as a fraction of the clean signal's RMS
          (0.05 = 5 %, SNR 26 dB); 0 estimates from the clean signal.
        type: number
        minimum: 0
        maximum: 1
      methods:
        type: array
        items: {$ref: "#/$defs/method"}
        minItems: 1
        uniqueItems: true
      damage:
        description: Overrides the top-level damage for this scenario.
        $ref: "#/$defs/damage_spec"
      paper_E:
        $ref: "#/$defs/paper_E"

properties:
  model_config:
    description: >-
      Model parameter file ({value, unit, source} entries) passed to every cmdea command with
      --config; a partial file with the sections of config/model.yaml overrides those entries.
    type: string
    minLength: 1
  results:
    description: Directory that receives every output of the workflow.
    type: string
    minLength: 1
    pattern: "^[^{}]+$"
    default: results
  damage:
    $ref: "#/$defs/damage_spec"
  irregularity_seed:
    description: Seed of the track irregularity sample (one sample per spectrum).
    type: integer
    minimum: 0
  noise_seed:
    description: Seed of the measurement noise.
    type: integer
    minimum: 0
  detection_threshold:
    description: A unit counts as damaged when d exceeds this (precision and recall).
    type: number
    minimum: 0
    exclusiveMaximum: 1
    default: 0.05
  ga:
    type: object
    additionalProperties: false
    required: [seeds]
    properties:
      seeds:
        description: Number of GA seeds per estimation; the table reports medians over them.
        type: integer
        minimum: 1
      first_seed:
        description: The GA seeds are first_seed, first_seed + 1, ...
        type: integer
        minimum: 0
        default: 1
      generations:
        description: Largest number of GA generations per phase; null keeps the estimator's own.
        type: [integer, "null"]
        minimum: 1
        default: null
  scenarios:
    description: The scenario grid, by name (a letter, then letters, digits or _).
    type: object
    minProperties: 1
    propertyNames: {pattern: "^[A-Za-z][A-Za-z0-9_]*$"}
    additionalProperties: {$ref: "#/$defs/scenario"}
  figures:
    description: >-
      Which scenarios each of the paper's figures shows. signal: Fig. 4 (measured signal),
      Fig. 5 (effect index at its speed and spectrum) and Fig. 7 (convergence, estimate
      against truth); speeds: Fig. 8; spectra: Fig. 9; noise: Fig. 10. An empty list (or a
      null signal) leaves the figure out.
    type: object
    additionalProperties: false
    required: [signal, speeds, spectra, noise]
    properties:
      signal:
        type: [string, "null"]
        pattern: "^[A-Za-z][A-Za-z0-9_]*$"
      speeds: {$ref: "#/$defs/scenario_names"}
      spectra: {$ref: "#/$defs/scenario_names"}
      noise: {$ref: "#/$defs/scenario_names"}

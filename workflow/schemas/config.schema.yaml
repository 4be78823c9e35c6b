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
  - field
  - line

$defs:
  damage_spec:
    description: >-
      Disengagement degrees as unit:degree pairs, units in the paper's numbering of the
      estimated units (1-based), degrees in [0, 1]; e.g. "11:0.2,31:0.4,51:0.6,71:0.8,91:1".
      An empty string is a healthy track.
    type: string
    pattern: "^$|^ *[1-9][0-9]* *: *(0(\\.[0-9]*)?|1(\\.0*)?|\\.[0-9]+) *(, *[1-9][0-9]* *: *(0(\\.[0-9]*)?|1(\\.0*)?|\\.[0-9]+) *)*$"
  method:
    description: >-
      A method of the paper study: a cmdea estimator (refined: from the phased GA's estimate,
      as the paper's CMDEA is refined), or refined_gn (the refined fit from gn_continuation,
      the package's own start from the healthy track; one run, it draws no random number).
    type: string
    enum: [improved, regular, refined, refined_gn, robust]
  field_method:
    description: >-
      A method of the field study: a cmdea estimator, or robust_ref (robust given the
      scenario's reference pass).
    type: string
    enum: [improved, regular, refined, robust, robust_ref]
    description: >-
      improved: the paper's CMDEA (shifting-window GA with the healthy first seed);
      regular: one GA over all units at once (paper Table 4); refined: CMDEA followed by a
      bounded Levenberg-Marquardt fit of all units with a healthy prior; robust: the refined
      fit with the model's nuisances calibrated on known track, intervals and flags.
  paper_E:
    description: The paper's error E (Eq. 13) for this scenario, by method.
    type: object
    additionalProperties: false
    properties:
      improved: {type: number, exclusiveMinimum: 0}
      regular: {type: number, exclusiveMinimum: 0}
      refined: {type: number, exclusiveMinimum: 0}
      refined_gn: {type: number, exclusiveMinimum: 0}
      robust: {type: number, exclusiveMinimum: 0}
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

  field_measure:
    description: >-
      Options of cmdea measure (the measurement chain of a campaign), by their long names with
      _ for -; null drops an option the defaults give.
    type: object
    additionalProperties: false
    properties:
      noise_level:
        description: The paper's white noise, this share of the clean RMS (0.01 = 1 %).
        type: [number, "null"]
        minimum: 0
        maximum: 1
      noise_density:
        description: Sensor noise density, m/s^2/sqrt(Hz).
        type: [number, "null"]
        minimum: 0
      lowpass_hz:
        description: Sensor and anti-aliasing low-pass, -3 dB frequency (Hz).
        type: [number, "null"]
        exclusiveMinimum: 0
      profile_error_mm:
        description: RMS error of the recording car's profile (mm).
        type: [number, "null"]
        minimum: 0
      profile_min_wavelength_m:
        description: Shortest wavelength the recording car reports (m).
        type: [number, "null"]
        exclusiveMinimum: 0
      profile_offset_m:
        description: Longitudinal registration error of the profile (m).
        type: [number, "null"]
      speed_error:
        description: Odometer error E, the file says v (1 + E) (0.005 = +0.5 %).
        type: [number, "null"]
        exclusiveMinimum: -1
        maximum: 1
  field_truth_entry:
    description: >-
      A model parameter of the truth: {value: ...} or a bare number as in config/model.yaml,
      or {factor: f}, f times the estimator model's value.
    oneOf:
      - type: [number, string]
      - type: object
        required: [value]
        properties:
          value: {}
          unit: {type: string}
          source: {type: string}
        additionalProperties: false
      - type: object
        required: [factor]
        properties:
          factor: {type: number, exclusiveMinimum: 0}
        additionalProperties: false
  field_scatter:
    type: object
    additionalProperties: false
    required: [cov, correlation_length_m]
    properties:
      cov: {type: number, minimum: 0}
      correlation_length_m: {type: number, exclusiveMinimum: 0}
  field_truth:
    description: >-
      What the truth model differs by (for cmdea simulate only): entries of config/model.yaml's
      sections, and variability (track scatter, seeded by the realisation).
    type: object
    propertyNames: {pattern: "^[a-z][a-z_]*$"}
    properties:
      variability:
        type: object
        additionalProperties: false
        properties:
          rail_pad.stiffness: {$ref: "#/$defs/field_scatter"}
          rail_pad.damping: {$ref: "#/$defs/field_scatter"}
          ca_mortar.stiffness_per_length: {$ref: "#/$defs/field_scatter"}
          ca_mortar.damping_per_length: {$ref: "#/$defs/field_scatter"}
    additionalProperties:
      type: object
      propertyNames: {pattern: "^[a-z][a-z0-9_]*$"}
      additionalProperties: {$ref: "#/$defs/field_truth_entry"}
  field_scenario:
    type: object
    additionalProperties: false
    properties:
      description: {type: string}
      truth: {$ref: "#/$defs/field_truth"}
      lead_in_m:
        description: m of approach the truth pass runs before the estimator's pass.
        type: number
        minimum: 0
        default: 0
      measure: {$ref: "#/$defs/field_measure"}
      estimator_model:
        description: The model file cmdea estimate believes (default field.estimator_model).
        type: string
        minLength: 1
      methods:
        type: array
        items: {$ref: "#/$defs/field_method"}
        minItems: 1
        uniqueItems: true
      mismatch:
        description: The scenario's place on a mismatch axis of the figure.
        type: object
        additionalProperties: false
        required: [parameter, change, unit]
        properties:
          parameter: {type: string, minLength: 1}
          change: {type: number}
          unit: {type: string}
  int_range:
    type: array
    items: {type: integer, minimum: 1}
    minItems: 2
    maxItems: 2
  field:
    description: >-
      The field study (snakemake field): truth and belief apart, a campaign's measurement
      chain, realisations with random damage patterns, detection metrics.
    type: object
    additionalProperties: false
    required: [realisations, speed_kmh, spectrum, methods, reference, measure, damage, scenarios,
               figures]
    properties:
      realisations:
        description: Realisations per scenario (seeds of damage, profile, scatter, noise, GA).
        type: integer
        minimum: 1
      first_realisation: {type: integer, minimum: 0, default: 1}
      speed_kmh: {type: number, exclusiveMinimum: 0, maximum: 500}
      record_end_margin_m:
        description: m past the last estimated unit the truth pass and its record run.
        type: number
        minimum: 0
        default: 1.95
      spectrum:
        type: string
        enum: [china, german-low, german-high, none]
      estimator_model:
        description: The model the estimators believe (null = model_config).
        type: [string, "null"]
        default: null
      methods:
        type: array
        items: {$ref: "#/$defs/field_method"}
        minItems: 1
        uniqueItems: true
      information:
        description: >-
          The analysis of where the damage information lives (rule field_information,
          docs/profile-information.md): sensitivity per frequency band at these speeds, and
          the degrees' posterior SD jointly with a B-spline correction of the profile.
        type: object
        additionalProperties: false
        required: [speeds, noise_level, error_rms_mm, profile_sd_mm, knot_spacing_m,
                   min_wavelength_m]
        properties:
          noise_level: {type: number, exclusiveMinimum: 0}
          speeds:
            type: array
            items: {type: number, exclusiveMinimum: 0, maximum: 500}
            minItems: 1
          error_rms_mm: {type: number, exclusiveMinimum: 0}
          profile_sd_mm:
            type: array
            items: {type: number, exclusiveMinimum: 0}
            minItems: 1
          knot_spacing_m: {type: number, exclusiveMinimum: 0}
          min_wavelength_m: {type: number, exclusiveMinimum: 0}
      start_method:
        description: >-
          Where refined, robust and robust_ref start (cmdea estimate --start-method):
          gn_continuation or coarse_to_fine from the healthy track, or improved, the paper's
          phased GA (its saved estimate where the scenario runs improved too).
        type: string
        enum: [gn_continuation, coarse_to_fine, improved]
        default: gn_continuation
      reference:
        description: >-
          The reference pass of robust_ref: the same truth track, healthy, at an earlier date.
        type: object
        additionalProperties: false
        required: [speed_kmh]
        properties:
          speed_kmh: {type: number, exclusiveMinimum: 0, maximum: 500}
      select:
        description: The scenarios to run (null = all).
        type: [array, "null"]
        items: {type: string}
        minItems: 1
        uniqueItems: true
        default: null
      measure: {$ref: "#/$defs/field_measure"}
      damage:
        type: object
        additionalProperties: false
        required: [count, length_units, degree, gap_units]
        properties:
          count: {$ref: "#/$defs/int_range"}
          length_units: {$ref: "#/$defs/int_range"}
          degree:
            type: array
            items: {type: number, exclusiveMinimum: 0, maximum: 1}
            minItems: 2
            maxItems: 2
          gap_units: {type: integer, minimum: 0}
      quantiles:
        type: array
        items: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
        default: [0.1, 0.9]
      pod_bins:
        type: array
        items: {type: number, minimum: 0, maximum: 1}
        minItems: 2
        default: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
      figures:
        type: object
        additionalProperties: false
        required: [reference, pod, estimate]
        properties:
          reference: {type: string}
          pod: {type: array, items: {type: string}}
          estimate:
            type: object
            additionalProperties: false
            required: [scenario, method]
            properties:
              scenario: {type: string}
              method: {$ref: "#/$defs/field_method"}
      scenarios:
        type: object
        minProperties: 1
        propertyNames: {pattern: "^[A-Za-z][A-Za-z0-9_]*$"}
        additionalProperties: {$ref: "#/$defs/field_scenario"}

  line_inspection:
    description: >-
      One inspection of the line: the campaign files cmdea import reads (docs/line.md), or,
      with line.recipe, only its name (the files the recipe makes).
    type: object
    additionalProperties: false
    required: [name]
    properties:
      name: {type: string, pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]*$"}
      acceleration: {type: string, minLength: 1}
      positions: {type: string, minLength: 1}
      profile: {type: string, minLength: 1}
      layout: {type: [string, "null"], minLength: 1}
      truth: {type: [string, "null"], minLength: 1}
      acceleration_unit: {type: [string, "null"], enum: [m/s2, g, null]}
      axle: {type: [string, "null"], minLength: 1}
      first_slab_chainage_m: {type: [number, "null"]}
  line:
    description: >-
      A line inspected in segments (snakemake line): the campaign of each inspection, the
      segments, the estimator (docs/line.md).
    type: object
    additionalProperties: false
    required: [recipe, inspections, method, segment_slabs, overlap_slabs]
    properties:
      recipe:
        description: >-
          An example campaign's recipe (examples/line/*.yaml) whose files the workflow makes;
          null: every inspection names its files.
        type: [string, "null"]
        minLength: 1
      inspections:
        description: "The inspections, oldest first (null with a recipe: the recipe's)."
        type: [array, "null"]
        items: {$ref: "#/$defs/line_inspection"}
        minItems: 1
      compare:
        description: "The two inspections compared (null: the first and the last)."
        type: [array, "null"]
        items: {type: string}
        minItems: 2
        maxItems: 2
        default: null
      model_config:
        description: The estimator's model (null = model_config).
        type: [string, "null"]
        minLength: 1
        default: null
      method:
        description: The estimator of every segment (cmdea estimate --method).
        type: string
        enum: [improved, regular, refined, robust]
      profile_error_mm:
        description: >-
          The recording car's stated RMS error of the profile (mm): the robust method fits a
          correction of the profile with it (cmdea estimate --profile-error-mm); null or 0
          takes the profile as exact.
        type: [number, "null"]
        minimum: 0
        default: null
      segment_slabs:
        description: Estimated slabs per segment.
        type: integer
        minimum: 1
      overlap_slabs:
        description: Estimated slabs two consecutive segments share.
        type: integer
        minimum: 0
      register:
        description: cmdea import registers the profile to the record (false --no-register).
        type: boolean
        default: true
      register_window_m:
        description: m of record the registration correlates.
        type: number
        exclusiveMinimum: 0
        default: 60
      estimate_resources:
        description: mem_mb and runtime (min) of one segment's estimate job.
        type: object
        additionalProperties: false
        required: [mem_mb, runtime]
        properties:
          mem_mb: {type: integer, minimum: 100}
          runtime: {type: integer, minimum: 1}
        default: {mem_mb: 2000, runtime: 60}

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
  field:
    $ref: "#/$defs/field"
  line:
    $ref: "#/$defs/line"

# Truth model of example campaign line-100m, written by examples/line/make_campaign.py from examples/line/line-100m.yaml
vehicle:
  car_body_mass:
    value: 26100.0
    unit: kg
    source: paper Table 1 (CRH2 trailer)
  bogie_mass:
    value: 2600.0
    unit: kg
    source: paper Table 1
  wheelset_mass:
    value: 2100.0
    unit: kg
    source: paper Table 1
  car_body_pitch_inertia:
    value: 1.28e6
    unit: kg m^2
    source: paper Table 1
  bogie_pitch_inertia:
    value: 1424.0
    unit: kg m^2
    source: paper Table 1
  primary_stiffness_per_axle_box:
    value: 1.176e6
    unit: N/m
    source: paper Table 1 row 'stiffness of primary suspension' (label and symbol
      K_pz agree); within the published 0.75-1.2 MN/m per axle box
  axle_boxes_per_wheelset:
    value: 2
    unit: '-'
    source: one primary spring and damper each side
  primary_damping_per_axle_box:
    value: 2.0e4
    unit: N s/m
    source: published high-speed cars 1e4-3e4 N s/m per axle box (domain notes). Table
      1's 1.02e6 N s/m gives a bogie bounce damping ratio near 18 and is not used
  secondary_stiffness_per_bogie:
    value: 9.91e5
    unit: N/m
    source: paper Table 1 row 'stiffness of secondary suspension', read as the total
      of the two air springs of one bogie; gives car-body bounce 1.4 Hz
  secondary_damping_per_bogie:
    value: 4.0e4
    unit: N s/m
    source: two dampers of 2e4 N s/m, inside the published 1e4-4.5e4 N s/m (domain
      notes). Table 1's 1.96e5 N s/m gives a car-body bounce damping ratio of 0.86
      and is not used
  half_wheelbase:
    value: 1.25
    unit: m
    source: paper Table 1, l_t
  half_bogie_pivot_distance:
    value: 8.75
    unit: m
    source: paper Table 1, l_c
  wheel_radius:
    value: 0.43
    unit: m
    source: paper Table 1
contact:
  tread:
    value: worn
    unit: '-'
    source: paper Sec. 2.3 ('wear type' tread); worn or conical
  gravity:
    value: 9.81
    unit: m/s^2
    source: standard
rail:
  youngs_modulus:
    value: 2.059e11
    unit: Pa
    source: paper Table 2
  second_moment_of_area:
    value: 3.217e-05
    unit: m^4
    source: paper Table 2 (CHN60 rail)
  mass_per_length:
    value: 60.64
    unit: kg/m
    source: paper Table 2
  modes:
    value: auto
    unit: '-'
    source: '''auto'' = the most modes the stability limit h*omega_max < 2 allows
      (Zhai 1996), found by eigen-analysis of the linearised coupled system; or a
      whole number (refused if unstable)'
rail_pad:
  stiffness:
    value: 6.0e7
    unit: N/m
    source: paper Table 2, per fastener
  damping:
    value: 7.5e4
    unit: N s/m
    source: paper Table 2, per fastener
  spacing:
    value: 0.65
    unit: m
    source: paper Table 2
slab:
  length:
    value: 6.5
    unit: m
    source: paper Table 2 (CRTS II)
  mass_per_rail:
    value: 4150.0
    unit: kg
    source: half of paper Table 2's 8.3e3 kg slab (one rail carries half the slab)
  youngs_modulus:
    value: 3.9e10
    unit: Pa
    source: paper Table 2 (3.9e4 MPa)
  second_moment_of_area_per_rail:
    value: 0.00085
    unit: m^4
    source: half of 2.55 m x 0.2 m / 12 = 1.7e-3 m^4 (CRTS II slab, b0 = 2.55 m from
      paper Sec. 2.5, 0.2 m thick); Table 2's 3.32e7 m^4 is a misprint
  bending_modes:
    value: 6
    unit: '-'
    source: 'free-free bending modes per slab besides bounce and pitch (6th: half-wavelength
      1.0 m, about 480 Hz); needed for the local effect of one unit (paper Fig. 5)'
ca_mortar:
  stiffness_per_length:
    value: 1.25e9
    unit: N/m^2
    source: paper Table 2, read per metre per rail (published per-rail set 1.5e9,
      S&V 2014 304219)
  damping_per_length:
    value: 3.458e4
    unit: N s/m^2
    source: paper Table 2, per metre per rail
  unit_length:
    value: 0.65
    unit: m
    source: paper Sec. 2.5, l_s
  units_per_slab:
    value: 10
    unit: '-'
    source: paper Sec. 2.5
  points_per_unit:
    value: 2
    unit: '-'
    source: midpoint quadrature points per unit for the distributed mortar spring-damper
support_layer:
  mass_per_length_per_rail:
    value: 1106.0
    unit: kg/m
    source: CRTS II hydraulically bound layer 2.95 m x 0.30 m, 2500 kg/m^3, half per
      rail
  youngs_modulus:
    value: 2.55e10
    unit: Pa
    source: C15 concrete (Zhai, Vehicle-Track Coupled Dynamics, slab-track parameters)
  second_moment_of_area_per_rail:
    value: 0.00332
    unit: m^4
    source: half of 2.95 m x 0.30 m^3 / 12 = 6.64e-3 m^4
  damping_ratio:
    value: 0.05
    unit: '-'
    source: modal damping ratio of the support-layer modes (structural damping of
      concrete, 2-5 %)
  mode_half_wavelength:
    value: 1.3
    unit: m
    source: shortest half-wavelength of the simply supported support-layer modes (2
      CA units)
subgrade:
  stiffness_per_length:
    value: 2.8e8
    unit: N/m^2
    source: K30 = 190 MPa/m (high-speed subgrade surface layer, as used in Zhai-school
      slab-track models) over half the 2.95 m support-layer width, per rail
  damping_per_length:
    value: 1.33e5
    unit: N s/m^2
    source: 90 kN s/m^3 (Zhai-school slab-track models) over half the 2.95 m width,
      per rail. With Zhai's lighter ballasted-track value (about 5e4 N s/m^2) support-layer
      waves carry the effect of one loose unit tens of metres, against the locality
      of paper Fig. 5
geometry:
  slabs:
    value: 22
    unit: '-'
    source: 'example campaign line-100m: 5 known + 16 estimated + 1 known slabs'
  known_slabs_before:
    value: 5
    unit: '-'
    source: paper Sec. 2.5 (slabs 1-5 known)
  known_slabs_after:
    value: 1
    unit: '-'
    source: paper Sec. 2.5 (slab 16 known)
  rear_wheel_start:
    value: 2.275
    unit: m
    source: rear wheel position at t = 0 (front wheel 20 m ahead); inside the first
      slab so that the simply supported rail end is behind the car
  end_margin:
    value: 1.95
    unit: m
    source: 'example campaign line-100m: the record runs on past the last estimated
      unit'
integration:
  sampling_rate:
    value: 10000.0
    unit: Hz
    source: 'example campaign line-100m: the logger''s rate'
  substeps_per_sample:
    value: 1
    unit: '-'
    source: time step = 1 / (sampling_rate * substeps_per_sample)
  psi:
    value: 0.5
    unit: '-'
    source: Zhai, Int. J. Numer. Meth. Eng. 39 (1996)
  phi:
    value: 0.5
    unit: '-'
    source: Zhai 1996
  max_steps:
    value: 1000000
    unit: '-'
    source: 'a pass needing more time steps is refused before anything is allocated:
      the per-step arrays (wheel positions, profile under the wheels, recorded signals)
      take about 150 B a step and a member, and one pass about 30 s a million steps
      on one core; the paper''s 104 m pass at 250 km/h needs 1.1e4 steps, the short
      test track at 1 km/h 3.9e5'
  min_speed_kmh:
    value: 1.0
    unit: km/h
    source: 'lowest train speed accepted: the free-vibration checks run at 1 km/h
      (a car almost at rest); below it a pass needs millions of steps (see max_steps)'
  max_speed_kmh:
    value: 500.0
    unit: km/h
    source: 'highest train speed accepted: above the paper''s 360 km/h and the 350
      km/h of high-speed service, beyond which the constant-speed car without aerodynamic
      loads is not a model'
irregularity:
  sample_spacing:
    value: 0.05
    unit: m
    source: grid of the generated profile (cubic spline between)
  roughness:
    value: none
    unit: '-'
    source: 'short-wavelength rail roughness added to the truth profile only (cmdea
      simulate and cmdea irregularity; the estimator takes its profile from the measured
      file): none, iso3095 (the limit of ISO 3095:2013, as tabulated in Commission
      Directive (EU) 2015/996, CNOSSOS-EU, Appendix II-G Table G-1 as replaced by
      Commission Delegated Directive (EU) 2021/1226, column ''EN ISO 3095:2013'')
      or cnossos-average (same table, ''average network''; rough enough to lift wheels
      at 300 km/h). Its band runs from the 2 m where the China spectrum ends down
      to roughness_min_wavelength'
  roughness_min_wavelength:
    value: 0.04
    unit: m
    source: 'shortest roughness wavelength: the Hertz contact patch (half-length about
      6 mm) averages shorter ones out (CNOSSOS-EU contact filter for a 50 kN wheel:
      -1 dB at 5 cm, -3.5 dB at 3.15 cm). With roughness the profile is drawn on a
      grid of sample_spacing divided into steps of at most a quarter of this, the
      long wavelengths unchanged'
estimation:
  population_size:
    value: 10
    unit: '-'
    source: paper Table 3
  max_generations:
    value: 100
    unit: '-'
    source: paper Table 3
  crossover_probability:
    value: 0.7
    unit: '-'
    source: paper Table 3
  mutation_probability:
    value: 0.25
    unit: '-'
    source: paper Table 3
  elite_count:
    value: 1
    unit: '-'
    source: 'elitism (paper Sec. 3.3: the best is kept)'
  mutation_scale:
    value: 0.1
    unit: '-'
    source: Gaussian mutation step, fraction of the [0, 1] range (the paper gives
      no operator)
  mutation_shrink:
    value: 0.9
    unit: '-'
    source: mutation step narrowed linearly to 10 % over the generations, for a finer
      late search
  blend_alpha:
    value: 0.5
    unit: '-'
    source: 'BLX-alpha crossover: a child''s gene is drawn from the parents'' interval
      widened by alpha times their distance on each side; 0.5 is the value Eshelman
      and Schaffer (1993, Foundations of Genetic Algorithms 2) recommend (the paper
      gives no operator)'
  stall_generations:
    value: 100
    unit: '-'
    source: stop when the best objective has not improved for this many generations;
      100 = run the paper's full budget ('runs until it converges', at most 100 generations)
  ftol:
    value: 1.0e-09
    unit: '-'
    source: relative improvement that counts for the stall rule
  phase_units:
    value: 4
    unit: '-'
    source: 'paper Sec. 3.3: a phase spans 4 units'
  units_per_phase:
    value: 2
    unit: '-'
    source: 'paper Sec. 3.3: the last 2 are estimated'
  compare_units:
    value: 4
    unit: '-'
    source: 'the objective sums the samples while the front wheel is over the phase''s
      4 units (the paper''s phase; it does not say which samples are compared). 3
      drops the last unit, whose samples carry the 1st preceding effect of the next,
      still unknown unit (taken as 0): on the paper''s case that lowers the median
      E over 5 GA seeds from 2.0e-3 to 3.6e-4, but it fails on adjacent loose units
      (docs/estimators.md, "The paper''s algorithm and its limits")'
  settle_units:
    value: 2
    unit: '-'
    source: 'a phase''s simulation starts this many units before its window (simulated,
      not compared): the state handed over was simulated with the phase''s units at
      0, and the preceding effect of a loose unit reaches two units ahead (paper Sec.
      3.2)'
  initial_prior_beta:
    value: 1.0
    unit: '-'
    source: 'the other seeds of a phase''s initial population are drawn from Beta(1,
      beta): the paper''s ''initial values given in terms of a priori probabilities''
      (abstract) that mortar is mostly healthy; 1 = uniform'
  early_exit:
    value: true
    unit: '-'
    source: 'paper Sec. 3.3: the first seed is [0, 0]; if it is the best, the phase
      ends with it'
  ga_precision:
    value: single
    unit: '-'
    source: 'precision of the sine products in the improved and regular methods''
      GA simulations (single: float32 products, the rest of the time step in double;
      docs/performance.md and docs/history.md): a phase''s window of nine members
      simulated 1.2-1.4x faster, a full pass 1.24-1.29x (the blocks stored column-major;
      interleaved in one process, three runs, min and median, docs/blas_layouts.py;
      1.08x and 1.19x with them row-major); the wheel acceleration 5e-7 to 1.5e-6
      of its maximum away and rough in the degrees at that level, which a GA''s comparisons
      of objectives do not see (the study''s metrics, the paper''s ideal case, within
      the regression tolerances); the refined and robust fits, the lead-in and every
      state handed over stay in double, since finite differences see it (single everywhere:
      the refined E of the bench''s case, no mismatch, noiseless, one realisation,
      rose from 1.8e-7 to 1.1e-3); double: every simulation in double, as before'
  refine_colour_spacing:
    value: 25
    unit: '-'
    source: 'refined method: units this far apart are perturbed in the same simulation
      for the Jacobian; a loose unit''s effect on the signal has fallen below 0.4
      % of its peak 25 units (16 m) after it (measured on the paper''s track)'
  refine_jacobian_step:
    value: 0.0001
    unit: '-'
    source: 'refined method: forward-difference step of a degree for the Jacobian
      (taken backwards within this of d = 1); chosen small against the degrees that
      matter (detection threshold 0.05) and far above the relative round-off of the
      simulated acceleration (1e-16)'
  refine_iterations:
    value: 10
    unit: '-'
    source: 'refined method: Levenberg-Marquardt iterations at most'
  refine_ftol:
    value: 1.0e-06
    unit: '-'
    source: 'refined method: stop when an accepted step lowers the objective by less
      than this share'
  refine_step_tol:
    value: 1.0e-05
    unit: '-'
    source: 'refined method: stop when the largest change of a degree a step proposes
      is below this (chosen: far below the 0.05 detection threshold)'
  refine_initial_damping:
    value: 0.001
    unit: '-'
    source: 'refined method: Levenberg-Marquardt damping at the start, relative to
      each column''s squared norm (Marquardt''s scaling); 1e-3 is the tau Madsen,
      Nielsen and Tingleff, Methods for Non-Linear Least Squares Problems (IMM, DTU,
      2004, Sec. 3.2) suggest when the start (here the improved estimate) is not known
      to be close'
  refine_damping_decrease:
    value: 3.0
    unit: '-'
    source: 'refined method: the damping is divided by this after an accepted step;
      3 is the largest decrease of the gain-ratio rule of Madsen, Nielsen and Tingleff
      (2004, Sec. 3.2)'
  refine_damping_increase:
    value: 4.0
    unit: '-'
    source: 'refined method: the damping is multiplied by this after a rejected step
      (chosen; the same reference doubles it and doubles the factor at every further
      rejection)'
  refine_min_damping:
    value: 1.0e-09
    unit: '-'
    source: 'refined method: the damping is not decreased below this (chosen: a Gauss-Newton
      step in effect)'
  refine_max_rejections:
    value: 3
    unit: '-'
    source: 'refined method: stop after this many rejected steps in a row, the damping
      then 4^3 = 64 times higher (chosen: each rejection costs one batched pass)'
  refine_jacobian_reuse_gain:
    value: 0.75
    unit: '-'
    source: 'refined method: after an accepted step the Jacobian (a batch of refine_colour_spacing
      + 1 passes) is kept for the next step, whose trial then costs one pass, while
      the step''s gain ratio (actual over predicted decrease of the objective) is
      at least this, and evaluated afresh otherwise; 0.75 is the bound above which
      Madsen, Nielsen and Tingleff (2004, Sec. 3.2) call the linear model good; .inf
      evaluates it after every step'
  refine_jacobian_reuse_decrease:
    value: 0.5
    unit: '-'
    source: 'refined method: the Jacobian is kept (see refine_jacobian_reuse_gain)
      only after a step that lowered the objective by less than this share; a step
      that halves it or more is in the fast regime of Gauss-Newton, where a fresh
      Jacobian pays (chosen; measured: kept after every good step, the German-spectrum
      case of seed 3 stalled at E = 1.1e-4 where fresh Jacobians reach 1.6e-5); 0
      evaluates it after every step'
  refine_secant_update:
    value: true
    unit: '-'
    source: 'refined and robust methods: a kept Jacobian gets Broyden''s rank-one
      update after each accepted step, so that it gives the change of the residuals
      the step made (Madsen, Nielsen and Tingleff 2004, Sec. 3.4, the secant version
      of Levenberg-Marquardt); the colouring leaves each unit''s effect beyond its
      band out of its column (about 5e-5 of the column''s energy on the bench''s track),
      enough in the fit''s weak directions for a kept Jacobian''s steps to converge
      only linearly (actual decrease 1.6x the predicted, step after step); false:
      the Jacobian kept unchanged, as before'
  refine_from_static:
    value: false
    unit: '-'
    source: 'refined method and the starts of our own: true simulates every trial
      from the static start, the lead-in with the trial degrees; false (as before)
      from a state 2 units before the first compared sample whose lead-in ran with
      every estimated degree at 0, which a loose slab already moves: on the 6-slab
      test track with all 10 units at 0.9 and no noise the truth''s residual is 1.6
      % of the signal''s RMS that way, 0 from the static start'
  healthy_prior_chi2:
    value: 6.63
    unit: '-'
    source: 'refined method: a unit is held at 0 unless its degree is significant:
      Wald statistic x^2/var(x) (Gauss-Newton covariance from the residual variance)
      above this chi-square bound (1 degree of freedom, 99 %); a held unit is released
      when its score statistic exceeds it'
  healthy_prior_rounds:
    value: 4
    unit: '-'
    source: 'refined method: rounds of the stepwise tests at most, each followed by
      a refit of the free units (chosen: one refit costs up to refine_iterations batched
      passes)'
  healthy_prior_groups:
    value: false
    unit: '-'
    source: 'refined and robust methods: true also tests each run of adjacent units
      that fail the Wald test one by one as a whole (joint Wald statistic against
      the chi-square bound of the run''s size at healthy_prior_chi2''s tail probability)
      and keeps a significant run free; false: unit by unit only, as before (measured
      side by side: docs/estimators.md, issue 36)'
  calibrate:
    unit: '-'
    source: 'robust method: the nuisances fitted on the known healthy track and jointly
      with the degrees, each a factor on the named parameter (speed: on the odometer''s
      speed; offset: metres added to the recording car''s profile positions) with
      its prior range; on the 8-slab CI track all six are identifiable at 1 % noise
      (docs/robust-estimation.md, a)'
    value:
      rail_pad.stiffness:
        lower: 0.6
        upper: 1.5
        source: elastomer pad stiffness changes by tens of per cent with temperature
          and ageing (the field study's +-20 %, widened)
      ca_mortar.stiffness_per_length:
        lower: 0.5
        upper: 1.5
        source: manufacturing and ageing spread of the mortar; a uniform factor over
          the estimated units is a uniform degree, so only the known track fixes it
      vehicle.primary_stiffness_per_axle_box:
        lower: 0.5
        upper: 1.5
        source: suspension spread and ageing (the field study's +-10 %, widened)
      vehicle.car_body_mass:
        lower: 0.7
        upper: 1.5
        source: empty to crush-loaded payload; the pitch inertia scales with it
      speed:
        lower: 0.97
        upper: 1.03
        source: odometer error, +-3 % (the field study's +-0.5 %, widened)
      offset:
        lower: -1.0
        upper: 1.0
        source: registration of the recording car's profile to the odometer, m
  robust_calibration_iterations:
    value: 6
    unit: '-'
    source: 'robust method: damped Gauss-Newton iterations of the nuisances on the
      known track before the joint fit (6 bring every factor to its final precision:
      docs/robust-estimation.md, a)'
  robust_iterations:
    value: 12
    unit: '-'
    source: 'robust method: Levenberg-Marquardt iterations at most of each joint fit
      of nuisances and degrees (6-12 needed on the CI track: docs/robust-estimation.md,
      b)'
  robust_guard_units:
    value: 4
    unit: '-'
    source: 'robust method: the known-track samples end this many units before estimated
      unit 1; a fully loose unit changes the signal by 0.2 x RMS one unit ahead and
      by 1.4e-2 x RMS up to 6-7 m ahead (docs/robust-estimation.md)'
  robust_settle_m:
    value: 15.0
    unit: m
    source: 'robust method: for a record of a train already running, the model''s
      train starts this far before the pass (on healthy lead-in slabs; the rear wheels
      on the recorded profile mirrored about its start) and these samples are simulated
      but not compared; as far as the record reaches back if less, 0 for a record
      that begins at the pass (a simulated static start). The static start differs
      from a running train by 0.57 x the signal RMS at the start, 7.6e-3 x after 10
      m, 2.0e-3 x after 15 m, 7e-4 x after 20 m (docs/measure_moving_start.py, 300
      km/h); the known track before the estimated units is only 7.6 m of the front
      wheel''s travel, too little to settle on'
  robust_ar_order:
    value: 4
    unit: '-'
    source: 'robust method: order of the AR residual model fitted to the known-track
      residuals; AR(4) restores 98 % coverage under an unmodelled vehicle mismatch
      (docs/robust-estimation.md, c)'
  robust_flag_z:
    value: 2.326
    unit: '-'
    source: 'robust method: a unit is flagged when d - z se > 0; 2.326 is the one-sided
      99 % normal quantile, so at most 1 % of healthy units left free are flagged
      by chance (the target is <= 1 per 100; the two-sided 95 % rule flags 2.5 % by
      construction)'
  robust_flag_min_degree:
    value: 0.05
    unit: '-'
    source: 'robust method: a unit is flagged only if its degree also exceeds this
      (the workflow''s detection_threshold): with little noise the intervals are so
      narrow that a degree of a few thousandths left by model error would be significant,
      yet not worth acting on'
  comparison_band_hz:
    value: null
    unit: Hz
    source: 'every estimator: the misfit (and the robust method''s AR residual model)
      is taken through a zero-phase 4th-order Butterworth filter of this band, [low,
      high] (low 0: a low-pass), so that content the model cannot know (rail roughness)
      does not enter it; null: the whole record. docs/profile-information.md: on the
      paper''s track at 300 km/h a unit''s signature lies below 200 Hz (0-200 Hz keeps
      its information: posterior SD of d up by under 1.5 %), ISO 3095 roughness is
      270-440 m/s^2 RSS above it; 0-100 Hz costs 3-5 % of SD and divides the SD the
      roughness below 0.6 m leaves by 1.5-6. null until the profile is estimated (issue
      35), since a band alone leaves the profile error in'
  profile_knot_spacing_m:
    value: 0.5
    unit: m
    source: 'robust method with --profile-error-mm: the knot spacing of the cubic
      B-spline correction of the given profile. A car reports wavelengths down to
      1.5-3 m (EN 13848 D1: 3-25 m); knots every 0.5 m resolve 1.5 m (three spacings
      per wavelength). docs/profile-information.md (section 2): with this basis and
      a healthy reference pass sharing the correction the median posterior SD of d
      is 0.075 against 0.069 with the exact profile (paper''s units, 300 km/h, 1 %
      white noise)'
  robust_start_improved:
    value: true
    unit: '-'
    source: 'robust method: the degrees start from the improved (phased GA) estimate,
      as in the refined method; from d = 0 on the paper''s track (a unit at d = 1)
      every Levenberg-Marquardt step was rejected (objective 3.07e3 unchanged after
      3 steps); false: start from d = 0 (enough on the short test track)'
variability:
  seed: 12002
  rail_pad.stiffness:
    cov: 0.1
    correlation_length_m: 0.65
  ca_mortar.stiffness_per_length:
    cov: 0.05
    correlation_length_m: 3.25

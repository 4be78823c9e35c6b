# A line inspected in segments (snakemake --cores 2 line): each inspection's campaign files
# read by cmdea import (the record in the model's layout, the profile registered to it), the
# line split into overlapping segments of the model's size (cmdea line split, a checkpoint),
# each segment estimated by its own job (cmdea estimate --method robust), the segments'
# estimates stitched into one table along the chainage (cmdea line stitch), the map of each
# inspection (cmdea line map, over the truth where the campaign has one), the two
# inspections compared (cmdea line compare) and a summary table. Loaded after
# config/config.yaml as the defaults of its `line:` section (workflow/rules/config.smk); a
# --configfile lays a campaign of its own over it (config/line-ci.yaml), e.g.
#   snakemake --cores 2 line --configfile config/line-ci.yaml
# and the whole is checked against workflow/schemas/config.schema.yaml.
#
# Every file lies below <results>/line/ (results/line here).

line:
  # An example campaign: the workflow makes its files from this recipe
  # (examples/line/make_campaign.py: 1 km, two inspections, a truth.csv each) into
  # <results>/line/campaign/. null: every inspection names its own files below.
  recipe: examples/line/line-1km.yaml
  # The inspections, oldest first. With a recipe: null takes the recipe's. A campaign of
  # your own: a list of
  #   - name: 2027-03                   # a directory name
  #     acceleration: data/2027-03/acceleration.csv.gz   # time_s, one column per axle box
  #     positions: data/2027-03/positions.csv            # time_s, chainage_m
  #     profile: data/2027-03/profile.csv                # chainage_m, level_mm
  #     layout: data/2027-03/layout.csv                  # slab, start_chainage_m (optional)
  #     truth: null                      # chainage_from_m, chainage_to_m, degree (optional)
  #     acceleration_unit: null          # m/s2 or g where the header does not say
  #     axle: null                       # the column estimated (default: the first)
  #     first_slab_chainage_m: null      # without a layout: where the first slab starts
  # (a list given by a --configfile replaces this one whole).
  inspections: null
  # The two inspections cmdea line compare sets side by side (null: the first and the last).
  compare: null
  # The estimator's model (null: the workflow's model_config); its geometry is set per
  # segment by cmdea line split (known_slabs_before + segment_slabs + known_slabs_after).
  model_config: null
  method: robust
  # The recording car's stated RMS error of its profile, mm: the robust method then fits a
  # correction of the profile jointly with the degrees (cmdea estimate --profile-error-mm);
  # null takes the profile as exact.
  profile_error_mm: null
  # estimated slabs per segment, and how many consecutive segments share
  segment_slabs: 10
  overlap_slabs: 2
  # cmdea import's registration of the profile: m of record it correlates (healthy track
  # assumed); false: the profile taken as registered (--no-register)
  register: true
  register_window_m: 60
  # Resources of one segment's estimate (robust on known 5 + 10 + known 1 = 16 slabs,
  # the paper's track: its improved start and joint fit).
  estimate_resources: {mem_mb: 2000, runtime: 60}

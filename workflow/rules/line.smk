# A line inspected in segments (snakemake --cores 2 line): per inspection its campaign files
# (made from an example recipe, or the user's own), cmdea import (the record in the model's
# layout, the profile registered), cmdea line split (a checkpoint: how many segments there
# are is known once it ran), one cmdea estimate job per segment, independent of each other,
# cmdea line stitch (one table along the chainage), cmdea line map; then cmdea line compare
# of two inspections and a summary table. Every file lies below results/line/ (the config's
# results directory); docs/line.md walks through it.


rule line:
    """The line's map of every inspection (table and figure), the comparison of two of them
    and the summary table."""
    localrule: True
    input:
        line_targets(),


rule line_campaign:
    """An inspection of an example campaign: its files made from the recipe by the truth
    model, cmdea measure and cmdea export (examples/line/make_campaign.py); the inspections
    are independent jobs."""
    input:
        recipe=LINE_RECIPE or [],
        script=LINE_SCRIPT,
        defaults=DEFAULT_MODEL,
    output:
        [f"{LINE_CAMPAIGN_DIR}/{{inspection}}/{file}"
         for file in (*LINE_CAMPAIGN_FILES.values(), LINE_TRUTH_FILE)],
    log:
        f"{LINE_DIR}/logs/campaign/{{inspection}}.log",
    benchmark:
        f"{LINE_DIR}/benchmarks/campaign/{{inspection}}.tsv"
    threads: 1
    resources:
        # 100 m (22 slabs): 4 s a pass, 0.3 GB; 1 km (160 slabs): 1034-1193 s wall on 2
        # loaded cores (about 800 s of CPU), 2.2 GB
        mem_mb=8000,
        runtime=120,
    params:
        # the campaign's directory: <campaign>/<inspection>/<file>
        output=lambda w, output: str(Path(output[0]).parent.parent),
    shell:
        "python {input.script} {input.recipe} -o {params.output}"
        " --inspection {wildcards.inspection} > {log} 2>&1"


rule line_import:
    """An inspection's campaign files as a record in the model's layout (cmdea import: the
    files checked, resampled to the model's rate, the profile registered to the record)."""
    input:
        unpack(_line_import_inputs),
    output:
        line_file("records", "{inspection}"),
    log:
        f"{LINE_DIR}/logs/import/{{inspection}}.log",
    benchmark:
        f"{LINE_DIR}/benchmarks/import/{{inspection}}.tsv"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        options=_line_import_options,
    shell:
        "cmdea import --acceleration {input.acceleration} --positions {input.positions}"
        " --profile {input.profile} --config {input.model} {params.options}"
        " -o {output} > {log} 2>&1"


checkpoint line_split:
    """The line's overlapping segments of the model's size: a record and a model file each
    (cmdea line split)."""
    input:
        record=line_file("records", "{inspection}"),
        model=LINE_MODEL,
        defaults=DEFAULT_MODEL,
    output:
        directory(f"{LINE_DIR}/segments/{{inspection}}"),
    log:
        f"{LINE_DIR}/logs/split/{{inspection}}.log",
    benchmark:
        f"{LINE_DIR}/benchmarks/split/{{inspection}}.tsv"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=20,
    params:
        segment=LINE["segment_slabs"],
        overlap=LINE["overlap_slabs"],
    shell:
        "cmdea line split {input.record} --config {input.model}"
        " --segment-slabs {params.segment} --overlap-slabs {params.overlap}"
        " -o {output} > {log} 2>&1"


rule line_estimate:
    """One segment estimated by cmdea estimate with the segment's own model file; the
    segments of a line are independent jobs."""
    input:
        record=f"{LINE_DIR}/segments/{{inspection}}/segment-{{segment}}.h5",
        model=f"{LINE_DIR}/segments/{{inspection}}/segment-{{segment}}.yaml",
        defaults=DEFAULT_MODEL,
    output:
        f"{LINE_DIR}/estimates/{{inspection}}/segment-{{segment}}.h5",
    log:
        f"{LINE_DIR}/logs/estimate/{{inspection}}/segment-{{segment}}.log",
    benchmark:
        f"{LINE_DIR}/benchmarks/estimate/{{inspection}}/segment-{{segment}}.tsv"
    threads: 1
    resources:
        mem_mb=LINE["estimate_resources"]["mem_mb"],
        runtime=LINE["estimate_resources"]["runtime"],
    params:
        method=LINE["method"],
        threshold=config["detection_threshold"],
        seed=config["ga"]["first_seed"],
        profile=line_profile_option(),
    shell:
        "cmdea estimate {input.record} --config {input.model} --method {params.method}"
        " --seed {params.seed} {params.profile} --threshold {params.threshold} --quiet"
        " -o {output}"
        " > {log} 2>&1"


rule line_stitch:
    """The segments' estimates as one table of the line's units along the chainage (CSV and
    HDF5), an overlap's unit from the estimate with the narrower interval."""
    input:
        segments=f"{LINE_DIR}/segments/{{inspection}}",
        estimates=_line_segment_estimates,
    output:
        h5=line_file("maps", "{inspection}"),
        csv=line_file("maps", "{inspection}", "csv"),
    log:
        f"{LINE_DIR}/logs/stitch/{{inspection}}.log",
    benchmark:
        f"{LINE_DIR}/benchmarks/stitch/{{inspection}}.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    shell:
        "cmdea line stitch {input.segments}/segments.csv {input.estimates}"
        " -o {output.h5} --csv {output.csv} > {log} 2>&1"


rule line_map:
    """An inspection's degrees along the chainage with their intervals and flags, over the
    truth where the campaign has one."""
    input:
        unpack(_line_map_inputs),
    output:
        f"{LINE_DIR}/figures/{{inspection}}_map.png",
    log:
        f"{LINE_DIR}/logs/map/{{inspection}}.log",
    benchmark:
        f"{LINE_DIR}/benchmarks/map/{{inspection}}.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        truth=lambda w, input: f"--truth {input.truth}" if "truth" in input.keys() else "",
    shell:
        "cmdea line map {input.map} {params.truth} -o {output} > {log} 2>&1"


rule line_compare:
    """Two inspections of the line side by side: both degrees, the change, the units whose
    intervals do not overlap."""
    input:
        before=line_file("maps", LINE_COMPARE[0]),
        after=line_file("maps", LINE_COMPARE[1]),
    output:
        LINE_COMPARE_FIGURE,
    log:
        f"{LINE_DIR}/logs/compare.log",
    benchmark:
        f"{LINE_DIR}/benchmarks/compare.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    shell:
        "cmdea line compare {input.before} {input.after} -o {output} > {log} 2>&1"


rule line_summary:
    """Per inspection: units, flagged units and, against the truth where there is one, E,
    false alarms, misses of d >= 0.2 and the coverage of the 95 % intervals."""
    input:
        unpack(_line_summary_inputs),
    output:
        csv=report(LINE_SUMMARY["csv"], category="Line", labels={"table": "line summary"}),
        md=LINE_SUMMARY["md"],
    log:
        f"{LINE_DIR}/logs/summary.log",
    params:
        maps=line_summary_arguments(),
        threshold=config["detection_threshold"],
        method=LINE["method"],
    shell:
        "python {input.script} {params.maps} --threshold {params.threshold}"
        " --method {params.method} --csv {output.csv} --md {output.md} > {log} 2>&1"

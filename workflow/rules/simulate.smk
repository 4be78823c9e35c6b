# The "measured" signals: a rail profile per spectrum and seed, the simulated pass of the
# vehicle over the partly disengaged track per scenario, and the measurement noise.


rule compile_kernel:
    """The time-step loop compiled into numba's cache in one precision, before anything needs
    it: the double-precision loop (records, fits) and the single-precision one (the GA
    methods) compile side by side on a cold cache, first (priority), instead of the first
    jobs of each waiting in turn for its compile; with a warm cache it only loads."""
    input:
        model=MODEL_CONFIG,
        defaults=DEFAULT_MODEL,
    output:
        f"{RESULTS}/kernels/{{precision}}.json",
    log:
        f"{RESULTS}/logs/kernels/{{precision}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/kernels/{{precision}}.tsv"
    wildcard_constraints:
        precision="double|single",
    priority: 100
    threads: 1
    resources:
        mem_mb=RESOURCES["compile_kernel"]["mem_mb"],
        runtime=RESOURCES["compile_kernel"]["runtime"],
    shell:
        "cmdea compile --config {input.model} --precision {wildcards.precision}"
        " -o {output} > {log} 2>&1"


rule irregularity:
    """A random vertical rail profile of one spectrum (paper Sec. 2.4), shared by every
    scenario with that spectrum."""
    input:
        model=MODEL_CONFIG,
        defaults=DEFAULT_MODEL,
    output:
        f"{RESULTS}/irregularity/{{spectrum}}_seed{{seed}}.h5",
    log:
        f"{RESULTS}/logs/irregularity/{{spectrum}}_seed{{seed}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/irregularity/{{spectrum}}_seed{{seed}}.tsv"
    threads: 1
    resources:
        mem_mb=RESOURCES["irregularity"]["mem_mb"],
        runtime=RESOURCES["irregularity"]["runtime"],
    shell:
        "cmdea irregularity --config {input.model} --spectrum {wildcards.spectrum}"
        " --seed {wildcards.seed} -o {output} > {log} 2>&1"


rule simulate:
    """The front-wheel acceleration of a pass at the scenario's speed over the disengaged
    track (paper Sec. 2.6, Fig. 4): the 'measured' signal."""
    input:
        model=MODEL_CONFIG,
        defaults=DEFAULT_MODEL,
        irregularity=lambda w: irregularity_file(w.scenario),
    output:
        f"{RESULTS}/simulate/{{scenario}}.h5",
    log:
        f"{RESULTS}/logs/simulate/{{scenario}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/simulate/{{scenario}}.tsv"
    threads: 1
    resources:
        mem_mb=RESOURCES["simulate"]["mem_mb"],
        runtime=RESOURCES["simulate"]["runtime"],
    params:
        speed=scenario_value("speed_kmh"),
        damage=lambda w: damage_spec(w.scenario),
    shell:
        "cmdea simulate --config {input.model} --speed {params.speed}"
        " --irregularity {input.irregularity} --damage '{params.damage}'"
        " -o {output} > {log} 2>&1"


rule noise:
    """Gaussian measurement noise at the scenario's level of the clean signal's RMS
    (paper Sec. 5.3)."""
    input:
        f"{RESULTS}/simulate/{{scenario}}.h5",
    output:
        f"{RESULTS}/noise/{{scenario}}.h5",
    log:
        f"{RESULTS}/logs/noise/{{scenario}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/noise/{{scenario}}.tsv"
    threads: 1
    resources:
        mem_mb=RESOURCES["noise"]["mem_mb"],
        runtime=RESOURCES["noise"]["runtime"],
    params:
        level=scenario_value("noise_level"),
        seed=config["noise_seed"],
    shell:
        "cmdea noise {input} --level {params.level} --seed {params.seed}"
        " -o {output} > {log} 2>&1"


rule effect_index:
    """Effect index of one unit with d = 1 on the wheel acceleration over its five preceding
    units (paper Eq. 12, Fig. 5), at the scenario's speed and spectrum."""
    input:
        model=MODEL_CONFIG,
        defaults=DEFAULT_MODEL,
    output:
        f"{RESULTS}/effect/{{scenario}}.h5",
    log:
        f"{RESULTS}/logs/effect_index/{{scenario}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/effect_index/{{scenario}}.tsv"
    threads: 1
    resources:
        mem_mb=RESOURCES["effect_index"]["mem_mb"],
        runtime=RESOURCES["effect_index"]["runtime"],
    params:
        speed=scenario_value("speed_kmh"),
        spectrum=scenario_value("spectrum"),
        seed=config["irregularity_seed"],
    shell:
        "cmdea effect-index --config {input.model} --speed {params.speed}"
        " --spectrum {params.spectrum} --seed {params.seed} -o {output} > {log} 2>&1"

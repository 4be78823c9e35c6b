# The line's names: its campaign (an example recipe's or a user's files), its inspections, the
# file names and the input functions of its rules (workflow/rules/line.smk), from the
# validated config.

LINE = config["line"]
LINE_DIR = f"{RESULTS}/line"
LINE_MODEL = LINE.get("model_config") or MODEL_CONFIG
LINE_RECIPE = LINE["recipe"]
# the files cmdea import reads, and the answer key of an example campaign
LINE_CAMPAIGN_FILES = {"acceleration": "acceleration.csv.gz", "positions": "positions.csv",
                       "profile": "profile.csv", "layout": "layout.csv"}
LINE_TRUTH_FILE = "truth.csv"
LINE_CAMPAIGN_DIR = f"{LINE_DIR}/campaign"
LINE_SCRIPT = "examples/line/make_campaign.py"


def _recipe_inspections(path: str) -> list[str]:
    """The inspection names of an example campaign's recipe."""
    try:
        with open(path) as fh:
            recipe = yaml.safe_load(fh)
        names = [str(entry["name"]) for entry in recipe["inspections"]]
    except OSError as exc:
        raise WorkflowError(f"line.recipe: cannot read {path}: {exc.strerror}")
    except (yaml.YAMLError, KeyError, TypeError) as exc:
        raise WorkflowError(f"line.recipe: {path} names no inspections "
                            f"(examples/line/make_campaign.py reads it): {exc}")
    return names


def _line_inspections() -> dict[str, dict]:
    """{name: the files of cmdea import and the truth (or None)}, oldest first; a
    WorkflowError names the entry that is missing or wrong."""
    made = _recipe_inspections(LINE_RECIPE) if LINE_RECIPE else []
    entries = LINE["inspections"]
    if entries is None:
        if not LINE_RECIPE:
            raise WorkflowError("line.inspections: null needs line.recipe (an example "
                                "campaign), or name each inspection's files")
        entries = [{"name": name} for name in made]
    out = {}
    for i, entry in enumerate(entries):
        name = entry["name"]
        if name in out:
            raise WorkflowError(f"line.inspections[{i}].name: {name!r} is named twice")
        files = {key: entry.get(key) for key in (*LINE_CAMPAIGN_FILES, "truth")}
        if all(files[k] is None for k in ("acceleration", "positions", "profile")):
            if name not in made:
                raise WorkflowError(
                    f"line.inspections[{i}].acceleration: missing ({name!r} is not an "
                    f"inspection of line.recipe {LINE_RECIPE or '(null)'}: name its files)")
            files = {key: f"{LINE_CAMPAIGN_DIR}/{name}/{file}"
                     for key, file in LINE_CAMPAIGN_FILES.items()}
            files["truth"] = f"{LINE_CAMPAIGN_DIR}/{name}/{LINE_TRUTH_FILE}"
        else:
            for key in ("acceleration", "positions", "profile"):
                if files[key] is None:
                    raise WorkflowError(f"line.inspections[{i}].{key}: missing")
        options = {key: entry.get(key) for key in
                   ("acceleration_unit", "axle", "first_slab_chainage_m")}
        out[name] = {**files, "options": options}
    return out


LINE_INSPECTIONS = _line_inspections()
LINE_COMPARE = LINE.get("compare") or [list(LINE_INSPECTIONS)[0], list(LINE_INSPECTIONS)[-1]]


def _check_line() -> None:
    """Cross-references of the line section; a WorkflowError names the key."""
    for name in LINE_COMPARE:
        if name not in LINE_INSPECTIONS:
            raise WorkflowError(f"line.compare: {name!r} is not an inspection "
                                f"(inspections: {', '.join(LINE_INSPECTIONS)})")
    if LINE["overlap_slabs"] >= LINE["segment_slabs"]:
        raise WorkflowError(f"line.overlap_slabs: {LINE['overlap_slabs']} must be below "
                            f"line.segment_slabs ({LINE['segment_slabs']})")
    if LINE_RECIPE and not Path(LINE_RECIPE).is_file():
        raise WorkflowError(f"line.recipe: {LINE_RECIPE} does not exist")
    if LINE.get("profile_error_mm") and LINE["method"] != "robust":
        raise WorkflowError(f"line.profile_error_mm: {LINE['profile_error_mm']} needs "
                            f"line.method robust (not {LINE['method']})")
    if not Path(LINE_MODEL).is_file():
        raise WorkflowError(f"line.model_config: {LINE_MODEL} does not exist")


_check_line()


wildcard_constraints:
    inspection=_alternatives(LINE_INSPECTIONS),
    segment=r"\d+",


def line_profile_option() -> str:
    """cmdea estimate's --profile-error-mm: the recording car's stated accuracy, which the
    robust method fits a correction of the profile for; nothing where the profile is taken
    as exact (null or 0)."""
    error = LINE.get("profile_error_mm")
    return f"--profile-error-mm {error}" if error else ""


# ---------------------------------------------------------------------------------- file names
def line_file(kind: str, name: str, ext: str = "h5") -> str:
    return f"{LINE_DIR}/{kind}/{name}.{ext}"


LINE_COMPARE_FIGURE = f"{LINE_DIR}/figures/compare_{LINE_COMPARE[0]}_{LINE_COMPARE[1]}.png"
LINE_SUMMARY = {"csv": f"{LINE_DIR}/summary.csv", "md": f"{LINE_DIR}/summary.md"}


def line_targets() -> list[str]:
    # a single inspection has nothing to be compared with
    compare = [LINE_COMPARE_FIGURE] if len(LINE_INSPECTIONS) > 1 else []
    return [*(line_file("maps", n, "csv") for n in LINE_INSPECTIONS),
            *(f"{LINE_DIR}/figures/{n}_map.png" for n in LINE_INSPECTIONS),
            *compare, *LINE_SUMMARY.values()]


# ---------------------------------------------------------------------- input functions
def _line_import_inputs(wildcards) -> dict:
    files = LINE_INSPECTIONS[wildcards.inspection]
    out = {key: files[key] for key in LINE_CAMPAIGN_FILES if files[key] is not None}
    return {**out, "model": LINE_MODEL, "defaults": DEFAULT_MODEL}


def _line_import_options(wildcards, input) -> str:
    """cmdea import's options of an inspection: its layout, the unit and the axle where the
    config names them, the registration."""
    entry = LINE_INSPECTIONS[wildcards.inspection]
    parts = [f"--layout {shlex.quote(input.layout)}"] if "layout" in input.keys() else []
    for key, value in entry["options"].items():
        if value is not None:
            parts.append(f"--{key.replace('_', '-')} {shlex.quote(str(value))}")
    parts.append(f"--register-window-m {LINE['register_window_m']}" if LINE["register"]
                 else "--no-register")
    return " ".join(parts)


def line_segments(inspection: str) -> list[str]:
    """The segment numbers cmdea line split wrote for an inspection (after the checkpoint)."""
    directory = checkpoints.line_split.get(inspection=inspection).output[0]
    found = glob_wildcards(f"{directory}/segment-{{segment,\\d+}}.h5").segment
    return sorted(found, key=int)


def _line_segment_estimates(wildcards) -> list[str]:
    """Every segment's estimate of an inspection, in the line's order."""
    return [f"{LINE_DIR}/estimates/{wildcards.inspection}/segment-{s}.h5"
            for s in line_segments(wildcards.inspection)]


def _line_map_inputs(wildcards) -> dict:
    out = {"map": line_file("maps", wildcards.inspection)}
    truth = LINE_INSPECTIONS[wildcards.inspection]["truth"]
    if truth is not None:
        out["truth"] = truth
    return out


def _line_summary_inputs(wildcards) -> dict:
    return {"maps": [line_file("maps", n, "csv") for n in LINE_INSPECTIONS],
            "truths": [LINE_INSPECTIONS[n]["truth"] for n in LINE_INSPECTIONS
                       if LINE_INSPECTIONS[n]["truth"] is not None],
            **script_inputs("line_summary.py")}


def line_summary_arguments() -> str:
    """--map NAME=CSV [--truth NAME=CSV] per inspection, in the inspections' order."""
    parts = []
    for name, files in LINE_INSPECTIONS.items():
        parts.append(f"--map {shlex.quote(name)}={shlex.quote(line_file('maps', name, 'csv'))}")
        if files["truth"] is not None:
            parts.append(f"--truth {shlex.quote(name)}={shlex.quote(files['truth'])}")
    return " ".join(parts)

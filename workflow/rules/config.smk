# The configuration: config/config.yaml, every --configfile laid over it, the entries given
# with --config over those, and the result checked against the schema before any job runs.
#
# Snakemake merges the layers (mappings key by key, lists and values replaced), with one
# exception made here: `scenarios` is the study's grid, so a --configfile that gives it gives
# the whole grid (config/ci.yaml has four scenarios of its own, not the paper's eight plus its
# four); --config entries still merge into the grid, scenario by scenario.

import copy
from collections.abc import Mapping

import yaml
from snakemake.common.configfile import load_configfile
from snakemake.utils import update_config


configfile: "config/config.yaml"
# The field study's defaults (its `field:` section), layered the same way.
configfile: "config/field.yaml"
# The line's defaults (its `line:` section: the 1 km example campaign), layered the same way.
configfile: "config/line.yaml"


# Keys whose value a --configfile replaces instead of merging into.
REPLACED_BY_A_LAYER = ("scenarios",)


def _replace_whole(config: dict) -> None:
    """Give each key of REPLACED_BY_A_LAYER the value of the last --configfile that has it,
    with the --config entries merged in."""
    for key in REPLACED_BY_A_LAYER:
        value = None
        for path in workflow.overwrite_configfiles:
            layer = load_configfile(path)
            if key in layer:
                value = copy.deepcopy(layer[key])
        if value is None:
            continue
        given = workflow.config_settings.config.get(key)
        if isinstance(value, dict) and isinstance(given, Mapping):
            update_config(value, given)
        elif given is not None:
            value = given
        config[key] = value


_replace_whole(config)


def _numbers_from_text(instance, schema: dict, defs: dict):
    """Nested values given with --config (e.g. 'scenarios={noise5: {noise_level: 0.06}}')
    reach the workflow as text: read those as numbers (or null) where the schema wants one."""
    if "$ref" in schema:
        schema = defs[schema["$ref"].rsplit("/", 1)[-1]]
    if isinstance(instance, dict):
        properties = schema.get("properties", {})
        extra = schema.get("additionalProperties")
        for key, value in instance.items():
            sub = properties.get(key, extra if isinstance(extra, dict) else None)
            if sub is not None:
                instance[key] = _numbers_from_text(value, sub, defs)
        return instance
    if isinstance(instance, list) and isinstance(schema.get("items"), dict):
        return [_numbers_from_text(v, schema["items"], defs) for v in instance]
    if not isinstance(instance, str):
        return instance
    types = schema.get("type", [])
    types = [types] if isinstance(types, str) else types
    if "null" in types and instance in ("null", "~"):
        return None
    parsers = ([int] if "integer" in types or "number" in types else []) + (
        [float] if "number" in types else []
    )
    for parse in parsers:
        try:
            return parse(instance)
        except ValueError:
            pass
    return instance


with open(workflow.source_path("../schemas/config.schema.yaml")) as _fh:
    _schema = yaml.safe_load(_fh)
_numbers_from_text(config, _schema, _schema.get("$defs", {}))

validate(config, "../schemas/config.schema.yaml")

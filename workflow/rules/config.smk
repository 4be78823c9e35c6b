# The configuration: config/config.yaml unless a --configfile replaces it, the entries given
# with --config merged in, then checked against the schema before any job runs.

import yaml

if not workflow.overwrite_configfiles:

    configfile: "config/config.yaml"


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

"""A small TOML writer for the scenario files this project generates (tables, numbers, strings, lists)."""

from __future__ import annotations

import json


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def to_toml(data: dict, _prefix: str = "") -> str:
    scalars = [f"{k} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    lines = list(scalars)
    for k, v in data.items():
        if isinstance(v, dict):
            name = f"{_prefix}.{_key(k)}" if _prefix else _key(k)
            body = to_toml(v, name)
            has_scalars = any(not isinstance(x, dict) for x in v.values())
            lines.append("")
            if has_scalars or not v:
                lines.append(f"[{name}]")
            lines.append(body)
    return "\n".join(lines).strip("\n") + "\n"


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else json.dumps(k)

"""What the typed config costs at CLI start-up, and pydantic's share of it.

``ours``: importing the spec layer (pydantic dataclasses, the plugin registry and
its hdl section) and validating ``configs/fuzzy_smc.yaml``. ``pydantic``: pydantic
alone on this schema, rebuilt with ``create_model`` (one model per schema class,
same fields and defaults, ``extra="forbid"``, frozen, discriminated unions on
``type``), split into import, model building and validation; this is what the
layers issue's 150 ms budget was measured with. Each side runs in fresh
processes (imports included), alternated, median of ``--repeat`` runs. Prints JSON.

    python benchmarks/schema_startup.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

OURS = r"""
import time
t0 = time.perf_counter()
from pumactl.spec import schema, scenario, loading
from pumactl.spec.yamlio import read_yaml
from pathlib import Path
data = read_yaml(Path("configs/fuzzy_smc.yaml"))
loading.from_dict(data, "x")
print(time.perf_counter() - t0)
"""

PYDANTIC = r"""
import time
t0 = time.perf_counter()
import dataclasses, typing, types
from typing import Annotated, Literal, Union, get_args, get_origin
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, create_model
t_import = time.perf_counter()
from pumactl.spec import scenario, schema
from pumactl.spec.yamlio import read_yaml
from pathlib import Path
t_ours = time.perf_counter()   # the dataclasses are the source of the translation: not counted

def broadcast(v):
    return (v, v, v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v

cache = {}
def translate(tp):
    if dataclasses.is_dataclass(tp):
        return model_of(tp)
    if tp == schema.Joint3:
        return Annotated[tuple[float, float, float], BeforeValidator(broadcast)]
    if tp == schema.JointFlags:
        return Annotated[tuple[bool, bool, bool], BeforeValidator(broadcast)]
    origin = get_origin(tp)
    if origin in (Union, types.UnionType):
        args = get_args(tp)
        models = [a for a in args if dataclasses.is_dataclass(a)]
        if len(models) > 1:
            return Annotated[Union[tuple(model_of(m) for m in models)],
                             Field(discriminator="type")]
        return Union[tuple(translate(a) for a in args)]
    if origin is list:
        return list[translate(get_args(tp)[0])]
    if origin is dict:
        return dict[str, translate(get_args(tp)[1])]
    return tp

def model_of(cls):
    if cls in cache:
        return cache[cls]
    hints = typing.get_type_hints(cls)
    fields = {}
    for f in dataclasses.fields(cls):
        if f.name == "extensions":
            continue
        default = (f.default if f.default is not dataclasses.MISSING
                   else Field(default_factory=f.default_factory))
        if dataclasses.is_dataclass(f.default):
            default = Field(default_factory=lambda d=f.default: model_of(type(d))())
        fields[f.name.rstrip("_")] = (translate(hints[f.name]), default)
    cache[cls] = create_model(cls.__name__, __config__=ConfigDict(extra="forbid", frozen=True),
                              **fields)
    return cache[cls]

Scenario = model_of(scenario.Scenario)
t_models = time.perf_counter()
data = read_yaml(Path("configs/fuzzy_smc.yaml"))
Scenario.model_validate(data)
t_end = time.perf_counter()
print(t_end - t0 - (t_ours - t_import), t_import - t0, t_models - t_ours, t_end - t_models)
"""


def run(code: str) -> list[float]:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    return [float(x) for x in out.stdout.split()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    ours, pyd = [], []
    for _ in range(args.repeat):  # alternate, so that drift hits both alike
        ours.append(run(OURS)[0])
        pyd.append(run(PYDANTIC))
    med = statistics.median
    print(json.dumps({
        "repeat": args.repeat,
        "ours_ms": {"median": 1e3 * med(ours), "min": 1e3 * min(ours), "max": 1e3 * max(ours)},
        "pydantic_ms": {"median": 1e3 * med(p[0] for p in pyd),
                        "min": 1e3 * min(p[0] for p in pyd),
                        "max": 1e3 * max(p[0] for p in pyd),
                        "import_median": 1e3 * med(p[1] for p in pyd),
                        "build_models_median": 1e3 * med(p[2] for p in pyd),
                        "validate_median": 1e3 * med(p[3] for p in pyd)},
    }, indent=1))


if __name__ == "__main__":
    main()

"""Studies: the ablation and robustness pipelines (`pipelines/*/params.yaml`, `study:`).

A study's parameter file `extends` the main `params.yaml`, so it shares the main pipeline's
dataset, recipe and code, and names what it changes:

- a training study (`kind: latent` or `components`) lists `runs`: each trains one row with
  some settings changed (`set`, dotted keys such as `model.latent_rank`) and is named by its
  key (`r16`), which names its model folder, metrics file and MLflow run;
- the robustness study (`kind: robustness`) lists the main pipeline's trained `variants` to
  evaluate under the `robustness:` grid;
- the resolution study (`kind: deploy`) lists `resolutions`: name -> that resolution's own
  parameter file (its `extract.downscale` and folders), every stage run with that file.

`kind: table1` (the default, no `study:` section) is the main pipeline.
"""

from __future__ import annotations

import copy
import re
from dataclasses import dataclass, field
from typing import Any, Literal

from steerfuse.errors import SteerfuseError

StudyKind = Literal["table1", "latent", "components", "robustness", "closedloop", "deploy"]
STUDY_NAMES = {
    "table1": "table1",
    "latent": "ablation-latent",
    "components": "ablation-components",
    "robustness": "robustness",
    "closedloop": "closed-loop",
    "deploy": "deploy",
}
_RUN_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
# what a run may change: how the network is built and trained, nothing about the data
SETTABLE_SECTIONS = ("model", "train")


@dataclass(frozen=True)
class StudyRun:
    """One trained configuration: `variant` with `set` applied on top of the file."""

    variant: str
    label: str = ""
    set: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for key in self.set:
            section = key.split(".", 1)[0]
            if "." not in key or section not in SETTABLE_SECTIONS:
                raise ValueError(
                    f"set: {key!r} must be a dotted key in {' or '.join(SETTABLE_SECTIONS)} "
                    "(e.g. model.latent_rank)"
                )


@dataclass(frozen=True)
class StudyParams:
    kind: StudyKind = "table1"
    title: str = ""
    runs: dict[str, StudyRun] = field(default_factory=dict)
    variants: tuple[str, ...] = ()
    # kind deploy: resolution name -> its parameter file (relative to the repository root)
    resolutions: dict[str, str] = field(default_factory=dict)
    # training studies: the run each other run's test RMSE is compared with (paired bootstrap)
    reference: str | None = None

    def __post_init__(self) -> None:
        if self.reference is not None and self.reference not in self.runs:
            known = ", ".join(self.runs) or "none"
            raise ValueError(f"reference {self.reference!r} is not one of the runs ({known})")
        for name in self.runs:
            if not _RUN_NAME.match(name):
                raise ValueError(f"run name {name!r}: letters, digits, '.', '_', '-' only")
        if self.kind in ("latent", "components") and not self.runs:
            raise ValueError(f"a {self.kind} study needs runs")
        if self.kind in ("robustness", "closedloop") and not self.variants:
            raise ValueError(f"a {self.kind} study needs variants")
        if self.kind == "deploy" and (not self.resolutions or len(self.variants) != 1):
            raise ValueError("a deploy study needs resolutions and exactly one variant")
        if self.kind != "deploy" and self.resolutions:
            raise ValueError("resolutions belong to the deploy study")
        if self.kind in ("table1", "robustness", "closedloop", "deploy") and self.runs:
            raise ValueError(f"runs belong to the training studies, not to kind {self.kind}")

    @property
    def name(self) -> str:
        """What this study's reports and MLflow experiment are called."""
        return STUDY_NAMES[self.kind]

    def run(self, name: str) -> StudyRun:
        if name not in self.runs:
            known = ", ".join(self.runs) or "none"
            raise SteerfuseError(f"no run {name!r} in study.runs (known: {known})")
        return self.runs[name]


def apply_run(mapping: dict[str, Any], run: str, source: str) -> dict[str, Any]:
    """The parameter mapping with run `run`'s `set` applied (before validation)."""
    runs = (mapping.get("study") or {}).get("runs") or {}
    if run not in runs:
        known = ", ".join(runs) or "none"
        raise SteerfuseError(f"no run {run!r} in study.runs (known: {known})", file=source)
    settings = (runs[run] or {}).get("set") or {}
    if not isinstance(settings, dict):
        raise SteerfuseError(f"study.runs.{run}.set must be a mapping", file=source)
    out = copy.deepcopy(mapping)
    for key, value in settings.items():
        *parents, leaf = str(key).split(".")
        node = out
        for part in parents:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise SteerfuseError(
                    f"study.runs.{run}.set: {key!r} goes through {part!r}, which is not a section",
                    file=source,
                )
            node = child
        node[leaf] = value
    return out

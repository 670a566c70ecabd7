"""The building blocks of the scenario schema (pydantic v2), shared by ``tracdem.io.scenario`` and the contact
laws' own sub-tables (``tracdem.laws``): a documented field and a strict section that forbids unknown keys."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field


def documented(default: Any = ..., *, unit: str, doc: str, **constraints) -> Any:
    """A documented field: ``doc`` plus the SI unit in brackets ("-" for dimensionless)."""
    return Field(default, description=f"{doc} [{unit}]", json_schema_extra={"unit": unit, "doc": doc},
                 **constraints)


Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]


class Section(BaseModel):
    """A table of the scenario file: strict types, no unknown keys, no inf or nan."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

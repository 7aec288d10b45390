"""The ``POST /animate`` request body: strict, finite, exact lengths, no unknown keys."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, TypeAdapter, WithJsonSchema

from ngif_serve.engine.limits import BETA_LIMIT, MAX_RESOLUTION, MIN_RESOLUTION, POSE_LIMIT, TRANSL_LIMIT

DEFAULT_RESOLUTION = 256  # or the server's cap when that is lower


def _finite(limit: float) -> object:
    return Field(strict=True, allow_inf_nan=False, ge=-limit, le=limit)


Angle = Annotated[float, _finite(POSE_LIMIT)]
Beta = Annotated[float, _finite(BETA_LIMIT)]
Metre = Annotated[float, _finite(TRANSL_LIMIT)]
FlatPose = Annotated[list[Angle], Field(min_length=72, max_length=72)]
JointPose = Annotated[
    list[Annotated[list[Angle], Field(min_length=3, max_length=3)]], Field(min_length=24, max_length=24)
]


def _integral(value: object) -> object:
    """64.0 → 64 (JSON Schema's ``integer`` includes it); anything else is left to the strict check."""
    return int(value) if isinstance(value, float) and value.is_integer() else value


# The Field before the validator: the other way round pydantic publishes ``ge``/``le`` in place of
# ``minimum``/``maximum``, so the schema would have no lower bound.
Resolution = Annotated[
    int, Field(strict=True, ge=MIN_RESOLUTION, le=MAX_RESOLUTION), BeforeValidator(_integral)
]


def _flatten_pose(value: object) -> object:
    """24 lists of 3 → 72 numbers (so errors point at one flat index); anything else unchanged."""
    if isinstance(value, list) and value and all(isinstance(v, list) for v in value):
        if len(value) == 24 and all(len(v) == 3 for v in value):
            return [x for v in value for x in v]
        raise ValueError("pose must be 72 numbers or 24 lists of 3 numbers")
    return value


Pose = Annotated[
    FlatPose,
    BeforeValidator(_flatten_pose),
    WithJsonSchema({"anyOf": [TypeAdapter(FlatPose).json_schema(), TypeAdapter(JointPose).json_schema()]}),
]


class AnimateRequest(BaseModel):
    """A body pose to animate. Units: radians and metres; y up; SMPL joint order, root first."""

    model_config = ConfigDict(extra="forbid", strict=True)

    pose: Pose = Field(
        description="SMPL axis-angle pose: 72 numbers, or 24 × 3 (root orientation first), each in [-2π, 2π]."
    )
    betas: Annotated[list[Beta], Field(max_length=10)] = Field(
        default_factory=list,
        description="Shape coefficients (up to 10, zero-padded), each in [-5, 5]; "
        "absent: the model's subject's (ngif.default_betas).",
    )
    transl: Annotated[list[Metre], Field(min_length=3, max_length=3)] = Field(
        default_factory=lambda: [0.0, 0.0, 0.0], description="Root translation in metres, each in [-10, 10]."
    )
    resolution: Resolution = Field(
        default=DEFAULT_RESOLUTION,
        description="Grid cells along the longest side of the body's box (an integer; 64.0 counts as 64).",
    )
    normals: Literal["network", "mesh"] = Field(
        default="network",
        description="'network': the model's normal output; 'mesh': the mesh's area-weighted vertex normals "
        "(a model without a normals output always gives 'mesh').",
    )

    def capped(self, max_resolution: int) -> AnimateRequest:
        """This request with the default resolution lowered to ``max_resolution`` when above it."""
        if "resolution" in self.model_fields_set or self.resolution <= max_resolution:
            return self
        return self.model_copy(update={"resolution": max_resolution})

    @property
    def given_betas(self) -> list[float] | None:
        """The request's betas zero-padded to 10; None when it has none."""
        if "betas" not in self.model_fields_set:
            return None
        return list(self.betas) + [0.0] * (10 - len(self.betas))

    def padded_betas(self, default: list[float]) -> list[float]:
        """The betas zero-padded to 10; ``default`` (the model's subject's) when the request has none."""
        given = self.given_betas
        return list(default) if given is None else given


def request_schema(max_resolution: int) -> dict[str, Any]:
    """The request's JSON Schema with this server's resolution cap (and the default it implies)."""
    schema = AnimateRequest.model_json_schema()
    resolution = schema["properties"]["resolution"]
    resolution["maximum"] = max_resolution
    resolution["default"] = min(DEFAULT_RESOLUTION, max_resolution)
    return schema

"""The parts of the task document that the registries make: the sensor kinds
of ``sensors[]`` and the monitor kinds of a transition's ``when`` (and of
the monitors inside ``all`` / ``any``). Each is a discriminated union of the
registered kinds' models, rebuilt when a kind registers, so a user's kind is
read, checked, written and shown in ``taskspec schema`` like a built-in one.
"""

from __future__ import annotations

from typing import Annotated, Any, Union

from pydantic import BaseModel, Discriminator, Tag
from pydantic.fields import FieldInfo


UNKNOWN_KIND = "unknown_kind"
"""the error type of a member name no registered kind has (its context names the key)"""


def tagged_union(members: dict[str, type], key: str, tag: str, what: str, optional: bool = False) -> Any:
    """A discriminated union of ``members`` (name -> model) on the field ``key``; the
    member named n has the tag ``tag.format(n)`` (what JSON paths of its errors go through).
    An unknown or missing ``key`` is refused with the known names. ``optional``: None is
    a member too (a field that may be left out or null)."""
    tags = {name: tag.format(name) for name in members}

    def discriminate(v):
        if v is None and optional:
            return "none"
        name = v.get(key) if isinstance(v, dict) else getattr(v, key, None)
        return tags.get(name) if isinstance(name, str) else None

    if len(members) == 1 and not optional:  # a union of one is its member (pydantic needs two for a discriminator)
        return next(iter(members.values()))
    options = tuple(Annotated[model, Tag(tags[name])] for name, model in members.items())
    if optional:
        options += (Annotated[None, Tag("none")],)
    return Annotated[Union[options], Discriminator(discriminate, custom_error_type=UNKNOWN_KIND,
                                                   custom_error_message=f"'{key}' must be one of "
                                                                        f"{', '.join(members)}",
                                                   custom_error_context={"key": key, "what": what})]


def retype(fields: list[tuple[type[BaseModel], str, Any]], dependents: tuple[type[BaseModel], ...] = ()) -> None:
    """Give each ``model.field`` of ``fields`` a new type (its default and description kept), then
    rebuild those models and their ``dependents`` (models holding them), in order. Their cached
    schemas are dropped first: pydantic reuses a model's schema where another model refers to it,
    and the models of recursive kinds (``all`` of ``any`` of ``all`` ...) must all see the new type."""
    models: list[type[BaseModel]] = []
    for model, field, annotation in fields:
        old = model.model_fields[field]
        model.__pydantic_fields__[field] = FieldInfo.merge_field_infos(old, annotation=annotation)
        if model not in models:
            models.append(model)
    models += [m for m in dependents if m not in models]
    for model in models:
        model.__pydantic_complete__ = False
        for attr in ("__pydantic_core_schema__", "__pydantic_validator__", "__pydantic_serializer__"):
            if attr in model.__dict__:
                delattr(model, attr)
    for model in models:
        model.model_rebuild(force=True)


__all__ = ["UNKNOWN_KIND", "retype", "tagged_union"]

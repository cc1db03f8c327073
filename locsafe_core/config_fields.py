"""Dataclass-field metadata that configs of every layer may use.

:data:`HASHED_ONLY_WHEN_SET` marks a config field that is left out of the
config hash (:func:`locsafe_core.repro.provenance.config_hash`) while it holds
its default: ``field(default=..., metadata=HASHED_ONLY_WHEN_SET)``. Set to
anything else, it is hashed like every other field. So an option added to a
config keeps every stored artifact's hash, and with it the artifact, valid;
an artifact trained with the option set gets a hash of its own. It lives
here, below every layer, so that a task config (``envs``) can use it without
importing the reproduction machinery. :func:`config_from_dict` builds a
config from a dict and names any unknown field.
"""

HASHED_ONLY_WHEN_SET = {"hashed_at_default": False}


def config_from_dict(cls, values: dict):
    """``cls(**values)`` for a config dataclass, where an unknown field raises
    a ``ValueError`` naming it and the fields there are (a typo in a field name
    must not pass silently as a default)."""
    known = set(cls.__dataclass_fields__)
    bad = sorted(set(values) - known)
    if bad:
        raise ValueError(f"unknown {cls.__name__} field(s) {bad}; fields are {sorted(known)}")
    return cls(**values)

"""Dataclass-field metadata that configs of every layer may use.

:data:`LATER_OPTION` marks a config field added after artifacts were stored:
``field(default=..., metadata=LATER_OPTION)``. At its default the field is
left out of the config hash (:func:`locsafe_core.repro.provenance.config_hash`),
so the stored artifacts stay valid; set to anything else, it is hashed like
every other field. It lives here, below every layer, so that a task config
(``envs``) can use it without importing the reproduction machinery.
"""

LATER_OPTION = {"hashed_at_default": False}

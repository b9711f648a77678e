"""What every stage's settings share: ``setting`` (a field with its panel metadata) and
``_Options`` (checked construction from values, the panel's group, dicts)."""

import dataclasses
import math

from ..errors import CamDodgeError

# Upper bound on fragments per fracture; documented in the README.
MAX_FRAGMENTS = 20000


def setting(default, label, description="", *, panel=True, **limits):
    """A dataclass field with the panel's metadata: min, max, soft_max, items, unit, ..."""
    return dataclasses.field(
        default=default,
        metadata={"label": label, "description": description, "panel": panel, **limits},
    )


def enum_ids(items):
    return tuple(item[0] for item in items)


class _Options:
    """Shared conversions: from a dict, from and to a property group, to a dict."""

    STAGE = ""

    @classmethod
    def fields(cls, panel_only=False):
        return [f for f in dataclasses.fields(cls) if f.metadata.get("panel") or not panel_only]

    @classmethod
    def names(cls, panel_only=False):
        return tuple(f.name for f in cls.fields(panel_only))

    @classmethod
    def from_values(cls, values=None, **overrides):
        """Options from a dict of setting names (defaults for the rest), checked."""
        values = {**(values or {}), **overrides}
        unknown = set(values) - set(cls.names())
        if unknown:
            raise CamDodgeError(f"Unknown {cls.STAGE} setting(s): {', '.join(sorted(unknown))}")
        options = cls(**values)
        options.check()
        return options

    @classmethod
    def from_group(cls, group, **overrides):
        """Options from a panel property group (its fields), with ``overrides``, checked."""
        values = {name: _plain(getattr(group, name)) for name in cls.names(panel_only=True)}
        return cls.from_values(values, **overrides)

    def write_group(self, group):
        """Write the panel's fields of these options into ``group``."""
        for name in self.names(panel_only=True):
            setattr(group, name, getattr(self, name))

    def to_dict(self, panel_only=False):
        return {name: getattr(self, name) for name in self.names(panel_only)}

    def check(self):
        """Raise CamDodgeError for values outside the fields' enums and hard limits."""
        for f in self.fields():
            value = getattr(self, f.name)
            items = f.metadata.get("items")
            if items is not None and value not in enum_ids(items):
                raise CamDodgeError(
                    f"Unknown {f.metadata['label'].lower()} {value!r}: use one of "
                    f"{', '.join(enum_ids(items))}"
                )


def _plain(value):
    """Property-group arrays as tuples; everything else as it is."""
    return tuple(value) if hasattr(value, "__len__") and not isinstance(value, str) else value


def _finite_at_least(name, value, minimum=0.0):
    if not isinstance(value, int | float) or not math.isfinite(value) or value < minimum:
        raise CamDodgeError(f"{name} must be a number >= {minimum:g}, got {value}")

"""The one error type for invalid input that names its field: 'field: reason'.

SpatError (eco_spat/1 documents), PlanError and PlanFileError (signal plans),
ActuationError (the red extension) and ChannelError (the V2X channel) are its subclasses:
callers catch them by their own names, or all of them as FieldError.
"""
from __future__ import annotations


class FieldError(ValueError):
    """An input value is invalid; `field` names it and `reason` says why."""

    def __init__(self, field: str, reason: str):
        super().__init__(f'{field}: {reason}')
        self.field = field
        self.reason = reason

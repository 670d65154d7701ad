"""From a log to a verdict: :func:`identify_contact` and its :class:`ContactIdentification`."""

from tendonarm.ident.pipeline.contact_result import ContactIdentification
from tendonarm.ident.pipeline.identify import (
    MODELS,
    check_options,
    identify_contact,
    sensor_filtered,
)

__all__ = [
    "MODELS",
    "ContactIdentification",
    "check_options",
    "identify_contact",
    "sensor_filtered",
]

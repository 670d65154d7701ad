"""Where a log is in contact: :func:`segment_contacts` and its thresholds."""

from tendonarm.ident.segmentation.segments import (
    CONTACT_MODES,
    ContactSegmentation,
    segment_contacts,
)

__all__ = ["CONTACT_MODES", "ContactSegmentation", "segment_contacts"]

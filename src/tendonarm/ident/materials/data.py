"""The in-contact samples that the hysteretic fits take, from a log or from ``identify_contact``.

- :func:`contact_data`: segment a log (:func:`~tendonarm.ident.segmentation.segment_contacts`)
  and smooth its rate;
- :func:`contact_data_of`: the samples that :func:`~tendonarm.ident.identify_contact`
  fitted (its segmentation, its angle after ``force_filter``, its smoothed rate), so
  that a hysteretic law sees exactly what Kelvin-Voigt and Hunt-Crossley saw.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tendonarm.ident.contact_models import ContactData

__all__ = ["contact_data", "contact_data_of"]


def contact_data(
    t: Any, q: Any, tau: Any, *, rate_cutoff: float = 50.0, threshold: float | None = None,
    guard: float | None = None,
):  # fmt: skip
    """The in-contact samples of a log, for :func:`~tendonarm.ident.materials.fit.fit_material`.

    The contacts and the sensor offset come from
    :func:`~tendonarm.ident.segmentation.segment_contacts`; the rate is the derivative
    of the angle after a zero-phase 2nd-order Butterworth low-pass at
    ``rate_cutoff``.

    Parameters
    ----------
    t, q, tau : array_like, shape (N,)
        Time [s] (uniform), angle [rad], torque [Nm].
    rate_cutoff : float
        Cut-off of the rate's smoothing [Hz].
    threshold : float, optional
        Contact threshold [Nm] (default: the segmentation's).
    guard : float, optional
        Free motion fitted with each contact on either side [s] (default: the
        segmentation's, 20 ms).

    Returns
    -------
    data : ContactData
    segmentation : ContactSegmentation
    """
    from scipy.signal import butter, filtfilt

    from tendonarm.ident.segmentation import segment_contacts

    t, q, tau = (np.asarray(x, float) for x in (t, q, tau))
    T = float(np.median(np.diff(t)))
    seg = segment_contacts(t, q, tau, threshold=threshold, guard=guard)
    b, a = butter(2, rate_cutoff, fs=1.0 / T)
    dq = np.gradient(filtfilt(b, a, q), T)
    idx, sid = seg.index(), seg.segment_ids()
    y = tau[idx] - seg.torque_offset
    return ContactData(t[idx], q[idx], dq[idx], y, sid, seg.n_segments), seg


def contact_data_of(result: Any) -> ContactData:
    """The contact samples of a :class:`~tendonarm.ident.ContactIdentification`.

    Parameters
    ----------
    result : ContactIdentification
        A result of :func:`~tendonarm.ident.identify_contact`.

    Returns
    -------
    ContactData
    """
    seg = result.segmentation
    idx, sid = seg.index(), seg.segment_ids()
    y = result.tau[idx] - seg.torque_offset
    return ContactData(result.t[idx], result.q[idx], result.dq[idx], y, sid, seg.n_segments)

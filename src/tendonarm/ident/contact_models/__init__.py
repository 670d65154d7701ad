"""Contact models fitted inside the contact segments, and how they are compared.

One module per model (:mod:`.kelvin_voigt`, :mod:`.hunt_crossley`), each a
``fit_<model>(data: ContactData, ...) -> ContactModelFit``; what every model shares
(the samples in contact, the fit result, covariance and ill-posedness) is in
:mod:`.fitting`, the bounded solver in :mod:`.solver`, the comparison of models on
held-out segments and by BIC in :mod:`.validation`. A new model (say a hysteretic one)
is one more module beside them; a fit over several runs takes one ``ContactData`` per
run (docs/develop.md, "A contact model").
"""

from tendonarm.ident.contact_models.fitting import (
    BINDING_RESIDUAL_SHARE,
    N_RANGE,
    ContactData,
    ContactModelFit,
)
from tendonarm.ident.contact_models.hunt_crossley import fit_hunt_crossley
from tendonarm.ident.contact_models.kelvin_voigt import fit_kelvin_voigt
from tendonarm.ident.contact_models.validation import cross_validate, select_model

__all__ = [
    "BINDING_RESIDUAL_SHARE",
    "N_RANGE",
    "ContactData",
    "ContactModelFit",
    "cross_validate",
    "fit_hunt_crossley",
    "fit_kelvin_voigt",
    "select_model",
]

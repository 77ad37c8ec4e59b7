"""Data association: which mapped landmark a measurement comes from.

Four modes (``jcbb`` is EKF-SLAM's only):

``known``
    Trust the signature: a measurement with signature s updates landmark s, or starts it on
    first sight.
``gated``
    Trust the signature, but reject a measurement whose Mahalanobis distance to landmark s fails
    the chi-square validation gate (thesis 6: the vision system sometimes reports the
    mirror-twin pole, a measurement whose innovation is then about a field width).
``unknown``
    Ignore signatures: maximum likelihood among the mapped landmarks whose Mahalanobis distance
    passes the gate; a measurement farther than the new-landmark threshold from every landmark
    starts a new one (labelled 0, 1, ... in order of creation), one in between is rejected as
    ambiguous.
``jcbb``
    Ignore signatures: joint compatibility branch and bound over each step's measurements
    (Neira & Tardos 2001, ``estimators._ekf_jcbb``): the jointly compatible hypothesis with the
    most pairings, each landmark paired at most once; a pairing whose measurement another
    hypothesis with as many pairings explains almost as well (within ``ambiguity_margin`` of
    D^2) is rejected as ambiguous; an unpaired measurement starts a landmark when it is beyond
    the new-landmark threshold of every landmark that no other, distinct, detection of the step
    took. Labels as under ``unknown``.

A landmark started from a misidentified detection sits at the wrong pole, and the gate then
rejects the landmark's true detections. Under ``gated``, a landmark whose last
``replace_after`` measurements all failed the gate and which failed more often than it passed
is therefore re-initialised from the current measurement (an established landmark, whose
accepted measurements far outnumber the occasional misidentification, is never replaced).

Under ``known`` and ``gated`` an unidentified measurement (signature -1) is associated by
maximum likelihood within the gate, like under ``unknown``, but never starts a landmark.

The Mahalanobis distance of a measurement z to landmark i is d^2 = nu^T S^-1 nu with
nu = z - h(x, m_i) (bearing wrapped) and S its innovation covariance (L in thesis 3.31, 3.40);
for a consistent filter it is chi-square distributed with 2 degrees of freedom.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from scipy.special import chdtri

# integer codes of the modes inside the compiled kernels
KNOWN, GATED, UNKNOWN, JCBB = 0, 1, 2, 3
MODE_CODES = {"known": KNOWN, "gated": GATED, "unknown": UNKNOWN, "jcbb": JCBB}
LABELLING_MODES = ("unknown", "jcbb")
"""The modes that ignore signatures: landmark ids are the estimator's own labels."""

# what the kernels decide for one measurement: update a landmark, start one, reject the
# measurement, or re-initialise a landmark that was started from a misidentified detection
UPDATE, NEW_LANDMARK, REJECTED, REPLACED = 0, 1, 2, 3


class Association(NamedTuple):
    """The association rule as the compiled steps take it (``config.AssociationConfig.rule``):
    the mode's code (``KNOWN``, ``GATED``, ``UNKNOWN``, ``JCBB``), then the thresholds, the
    replacement rule, ``jcbb``'s ambiguity margin and whether a step may hold several
    detections of one landmark, as
    :class:`~estimators.config.AssociationConfig` describes them."""

    mode: int
    gate: float
    new_threshold: float
    replace_after: int
    ambiguity: float = 0.0
    repeated: bool = False


class Observations(NamedTuple):
    """One update's k measurements as the compiled steps read them.

    Attributes:
        ranges, bearings: (k,) z = (r [m], phi [rad]).
        targets: (k,) int64 map slot of each measurement from its signature
            (``config.LandmarkLabels``), -1 where it is to be associated by maximum likelihood.
    """

    ranges: np.ndarray
    bearings: np.ndarray
    targets: np.ndarray


class Outcomes(NamedTuple):
    """What an update did with each measurement, written by the compiled steps: (k,) arrays
    for EKF-SLAM, (M, k) (per particle) for FastSLAM.

    Attributes:
        action: int64 ``UPDATE``, ``NEW_LANDMARK``, ``REJECTED`` or ``REPLACED``.
        nis: the NIS d^2 of the measurements that updated a landmark, NaN elsewhere.
        slots: int64 the landmark concerned, -1 for none.
    """

    action: np.ndarray
    nis: np.ndarray
    slots: np.ndarray

    @classmethod
    def empty(cls, shape: tuple[int, ...]) -> Outcomes:
        """Unwritten outcome arrays of ``shape``."""
        return cls(np.empty(shape, dtype=np.int64), np.empty(shape), np.empty(shape, np.int64))


def chi_square_threshold(probability: float, dof: int = 2) -> float:
    """The chi-square quantile with ``dof`` degrees of freedom: a d^2 above it falls outside the
    ``probability`` mass of a consistent innovation (9.21 for probability 0.99, dof 2).
    (``chdtri`` inverts the survival function; scipy.special imports far faster than
    scipy.stats, which every command-line start would pay.)"""
    return float(chdtri(dof, 1.0 - probability))


def joint_gates(probability: float, pairings: int) -> np.ndarray:
    """(pairings + 1,) chi-square quantiles chi^2_{2p}(probability) for p = 0..pairings: the
    joint compatibility gate of p pairings of 2-D measurements (0 for none)."""
    dof = 2.0 * np.arange(1, pairings + 1)
    return np.concatenate(([0.0], chdtri(dof, 1.0 - probability)))


LOG_2PI = math.log(2.0 * math.pi)


@njit(cache=True, inline="always")
def gaussian_log_likelihood(d2, log_det_S):
    """log N(nu; 0, S) of a 2-D innovation with Mahalanobis distance ``d2``: the corrected
    normaliser (2 pi)^(-k/2) |S|^(-1/2) of (2.2) with k = 2."""
    return -0.5 * d2 - LOG_2PI - 0.5 * log_det_S


@njit(cache=True, inline="always")
def outlier_log_likelihood(d2, threshold, log_det_S):
    """log-likelihood of a measurement treated as an outlier: the Gaussian density at the gate
    boundary, so that a particle's weight is continuous in d^2 and a gross outlier costs all
    particles alike instead of underflowing their weights."""
    return gaussian_log_likelihood(min(d2, threshold), log_det_S)


# A landmark's tally (3,) int64, one per landmark (per particle) in the compiled steps: its
# measurements accepted, rejected by the gate, and rejected since the last acceptance
TALLY_ACCEPTED, TALLY_REJECTED, TALLY_REJECTED_IN_A_ROW = 0, 1, 2


@njit(cache=True, inline="always")
def count_acceptance(tally):
    """Count a measurement that updated the landmark of ``tally`` (3,)."""
    tally[TALLY_ACCEPTED] += 1
    tally[TALLY_REJECTED_IN_A_ROW] = 0


@njit(cache=True, inline="always")
def count_rejection(tally, replace_after):
    """Count a gate failure in ``tally`` (3,); True when the landmark is to be re-initialised:
    its last ``replace_after`` (> 0) measurements all failed and it failed more often than it
    passed (it was started from a misidentified detection, see the module docstring)."""
    tally[TALLY_REJECTED] += 1
    tally[TALLY_REJECTED_IN_A_ROW] += 1
    return (
        0 < replace_after <= tally[TALLY_REJECTED_IN_A_ROW]
        and tally[TALLY_REJECTED] > tally[TALLY_ACCEPTED]
    )


@njit(cache=True, inline="always")
def start_tally(tally):
    """The tally (3,) of a landmark just (re)initialised from one measurement."""
    tally[TALLY_ACCEPTED] = 1
    tally[TALLY_REJECTED] = 0
    tally[TALLY_REJECTED_IN_A_ROW] = 0

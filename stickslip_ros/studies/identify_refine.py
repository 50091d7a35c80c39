"""
Step 3 of ``stickslip identify`` (:mod:`stickslip_ros.studies.identify`): segment by segment.

The refinement (``identify_segments``), the disturbances no event says (``identify_disturb``)
and the intervals (``identify_boot``), for the path with the scales and the path without
(``identify_scales``) alike.
"""

from stickslip_ros.studies import identify_boot as boot
from stickslip_ros.studies import identify_disturb as disturb
from stickslip_ros.studies import identify_segments as seg


def refine_segments(cut, theta, refits, rng, workers, scheduler, refeatured,
                    find_disturbances):
    """
    Refine segment by segment from ``theta``, find disturbances, bootstrap the intervals.

    The steps 3 on of the module doc, for ``identify_segments.Segments`` (or a subclass:
    ``identify_scales.ScaledSegments``).  Returns (z, the shared parameters' Estimates, the
    disturbances found, the model runs).
    """
    z, result = seg.refine(cut, theta)
    evaluations = result.nfev + 1
    found = []
    if find_disturbances and 'xi2_dot' in cut.signals:
        z, found, n = disturb.find(cut, z, lambda z0: seg.refine(cut, z0=z0))
        evaluations += n
    if refits:
        estimates = boot.bootstrap(cut, z, refits, rng, workers, scheduler, refeatured)
        evaluations += refits
    else:
        estimates = boot.wald(cut.names, z[:len(cut.names)], result, cut.count, 'segments',
                              cut.LOG)
    return z, estimates, found, evaluations

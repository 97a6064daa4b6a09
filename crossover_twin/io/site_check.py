"""Does a site bag belong to the site it is calibrated against?

A bag's ``sensors.yaml`` records the site it was laid out for: ``site`` (a name) and
``site_fingerprint`` — the site name, the number of bearers and a SHA-256 of the bearer layout
(every bearer's line, number and chainage to the millimetre). Calibrating a bag against another
site would fit stiffnesses to bearers that are not there, so ``calibrate``, ``process --site``
and the calibrator node refuse a bag that does not fit (``--force`` / ``force_site`` override):

* with a fingerprint: its SHA-256 must be the site's (site parameters, USPs and rails may differ;
  the bearers and their chainages may not);
* without one (bags written before it was recorded): every sensor's bearer must be a bearer of
  the site, and its chainage ``x_m``, when given, within :data:`CHAINAGE_TOLERANCE_M` of it.

The fingerprint is of the whole site: a campaign run on a crop (``--bearers``) records the
fingerprint of the site it was cropped from.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from typing import Any

from crossover_twin.core.layout import SiteLayout
from crossover_twin.core.sensors.layout import SensorLayout
from crossover_twin.errors import ConfigError

CHAINAGE_TOLERANCE_M = 0.1
"""Largest difference [m] between a sensor's ``x_m`` and its bearer's chainage in the site (a
bearer spacing is 0.6-0.7 m; the loggers' recorded chainages are to the centimetre)."""


def site_fingerprint(site: SiteLayout) -> dict[str, Any]:
    """``{name, bearers, sha256}`` of a site's bearer layout: line, number and chainage [mm] of
    every bearer, sorted, hashed; the first 16 hex digits are kept (enough to tell sites apart).

    >>> from crossover_twin.core.layout import plain_layout
    >>> fp = site_fingerprint(plain_layout(n_sleepers=10))
    >>> fp["name"], fp["bearers"], len(fp["sha256"])
    ('plain', 10, 16)
    """
    rows = sorted((b.line, int(b.number), int(round(b.x * 1000.0))) for b in site.bearers)
    text = "\n".join(f"{ln}:{n}:{x}" for ln, n, x in rows)
    return {"name": site.name, "bearers": len(rows), "sha256": hashlib.sha256(text.encode()).hexdigest()[:16]}


def site_misfit(
    layout: SensorLayout,
    fingerprint: Mapping[str, Any] | None,
    site: SiteLayout,
    full_site: SiteLayout | None = None,
) -> str | None:
    """Why the bag's sensors do not fit ``site`` (a short phrase), or ``None`` when they do.

    ``full_site``: the uncropped site (default ``site``): the fingerprint is compared with it
    and the sensors' bearers are looked up in it (a crop is a choice of what to model, not a
    property of the bag)."""
    whole = full_site if full_site is not None else site
    if fingerprint:
        mine = site_fingerprint(whole)
        if fingerprint.get("sha256") == mine["sha256"]:
            return None
        return (
            f"laid out for site {fingerprint.get('name')!r} ({fingerprint.get('bearers')} bearers, "
            f"fingerprint {fingerprint.get('sha256')}), not for {whole.name!r} ({mine['bearers']} "
            f"bearers, fingerprint {mine['sha256']})"
        )
    by_key = {(b.line, b.number): b for b in whole.bearers}
    for s in layout:
        b = by_key.get((s.line, s.bearer))
        if b is None:
            return f"sensor {s.sensor_id} is on {s.line} bearer {s.bearer}, not a bearer of {whole.name!r}"
        if s.x_m is not None and abs(s.x_m - b.x) > CHAINAGE_TOLERANCE_M:
            return (
                f"sensor {s.sensor_id} has x_m = {s.x_m:g} m, {s.line} bearer {s.bearer} of site "
                f"{whole.name!r} is at {b.x:.3f} m (tolerance {CHAINAGE_TOLERANCE_M:g} m)"
            )
    return None


def check_bag_site(
    bag: str,
    layout: SensorLayout,
    fingerprint: Mapping[str, Any] | None,
    site: SiteLayout,
    *,
    full_site: SiteLayout | None = None,
    option: str = "--force",
) -> None:
    """Raise a one-line :class:`ConfigError` when the bag does not fit the site (see
    :func:`site_misfit`); the message names the bag, the reason and the override ``option``."""
    why = site_misfit(layout, fingerprint, site, full_site)
    if why is not None:
        raise ConfigError(
            f"{bag}: sensors.yaml does not fit the site: {why} (allowed: a bag of this site; "
            f"{option} to use it anyway)"
        )

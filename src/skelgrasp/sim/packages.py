"""Flat packages and thin boxes for the ``pile`` object set: generated boxes of real sizes
(the table; :func:`skelgrasp.sim.objects.package_object` makes each an object).

What a warehouse tote holds beside rigid goods: envelopes, blister packs, cartons lying
flat, 1 - 4 cm thick. A top-down two-finger grasp takes them across their short side, so
every short side here is under 8.5 cm (the WSG-50 opens 10 cm). Two are the sensors' hard
surfaces: the blister pack's foil is specular, the glasses case is black plastic
(:mod:`skelgrasp.sim.sensors`).

=============== ======================= ======= ===========================================
name            size (m)                mass    what it stands for
=============== ======================= ======= ===========================================
envelope_c7     0.114 x 0.081 x 0.010   40 g    a filled C7 envelope (ISO 269: 81 x 114 mm)
blister_pack    0.150 x 0.080 x 0.020   50 g    a carded blister, clear foil over a product
pill_box        0.120 x 0.060 x 0.025   30 g    a medicine carton lying flat
card_box        0.090 x 0.065 x 0.020   100 g   a box of playing cards
flat_carton     0.160 x 0.075 x 0.035   150 g   a flat food carton (cereal bars, tea)
glasses_case    0.160 x 0.065 x 0.040   90 g    a black plastic glasses case
padded_mailer   0.180 x 0.085 x 0.015   70 g    a small padded envelope with its content
=============== ======================= ======= ===========================================
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Package:
    """A box: its size (m), mass (kg), colour and surface."""

    size_m: tuple[float, float, float]
    mass_kg: float
    rgba: tuple[float, float, float, float]
    shiny: bool = False


PACKAGES: dict[str, Package] = {
    "envelope_c7": Package((0.114, 0.081, 0.010), 0.040, (0.93, 0.91, 0.85, 1.0)),
    "blister_pack": Package((0.150, 0.080, 0.020), 0.050, (0.80, 0.82, 0.86, 1.0), shiny=True),
    "pill_box": Package((0.120, 0.060, 0.025), 0.030, (0.95, 0.95, 0.95, 1.0)),
    "card_box": Package((0.090, 0.065, 0.020), 0.100, (0.75, 0.15, 0.15, 1.0)),
    "flat_carton": Package((0.160, 0.075, 0.035), 0.150, (0.90, 0.70, 0.20, 1.0)),
    "glasses_case": Package((0.160, 0.065, 0.040), 0.090, (0.04, 0.04, 0.05, 1.0)),
    "padded_mailer": Package((0.180, 0.085, 0.015), 0.070, (0.85, 0.75, 0.55, 1.0)),
}
"""The packages, by name (the module's table)."""

"""How the scene looks: sizes, colours and the torque-ratio colour map."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError

__all__ = ["SceneStyle", "torque_ratio_rgb", "rgb_to_int"]


@dataclass(frozen=True)
class SceneStyle:
    """Sizes [m], colours (0xRRGGBB) and scales of the drawing.

    Attributes:
        wearer_color: the human meshes (a blue-grey no torque colour can take).
        hardware_color: joints, mount and end-effector.
        wall_color, wall_opacity: the wall box (opacity in [0, 1]).
        force_color: the force arrow.
        contact_color: the contact sphere.
        force_scale_m_per_N: arrow length per newton [m/N].
        force_shown_above_N: forces at or below this magnitude [N] draw no arrow and no contact.
        arrow_radius_m: shaft radius [m]; the cone is 2.5 times wider.
        arrow_head_m: cone length [m] (shorter for arrows under twice this length).
        contact_radius_m: contact sphere radius [m].
        wall_thickness_m, wall_width_m, wall_height_m: the wall box [m] (width along y, from the ground up).
        camera_offset_m: camera position in the world [m]; meshcat's camera looks at the world origin.
        gradient_background: keep meshcat's blue gradient; ``False`` shows the page's white.

    """

    wearer_color: int = 0x7D93B8
    hardware_color: int = 0x303030
    wall_color: int = 0xB4B4B4
    wall_opacity: float = 0.35
    force_color: int = 0xC000C0
    contact_color: int = 0x202020
    force_scale_m_per_N: float = 0.01
    force_shown_above_N: float = 0.05
    arrow_radius_m: float = 0.008
    arrow_head_m: float = 0.04
    contact_radius_m: float = 0.02
    wall_thickness_m: float = 0.02
    wall_width_m: float = 1.0
    wall_height_m: float = 2.0
    camera_offset_m: tuple[float, float, float] = (0.4, -3.1, 1.0)
    gradient_background: bool = False

    def __post_init__(self) -> None:
        for name in (
            "force_scale_m_per_N",
            "arrow_radius_m",
            "arrow_head_m",
            "contact_radius_m",
            "wall_thickness_m",
            "wall_width_m",
            "wall_height_m",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise InputError(f"SceneStyle.{name} = {value!r} must be a finite positive length/scale")
        if not (0.0 <= self.wall_opacity <= 1.0):
            raise InputError(f"SceneStyle.wall_opacity = {self.wall_opacity!r} must lie in [0, 1]")
        if not (np.isfinite(self.force_shown_above_N) and self.force_shown_above_N >= 0.0):
            raise InputError(f"SceneStyle.force_shown_above_N = {self.force_shown_above_N!r} must be >= 0 [N]")


def torque_ratio_rgb(ratio: float) -> tuple[float, float, float]:
    """Colour (r, g, b) in [0, 1] of a torque ratio |tau| / limit: green 0, yellow 0.5, red >= 1."""
    ratio = float(ratio)
    if not np.isfinite(ratio) or ratio < 0.0:
        raise InputError(f"torque ratio = {ratio!r} must be finite and >= 0")
    s = min(ratio, 1.0)
    if s <= 0.5:
        return (1.8 * s, 0.8, 0.0)
    return (0.9, 0.8 * (2.0 - 2.0 * s), 0.0)


def rgb_to_int(rgb) -> int:
    """0xRRGGBB of an (r, g, b) colour in [0, 1]."""
    r, g, b = (int(round(255 * min(max(c, 0.0), 1.0))) for c in rgb)
    return (r << 16) | (g << 8) | b

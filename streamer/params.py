"""Table 1 of Taherzadeh et al. (2012) and the dimensionless groups of the model.

All quantities are SI. The dimensionless groups follow the paper's section "Mass transfer
enhancement and dimensionless numbers" with the characteristic length L0 = d (head diameter).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Table1:
    """Every parameter of the paper's Table 1 (SI units)."""

    fluid_density: float = 1000.0  # rho_F [kg m^-3]
    fluid_viscosity: float = 1.0e-3  # mu_F [Pa s]
    biofilm_density: float = 1000.0  # rho_B [kg m^-3]
    youngs_modulus: float = 4000.0  # E_B [Pa] (1000 and 4000 in the paper)
    poisson_ratio: float = 0.4  # nu_B [-]
    diffusivity: float = 2.5e-9  # D [m^2 s^-1]
    uptake_rate: float = 0.03  # k [mol m^-3 s^-1]
    half_saturation: float = 0.003  # K [mol m^-3]
    channel_length: float = 1.2e-2  # L_x [m]
    channel_height: float = 3.0e-3  # L_y [m]
    head_diameter: float = 3.33e-4  # d [m]
    tail_length_ratio: float = 4.5  # L / d [-]
    inlet_concentration: float = 0.025  # c0 [mol m^-3]
    inlet_velocity: float = 0.4  # u0 [m s^-1] (0.10 ... 0.45 in the paper)
    head_center: tuple[float, float] = (1.5e-3, 1.5e-3)  # [m]


TABLE1 = Table1()


@dataclass(frozen=True)
class TailConstruction:
    """The tail construction of the shipped scenes and of :class:`streamer.geometry.StreamerGeometry`.

    Not in Table 1: the paper draws its tail only in Fig. 1b, which is not in its text. Chosen by
    the geometry study (``python -m verification.geometry_study``; site page "Stage 3: the tail
    construction") in a documented family, on the paper's static facts at u0 = 0.4 m/s: of the
    constructions whose steady flow separates on the head with the local Sh's trough there, the
    one closest to Sh̄_0 = 25.7 and to the 13–14 tail plateau. The teardrop used before
    (``attachment = "tangent"``, ``taper = "straight"``, no root width: the head and tip circles
    joined by their outer tangents) is the shipped scene ``static-teardrop``.
    """

    attachment: str = "rear"  # the sides leave the head's rear at a corner
    taper: str = "straight"  # straight sides touching the tip circle
    root_width_ratio: float = 0.75  # w / d, the tail's width where it meets the head
    tip_radius: float = 2.0e-5  # r [m] for d = 0.333 mm (a scene scales an unset r with its d)

    def root_width(self, head_diameter: float) -> float:
        """w [m] for a head of diameter ``head_diameter``."""
        return self.root_width_ratio * head_diameter


SHIPPED_TAIL = TailConstruction()


def dimensionless_groups(
    *,
    length: float,
    diffusivity: float,
    inlet_concentration: float,
    uptake_rate: float = 0.0,
    half_saturation: float | None = None,
    velocity: float | None = None,
    fluid_density: float | None = None,
    fluid_viscosity: float | None = None,
    youngs_modulus: float | None = None,
    biofilm_density: float | None = None,
    time_scale: float | None = None,
) -> dict[str, float]:
    """Dimensionless groups of the mass-transfer / FSI problem.

    Parameters
    ----------
    length : characteristic length L0 [m] (head diameter, slab thickness or disk diameter)
    diffusivity : D [m^2/s]
    inlet_concentration : c0 [mol/m^3]
    uptake_rate : maximum uptake rate k [mol m^-3 s^-1]
    half_saturation : Monod constant K [mol/m^3]; ``None`` when the kinetics has none
    velocity : u0 [m/s]; ``None`` for scenes without flow
    fluid_density, fluid_viscosity : rho_F [kg/m^3], mu_F [Pa s]
    youngs_modulus, biofilm_density : E_B [Pa], rho_B [kg/m^3]
    time_scale : t0 [s] (e.g. an oscillation period) for St, tau_E, tau_D

    Returns
    -------
    dict with the groups that the given quantities define: ``Thiele2`` (Φ² = k L0²/(D c0)),
    ``Monod`` (M = K/c0), ``Pe`` (u0 L0/D), ``Re``, ``Sc``, ``Q`` (u0 μ/(E L0)), ``St``,
    ``tau_E``, ``tau_D``, and the reaction time c0/k [s] as ``reaction_time_s``.
    """
    g: dict[str, float] = {}
    g["Thiele2"] = uptake_rate * length**2 / (diffusivity * inlet_concentration)
    if uptake_rate > 0:
        g["reaction_time_s"] = inlet_concentration / uptake_rate
    g["diffusion_time_s"] = length**2 / diffusivity
    if half_saturation is not None:
        g["Monod"] = half_saturation / inlet_concentration
    if velocity is not None:
        g["Pe"] = velocity * length / diffusivity
        if fluid_density is not None and fluid_viscosity is not None:
            g["Re"] = length * velocity * fluid_density / fluid_viscosity
            g["Sc"] = fluid_viscosity / (fluid_density * diffusivity)
        if youngs_modulus is not None and fluid_viscosity is not None:
            g["Q"] = velocity * fluid_viscosity / (youngs_modulus * length)
        if time_scale is not None:
            st = length / (time_scale * velocity)
            g["St"] = st
            g["tau_D"] = length**2 / (diffusivity * time_scale)
            if youngs_modulus is not None and biofilm_density is not None:
                g["tau_E"] = (biofilm_density * length**2 / (youngs_modulus * time_scale**2)) ** 0.5
    return g


#: what each entry of :func:`dimensionless_groups` is: (definition, meaning), for every place
#: that prints them (``streamer run``, ``streamer info``, summary.json's ``group_definitions``);
#: L0 is the scene's characteristic length (head diameter d, slab thickness or disk diameter)
GROUP_MEANINGS: dict[str, tuple[str, str]] = {
    "Re": ("rho u0 L0 / mu", "Reynolds number: inertia over viscosity of the liquid"),
    "Pe": ("u0 L0 / D", "Peclet number: convection over diffusion of the substrate"),
    "Sc": ("mu / (rho D)", "Schmidt number: momentum over substrate diffusivity (Pe / Re)"),
    "Q": ("mu u0 / (E L0)", "FSI number: the liquid's viscous stress over the tail's Young's "
          "modulus (how hard the flow bends the tail)"),
    "Thiele2": ("k L0^2 / (D c0)", "Thiele modulus squared: uptake over diffusion in the biofilm "
                "(large: the substrate is used up near the surface)"),
    "Monod": ("K / c0", "Monod number: half-saturation over inlet concentration (small: the "
              "uptake is nearly zero-order)"),
    "St": ("L0 / (t0 u0)", "Strouhal number of the time scale t0 (an oscillation period)"),
    "tau_D": ("L0^2 / (D t0)", "diffusion time over t0"),
    "tau_E": ("sqrt(rho_B L0^2 / E) / t0", "elastic wave time over t0"),
    "reaction_time_s": ("c0 / k [s]", "time the uptake takes to use up the inlet concentration "
                        "(a time, not dimensionless)"),
    "diffusion_time_s": ("L0^2 / D [s]", "time the substrate takes to diffuse across L0 (a time, "
                         "not dimensionless)"),
}


def describe_groups(groups: dict[str, float], length: str = "L0") -> list[str]:
    """One line per group: name, value, definition (with L0 named ``length``) and meaning."""
    out = []
    for k, v in groups.items():
        definition, meaning = GROUP_MEANINGS.get(k, ("", "(no description)"))
        out.append(f"{k:16s} {v:<10.4g} = {definition.replace('L0', length):26s} {meaning.replace('L0', length)}")
    return out

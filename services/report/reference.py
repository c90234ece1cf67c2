"""The paper's own numbers, to set a run beside (Nagata, Miyagawa and Murakami, Sec. III).

Both trials used Δ = 0.1 m and δ = 3.0°, L = 2.0 m and Lp = Lq = 0.5 m, a
1/60 s mocap and a 1/6 s control period. Only what the paper states is filled
in; a number it does not give is None.

- Fig. 4, the pointer moved closer: |T| = 1.0 m at the start; "took 6 seconds to
  form the desired rectangle" (yaw alone for the first 4 s, then translation and
  yaw together).
- Fig. 5, the pointer moved away: |T| = 1.5 m at the start; "took 4 seconds to
  achieve the goal position", "about 6 seconds to control the yaw rotation to
  under permissible error δ" (translation and yaw together from the start).
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class PaperReference(BaseModel):
    """Reference numbers for one of the paper's trials (or any other baseline)."""

    model_config = ConfigDict(frozen=True)

    name: str = Field(description="short name, e.g. 'fig4'")
    title: str = Field(description="what the trial was")
    initial_distance_m: float | None = Field(default=None, description="|T| at the start, m")
    position_tolerance_m: float | None = Field(default=None, description="Δ, m")
    yaw_tolerance_deg: float | None = Field(default=None, description="δ, deg")
    time_to_converge_s: float | None = Field(default=None, description="both bands, s")
    translation_converge_s: float | None = Field(default=None, description="|T| ≤ Δ, s")
    yaw_converge_s: float | None = Field(default=None, description="|θ| ≤ δ, s")
    note: str = ""


PAPER_REFERENCES: dict[str, PaperReference] = {
    "fig4": PaperReference(
        name="fig4",
        title="Paper Fig. 4: the pointer moved closer",
        initial_distance_m=1.0,
        position_tolerance_m=0.1,
        yaw_tolerance_deg=3.0,
        time_to_converge_s=6.0,
        note="yaw alone for the first 4 s, then translation and yaw together",
    ),
    "fig5": PaperReference(
        name="fig5",
        title="Paper Fig. 5: the pointer moved away",
        initial_distance_m=1.5,
        position_tolerance_m=0.1,
        yaw_tolerance_deg=3.0,
        translation_converge_s=4.0,
        yaw_converge_s=6.0,
        note="translation and yaw together from the start; the yaw time is 'about 6 s'",
    ),
}


def paper_reference(reference: PaperReference | str | None) -> PaperReference | None:
    """A reference by name (``fig4``, ``fig5``), as given, or None.

    Raises:
        ValueError: an unknown name.
    """
    if reference is None or isinstance(reference, PaperReference):
        return reference
    try:
        return PAPER_REFERENCES[reference]
    except KeyError:
        known = ", ".join(PAPER_REFERENCES)
        raise ValueError(f"unknown paper reference {reference!r} (known: {known})") from None

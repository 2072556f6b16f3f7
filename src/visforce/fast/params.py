"""What the compiled loop covers: :func:`supported` and :func:`controller_unsupported`."""

from __future__ import annotations


def controller_unsupported(c) -> str | None:
    """None when the compiled law runs the controller ``c``, else the reason it does not.

    The compiled law is :func:`visforce.core.law_planar.law_step`, the same code that
    :class:`~visforce.control.cheah2010.Cheah2010Controller` runs, with every image and
    normal-error model and option; the baselines are other laws (Python only).
    """
    from visforce.control.cheah2010 import Cheah2010Controller  # noqa: PLC0415

    if not isinstance(c, Cheah2010Controller):
        return f"the compiled loop runs the paper's law only, not {type(c).__name__}"
    return None


def supported(setup) -> str | None:
    """None when the compiled loop covers this setup, else the reason it does not."""
    why = controller_unsupported(setup.controller)
    if why:
        return why
    if type(setup.plant).__name__ != "ConstrainedPlant":
        return f"the compiled loop runs the rigid plant only, not {type(setup.plant).__name__}"
    if getattr(setup.plant.surface, "kind", None) is None:
        return f"the compiled plant has no kernel for {type(setup.plant.surface).__name__}"
    return None

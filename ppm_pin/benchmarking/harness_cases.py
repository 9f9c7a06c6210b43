"""Rows of the validation harness (:func:`ppm_pin.paper.validation.validate`), reference cold and warm."""

from __future__ import annotations

from .core import BenchContext, Check, Prepared, Unavailable

__all__ = ["harness"]


def harness(ctx: BenchContext, cold: bool) -> Prepared:
    """``validate`` over ``n_harness`` states, the reference evaluated again (``cold``) or cached."""
    try:
        from ..paper.validation import validate
        from ..paper.validation.reference_data import clear_reference_cache
    except ImportError as exc:
        raise Unavailable(
            f"the validation harness ppm_pin.paper.validation.validate has not landed ({exc})"
        ) from exc
    model = ctx.derived()
    n, seed = ctx.config.n_harness, ctx.config.seed
    report = validate(model, n_states=n, seed=seed)
    check = Check(
        f"the derived model passes validation over {n} states (1 = failed)",
        0.0 if report.passed else 1.0,
        0.0,
    )

    def run():
        if cold:  # the reference (the compiled core, one batch) is evaluated again
            clear_reference_cache()
        validate(model, n_states=n, seed=seed)

    return Prepared(run, 1, n, check, {"n_states": n})

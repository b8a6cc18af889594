"""One module per method; each registers in :mod:`cbpp_opt.registry` and exposes ``Params`` and
``run(instance, params, rng, deadline) -> MethodOutput``."""
